// The flight scenarios flown with a composed vehicle process (the vision, the estimator and the
// controller as components of one flowindi_container, DESIGN.md §9) and with a process each, in
// lockstep: the same frames to the last bit, and the same report.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "flight_outputs.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

// The report's figures of its landings, in order: touchdown, the height's exponent, the flow
// tracking over the descent. A hold's figures run to the end of the log, which ends when the
// console is done, a frame sooner or later: they are not compared.
std::vector<double> LandingFigures(const std::string& json) {
  const std::size_t from = json.find("\"landings\":");
  const std::size_t to = json.find("\"holds\":");
  if (from == std::string::npos || to == std::string::npos || to < from) return {};
  const std::string landings = json.substr(from, to - from);
  std::vector<double> figures;
  for (const char* key : {"touchdown_time_s", "touchdown_speed_mps", "fitted_exponent_per_s",
                          "tracking_rms_radps", "true_flow_tracking_rms_radps"}) {
    for (const double v : JsonNumbers(landings, key)) {
      // A null (not measured) compares as equal to another null.
      figures.push_back(std::isnan(v) ? std::numeric_limits<double>::lowest() : v);
    }
  }
  return figures;
}

class ComposedFlights : public ::testing::TestWithParam<std::string> {};

TEST_P(ComposedFlights, FlyTheSameFramesAndReportsAsSeparateProcesses) {
  // GIVEN a scenario flown through the whole pipeline in lockstep twice: the vision, the
  // estimator and the controller as a process each, then as the components of one vehicle
  // process (flowindi_container: one participant, samples passed inside it)
  std::vector<std::vector<std::string>> truth;
  std::vector<std::string> reports;
  for (const std::string container : {"", "vehicle"}) {
    TempDir dir("flight_composed");
    const std::string out = dir.path() + "/out";
    const auto run = RunCommand(Binary("flowindi_launch"),
                                {"flight", "--output", out, "--vehicle", UniqueVehicle("fc"),
                                 "--domain", std::to_string(UniqueDomain()), "--set",
                                 "scenario=" + GetParam(), "--set", "container=" + container},
                                900);
    const std::string output = run.out + run.err;
    ASSERT_EQ(run.exit_status, 0) << output.substr(output.size() > 6000 ? output.size() - 6000 : 0);
    // THEN each ran in the form asked for
    const bool composed = !container.empty();
    EXPECT_EQ(output.find("start process=vehicle") != std::string::npos, composed) << output;
    EXPECT_EQ(output.find("start process=vision") != std::string::npos, !composed) << output;
    // AND every frame was derotated with its own IMU sample, every setpoint on its frame
    EXPECT_NE(output.find("imu_late=0"), std::string::npos) << output;
    EXPECT_NE(output.find("late_setpoints=0"), std::string::npos) << output;
    truth.push_back(TruthRows(out + "/truth.csv"));
    reports.push_back(ReadFile(out + "/report/report.json"));
    ASSERT_FALSE(reports.back().empty()) << "no report.json in " << out << "/report";
  }
  // AND both flew the same frames to the last bit, up to the end of the shorter log
  const std::size_t frames = std::min(truth[0].size(), truth[1].size()) - 1;
  ASSERT_GT(frames, 90u * 10u) << "the logs end before the flight is over";
  for (std::size_t i = 0; i < frames; ++i) {
    ASSERT_EQ(truth[0][i], truth[1][i]) << "the runs part at row " << i;
  }
  // AND their reports give the same landing, to the last digit
  EXPECT_EQ(LandingFigures(reports[0]), LandingFigures(reports[1]))
      << reports[0] << "\n" << reports[1];
}

INSTANTIATE_TEST_SUITE_P(VisionInTheLoop, ComposedFlights,
                         ::testing::Values("paper_numerical_camera", "static_landing_010",
                                           "static_landing_020", "static_landing_030",
                                           "hover_moving_surface", "landing_moving_surface",
                                           "undulating_translation"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           return param.param;
                         });

}  // namespace
}  // namespace flowindi::testing
