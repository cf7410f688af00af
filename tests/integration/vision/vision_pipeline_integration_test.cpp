// The vision and estimator nodes as separate processes over DDS, fed by a camera process in
// lockstep (camera_peer.cpp): one flow/raw per frame and one flow/state per flow/raw, in
// order, with the frame's stamp, black frames flagged, the filtered flow close to the truth,
// and a clean shutdown.
//
// On simulation time, over each profile, every frame is measured with its IMU samples however
// loaded the machine is. On the wall clock (real-time mode) a frame whose IMU comes later than
// the vision's wait (derotation.imu_wait_s) is measured without it and flagged no_rotation:
// how many that is depends on the machine's load, so that case checks that every such frame
// was one the vision counted late, and the rest as strictly.
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "flowindi/runtime/launch.h"
#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace {

using flowindi::testing::Binary;
using flowindi::testing::JsonNumber;
using flowindi::testing::UniqueDomain;
using flowindi::testing::UniqueVehicle;

struct Case {
  std::string profile;
  bool sim_time;
};

std::string Name(const Case& c) { return c.profile + (c.sim_time ? "_sim_time" : "_real_time"); }
std::string CaseName(const ::testing::TestParamInfo<Case>& info) { return Name(info.param); }
void PrintTo(const Case& c, std::ostream* os) { *os << Name(c); }

// The n after "key=" in a node's log, or -1.
long LogCount(const std::string& log, const std::string& key) {
  const std::size_t at = log.find(key + "=");
  return at == std::string::npos ? -1 : std::stol(log.substr(at + key.size() + 1));
}

class VisionEstimatorProcesses : public ::testing::TestWithParam<Case> {};

TEST_P(VisionEstimatorProcesses, AnswerEveryFrameOnceWithItsStamp) {
  const std::string& profile = GetParam().profile;
  const bool sim_time = GetParam().sim_time;
  std::vector<std::string> common = {"--vehicle",   UniqueVehicle("vis_" + profile),
                                     "--domain",    std::to_string(UniqueDomain()),
                                     "--profile",   profile,
                                     "--log-level", "info"};
  if (sim_time) common.push_back("--sim-time");
  const std::set<std::string> shm_before = flowindi::runtime::FastDdsShmFiles();
  // GIVEN the vision and estimator nodes, started as processes with their default configs
  std::vector<std::string> vision_args = common, estimator_args = common;
  vision_args.insert(vision_args.end(),
                     {"--config", flowindi::testing::SourceDir() + "/deploy/config/vision.pbtxt"});
  estimator_args.insert(estimator_args.end(), {"--config", flowindi::testing::SourceDir() +
                                                               "/deploy/config/estimator.pbtxt"});
  std::string vision_log, estimator_log;
  std::mutex log_mutex;
  flowindi::runtime::Subprocess vision({Binary("flowindi_vision"), vision_args, {}, "", {}},
                                       [&](const std::string& line, bool) {
                                         std::lock_guard<std::mutex> lock(log_mutex);
                                         vision_log += line + "\n";
                                       });
  flowindi::runtime::Subprocess estimator(
      {Binary("flowindi_estimator"), estimator_args, {}, "", {}},
      [&](const std::string& line, bool) {
        std::lock_guard<std::mutex> lock(log_mutex);
        estimator_log += line + "\n";
      });
  // WHEN a camera process flies a 6 s landing past them, in lockstep
  std::vector<std::string> camera_args = common;
  camera_args.insert(camera_args.end(), {"--duration", "6", "--timeout", "60"});
  const auto result =
      flowindi::testing::RunCommand(Binary("flowindi_test_camera"), camera_args, 240);
  const int vision_status = vision.Stop(std::chrono::seconds(10));
  const int estimator_status = estimator.Stop(std::chrono::seconds(10));
  std::printf("[ figures ] %s: %s", profile.c_str(), result.out.c_str());
  // THEN every frame got exactly one flow/raw and one flow/state, in order
  ASSERT_EQ(result.exit_status, 0) << result.out << result.err << vision_log << estimator_log;
  const double frames = JsonNumber(result.out, "frames");
  EXPECT_EQ(frames, 541);
  EXPECT_EQ(JsonNumber(result.out, "flow_raw"), frames);
  EXPECT_EQ(JsonNumber(result.out, "flow_state"), frames);
  EXPECT_EQ(JsonNumber(result.out, "missing"), 0);
  EXPECT_EQ(JsonNumber(result.out, "raw_duplicates"), 0);
  EXPECT_EQ(JsonNumber(result.out, "state_duplicates"), 0);
  EXPECT_EQ(JsonNumber(result.out, "raw_out_of_order"), 0);
  EXPECT_EQ(JsonNumber(result.out, "state_out_of_order"), 0);
  // AND the black frames were flagged, the rest valid and close to the truth
  EXPECT_EQ(JsonNumber(result.out, "dark_invalid"), JsonNumber(result.out, "dark_frames"));
  const double no_rotation = JsonNumber(result.out, "no_rotation");
  if (sim_time) {
    EXPECT_EQ(no_rotation, 0);
    EXPECT_EQ(LogCount(vision_log, "imu_late"), 0) << vision_log;
  } else {
    // Every frame measured without its rotation was one whose IMU came too late.
    EXPECT_LE(no_rotation, LogCount(vision_log, "imu_late")) << vision_log;
  }
  EXPECT_GE(JsonNumber(result.out, "raw_valid") + no_rotation, frames - 10 - 3);
  EXPECT_GT(JsonNumber(result.out, "compared"), 300);
  EXPECT_LT(JsonNumber(result.out, "divergence_rms"), 0.02);
  EXPECT_LT(JsonNumber(result.out, "lateral_rms"), 0.03);
  // AND both nodes stop cleanly on SIGTERM
  EXPECT_EQ(vision_status, 0) << vision_log;
  EXPECT_EQ(estimator_status, 0) << estimator_log;
  // Fast DDS 2.9 leaves its port segments in /dev/shm even after a clean exit; remove what
  // this run left unused, as the launcher does.
  const std::vector<std::string> removed = flowindi::runtime::RemoveOrphanedShm(shm_before);
  std::printf("[ shm ] %zu unused Fast DDS files of this run removed\n", removed.size());
}

INSTANTIATE_TEST_SUITE_P(Profiles, VisionEstimatorProcesses,
                         ::testing::Values(Case{"shm_udp", true}, Case{"shm", true},
                                           Case{"udp", true}, Case{"shm", false}),
                         CaseName);

}  // namespace
