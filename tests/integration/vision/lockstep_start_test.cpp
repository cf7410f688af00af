// The vision on simulation time at the start of a lockstep run, fed by a camera process that
// starts as the simulator does (camera_peer.cpp --lockstep-start: frame 0 on stamp 0 with its
// IMU sample, again every 0.5 s until flow/state answers it).
//
// The IMU sample and the frame come on two writers. A vision whose IMU reader matched the
// simulator's writer late loses frame 0's sample (the IMU is best effort); one whose IMU
// listener is starved on a loaded machine takes it after the frame. Either way it held no
// sample at frame 0, measured that frame at once ("without an IMU publishing, frames must not
// be delayed") and answered it; the rotation of frame 1 then starts before the oldest sample
// the vision holds, frame 1 is flagged no_rotation, and the estimator's filter differs from
// another run of the same flight from there on. The flight parted first where the mission
// engages the controller on that filter: static_landing_030's land at 0.15 s, the thrust of
// frame 15 (t = 0.167 s). On simulation time a frame now waits for its sample, frame 0's too,
// and the simulator's repeat of frame 0 brings it.
#include <fstream>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace {

using flowindi::testing::Binary;
using flowindi::testing::JsonNumber;
using flowindi::testing::SourceDir;
using flowindi::testing::TempDir;
using flowindi::testing::UniqueDomain;
using flowindi::testing::UniqueVehicle;

struct Flight {
  int exit_status = -1;
  std::string summary;  // the camera's JSON line
  std::string err;
  std::string vision_log;
  std::vector<std::string> flow_rows;  // the camera's --flow-log, header first
};

std::vector<std::string> Lines(const std::string& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// One second of the camera's landing through a vision and an estimator of their own, started
// afresh, all on simulation time.
Flight FlyOneSecond(const std::string& flow_log, bool lose_first_imu) {
  std::vector<std::string> common = {
      "--vehicle", UniqueVehicle("vls"), "--domain", std::to_string(UniqueDomain()), "--log-level",
      "info",      "--sim-time"};
  std::vector<std::string> vision_args = common, estimator_args = common;
  vision_args.insert(vision_args.end(), {"--config", SourceDir() + "/deploy/config/vision.pbtxt"});
  estimator_args.insert(estimator_args.end(),
                        {"--config", SourceDir() + "/deploy/config/estimator.pbtxt"});
  Flight flight;
  std::mutex log_mutex;
  flowindi::runtime::Subprocess vision({Binary("flowindi_vision"), vision_args, {}, "", {}},
                                       [&](const std::string& line, bool) {
                                         std::lock_guard<std::mutex> lock(log_mutex);
                                         flight.vision_log += line + "\n";
                                       });
  flowindi::runtime::Subprocess estimator(
      {Binary("flowindi_estimator"), estimator_args, {}, "", {}}, [](const std::string&, bool) {});
  std::vector<std::string> camera_args = common;
  camera_args.insert(camera_args.end(), {"--duration", "1", "--timeout", "60", "--lockstep-start",
                                         "--flow-log", flow_log});
  if (lose_first_imu) camera_args.push_back("--lose-first-imu");
  const auto result =
      flowindi::testing::RunCommand(Binary("flowindi_test_camera"), camera_args, 240);
  vision.Stop(std::chrono::seconds(10));
  estimator.Stop(std::chrono::seconds(10));
  flight.exit_status = result.exit_status;
  flight.summary = result.out;
  flight.err = result.err;
  flight.flow_rows = Lines(flow_log);
  return flight;
}

TEST(VisionLockstepStart, AFrameWaitsForItsImuSampleSoALostOneChangesNoFrame) {
  // GIVEN the camera's landing flown through vision and estimator from a lockstep start, once
  // with every IMU sample delivered
  TempDir dir("vision_lockstep_start");
  const Flight nominal = FlyOneSecond(dir.path() + "/nominal.csv", false);
  ASSERT_EQ(nominal.exit_status, 0) << nominal.summary << nominal.err << nominal.vision_log;

  // WHEN it is flown again with frame 0's first IMU sample lost, as by a vision whose IMU reader
  // matched late
  const Flight lost = FlyOneSecond(dir.path() + "/lost_first_imu.csv", true);
  ASSERT_EQ(lost.exit_status, 0) << lost.summary << lost.err << lost.vision_log;

  // THEN the vision did not answer frame 0 without its sample: the camera repeated it
  EXPECT_GE(JsonNumber(lost.summary, "frame_zero_repeats"), 1) << lost.summary;
  // AND in both runs every frame was answered and none was measured without its rotation
  for (const Flight* flight : {&nominal, &lost}) {
    EXPECT_EQ(JsonNumber(flight->summary, "frames"), 91) << flight->summary;
    EXPECT_EQ(JsonNumber(flight->summary, "flow_raw"), 91) << flight->summary;
    EXPECT_EQ(JsonNumber(flight->summary, "missing"), 0) << flight->summary;
    EXPECT_EQ(JsonNumber(flight->summary, "no_rotation"), 0) << flight->summary;
  }
  // AND the two runs measured the same flow, to the last bit, frame by frame
  ASSERT_EQ(nominal.flow_rows.size(), 1u + 91u);
  ASSERT_EQ(lost.flow_rows.size(), nominal.flow_rows.size());
  for (std::size_t i = 0; i < nominal.flow_rows.size(); ++i) {
    ASSERT_EQ(nominal.flow_rows[i], lost.flow_rows[i]) << "the runs part at frame " << i - 1;
  }
}

}  // namespace
