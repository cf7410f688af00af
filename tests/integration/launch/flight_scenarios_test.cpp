// The README's main job, flown for every scenario of the paper (paper_numerical with vision as
// paper_numerical_camera: the paper's model moves its attitude at once, which no camera can
// be derotated through; paper_numerical itself flies on ideal flow, without vision): the flight
// launch file (deploy/launch/flight.pbtxt) starts simulator, vision, estimator, controller,
// recorder and the scripted console as separate processes over DDS, in lockstep, with vision
// in the loop (rendered images, FAST + pyramidal LK), and ends with the flight report. The
// test reads the report's JSON and checks each goal itself: touchdown detected, touchdown speed,
// the height's exponent within 15 % of theta_z*/c_z, and the flow tracking RMS. And a mission
// flown twice flies the same frames, bit for bit (DESIGN.md §7): its setpoints are scheduled
// in simulation time, and each frame is derotated with the same IMU samples.
#include <algorithm>
#include <cmath>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "flight_outputs.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

struct Case {
  std::string scenario;
  bool landing;               // a landing (else a hover that must hold the flow)
  double max_lateral_rms;     // true lateral flow minus setpoint, over the descent or the hover
  double max_divergence_rms;  // measured divergence minus setpoint
};

// The report's landing: a touchdown under 1 m/s, the height's exponent within 15 % of
// theta_z*/c_z.
void ExpectGentleLandingAtTheSetpointRate(const std::string& json) {
  const auto touchdown = JsonNumbers(json, "touchdown_time_s");
  ASSERT_EQ(touchdown.size(), 1u) << json;
  EXPECT_TRUE(std::isfinite(touchdown[0])) << "no touchdown";
  const auto speed = JsonNumbers(json, "touchdown_speed_mps");
  ASSERT_EQ(speed.size(), 1u);
  EXPECT_LT(speed[0], 1.0);
  const auto fitted = JsonNumbers(json, "fitted_exponent_per_s");
  const auto expected = JsonNumbers(json, "expected_exponent_per_s");
  ASSERT_EQ(fitted.size(), 1u);
  ASSERT_EQ(expected.size(), 1u);
  EXPECT_NEAR(fitted[0], expected[0], 0.15 * std::abs(expected[0]));
}

class FlightScenarios : public ::testing::TestWithParam<Case> {};

TEST_P(FlightScenarios, TheWholePipelineFliesTheScenario) {
  const Case& c = GetParam();
  TempDir dir("flight_" + c.scenario);
  const std::string out = dir.path() + "/out";

  // WHEN the flight launch file runs the scenario: its flight block names the mission and the
  // configs
  const auto run = RunCommand(Binary("flowindi_launch"),
                              {"flight", "--output", out, "--vehicle", UniqueVehicle("fl"),
                               "--domain", std::to_string(UniqueDomain()), "--set",
                               "scenario=" + c.scenario},
                              900);

  // THEN the run succeeds, with every process accounted for and the report written
  EXPECT_EQ(run.exit_status, 0) << run.out.substr(run.out.size() > 6000 ? run.out.size() - 6000 : 0)
                                << run.err;
  const std::string json = ReadFile(out + "/report/report.json");
  ASSERT_FALSE(json.empty()) << "no report.json in " << out << "/report";
  std::cout << ReadFile(out + "/report/report.txt");

  if (c.landing) {
    // AND it touched down gently, the height decaying at the setpoint's rate
    ExpectGentleLandingAtTheSetpointRate(json);
  } else {
    // AND no landing, the flow held at the setpoint
    EXPECT_TRUE(JsonNumbers(json, "touchdown_time_s").empty()) << json;
    EXPECT_FALSE(JsonNumbers(json, "samples").empty()) << "no hover in " << json;
  }
  // AND the flow tracked its setpoint: lateral by the truth, divergence by the measurement
  const auto rms = JsonNumbers(json, "true_flow_tracking_rms_radps");
  ASSERT_GE(rms.size(), 3u) << json;
  EXPECT_LT(rms[0], c.max_lateral_rms);
  EXPECT_LT(rms[1], c.max_lateral_rms);
  const auto measured = JsonNumbers(json, "tracking_rms_radps");
  ASSERT_GE(measured.size(), 3u);
  EXPECT_LT(measured[2], c.max_divergence_rms);
}

TEST(FlightScenarios, TheIdealFlowScenarioFliesWithoutVisionOrEstimator) {
  // GIVEN the paper's numerical simulation, ideal_flow enabled in its file: the simulator
  // publishes flow/state itself
  TempDir dir("flight_ideal");
  const std::string out = dir.path() + "/out";
  // WHEN the flight launch file runs it
  const auto run = RunCommand(Binary("flowindi_launch"),
                              {"flight", "--output", out, "--vehicle", UniqueVehicle("fi"),
                               "--domain", std::to_string(UniqueDomain()), "--set",
                               "scenario=paper_numerical"},
                              900);
  const std::string output = run.out + run.err;
  // THEN no vision and no estimator ran beside it, and the landing met the report's goals
  EXPECT_EQ(run.exit_status, 0) << output.substr(output.size() > 6000 ? output.size() - 6000 : 0);
  EXPECT_EQ(output.find("start process=vision"), std::string::npos) << output;
  EXPECT_EQ(output.find("start process=estimator"), std::string::npos) << output;
  EXPECT_NE(output.find("start process=controller"), std::string::npos) << output;
  const std::string json = ReadFile(out + "/report/report.json");
  ASSERT_FALSE(json.empty()) << "no report.json in " << out << "/report";
  std::cout << ReadFile(out + "/report/report.txt");
  ExpectGentleLandingAtTheSetpointRate(json);
}

TEST(FlightScenarios, TheSameMissionFliesTheSameFramesOnEveryRunAndFromACopyOfItsFile) {
  // GIVEN the static landing at -0.3 flown twice, through the whole pipeline, in lockstep: by
  // name, then from a copy of its file in a folder of its own (bare names in its flight block
  // then fall back to the project's missions and configs)
  TempDir copy_dir("flight_copy");
  const std::string copy = copy_dir.WriteFile(
      "my_landing.pbtxt", ReadFile(SourceDir() + "/deploy/config/scenarios/static_landing_030.pbtxt"));
  std::vector<std::vector<std::string>> truth;
  for (const std::string& scenario : {std::string("static_landing_030"), copy}) {
    TempDir dir("flight_twice");
    const std::string out = dir.path() + "/out";
    const auto result = RunCommand(
        Binary("flowindi_launch"),
        {"flight", "--output", out, "--vehicle", UniqueVehicle("ft"), "--domain",
         std::to_string(UniqueDomain()), "--set", "scenario=" + scenario},
        900);
    ASSERT_EQ(result.exit_status, 0) << result.out << result.err;
    // THEN every scheduled setpoint reached the controller before its frame
    const std::string output = result.out + result.err;
    EXPECT_NE(output.find("scheduled_setpoints=2 late_setpoints=0"), std::string::npos) << output;
    // AND every frame was derotated with its own IMU sample, not measured at the IMU deadline
    EXPECT_NE(output.find("imu_late=0"), std::string::npos) << output;
    // AND none without its rotation, by the vision's last count (its stopped line): a frame 0
    // answered before its IMU sample came left the next frames without theirs, and the two
    // flights parted at the landing
    const std::size_t missing = output.rfind("imu_missing=");
    ASSERT_NE(missing, std::string::npos) << output;
    EXPECT_EQ(std::stol(output.substr(missing + 12)), 0) << output.substr(missing, 200);
    truth.push_back(TruthRows(out + "/truth.csv"));
  }
  // AND the two flights are the same to the last bit, frame by frame, up to the end of the
  // shorter log (the run ends when the mission's console is done, a little later or sooner,
  // and a log cut short may end in half a row)
  const std::size_t frames = std::min(truth[0].size(), truth[1].size()) - 1;
  ASSERT_GT(frames, 90u * 10u) << "the logs end before the landing";
  for (std::size_t i = 0; i < frames; ++i) {
    ASSERT_EQ(truth[0][i], truth[1][i]) << "the runs part at row " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    VisionInTheLoop, FlightScenarios,
    ::testing::Values(Case{"paper_numerical_camera", true, 0.1, 0.1},
                      Case{"static_landing_010", true, 0.05, 0.1},
                      Case{"static_landing_020", true, 0.05, 0.1},
                      Case{"static_landing_030", true, 0.05, 0.1},
                      Case{"hover_moving_surface", false, 0.1, 0.05},
                      Case{"landing_moving_surface", true, 0.15, 0.1},
                      // the terrain's crests pass under the camera: the divergence is rougher
                      Case{"undulating_translation", true, 0.2, 0.15}),
    [](const ::testing::TestParamInfo<Case>& param) { return param.param.scenario; });

}  // namespace
}  // namespace flowindi::testing
