// What the fault campaign's flights read back (issue 19): the simulator's truth log by column,
// and the frames its lockstep advanced past without their command (a fault's outage, in
// simulated time). Shared by the kill test and the link test.
#pragma once

#include <cmath>
#include <cstddef>
#include <map>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "../launch/flight_outputs.h"

namespace flowindi::testing {

constexpr double kFrame_s = 1.0 / 90.0;    // the scenario's camera rate
constexpr double kCommandTimeout_s = 0.2;  // the simulated autopilot's failsafe.command_timeout_s
// Largest thrust change from one frame to the next while the failsafe flies the vehicle [N]:
// its descent loop (gain 3/s, 0.536 kg) moves the thrust by about 1.6 N per m/s of speed error,
// and the speed error changes by a fraction of 1 m/s per frame; a stale or resumed setpoint
// applied instead would jump by the difference to the controller's thrust.
constexpr double kMaxThrustStep_N = 0.5;

// static_landing_020 in `dir`, its simulator advancing without a frame's command after 100 ms
// of wall time (timing.lockstep_timeout_action CONTINUE) instead of failing the run, so that the
// simulated autopilot's command timeout takes over as on a vehicle; returns its path.
inline std::string WriteFaultScenario(const TempDir& dir) {
  return dir.WriteFile(
      "landing.pbtxt",
      ReadFile(SourceDir() + "/deploy/config/scenarios/static_landing_020.pbtxt") +
          "timing { lockstep_timeout_s: 0.1 lockstep_timeout_action: CONTINUE }\n");
}

// The truth log's rows as numbers, by column name.
struct Truth {
  std::map<std::string, std::size_t> column;
  std::vector<std::vector<double>> rows;
  double at(std::size_t row, const std::string& name) const { return rows[row][column.at(name)]; }
  double t_s(std::size_t row) const { return at(row, "stamp_ns") * 1e-9; }
};

inline Truth ReadTruth(const std::string& path) {
  Truth truth;
  const std::vector<std::string> lines = TruthRows(path);
  if (lines.empty()) return truth;
  std::istringstream header(lines.front());
  std::size_t index = 0;
  for (std::string name; std::getline(header, name, ',');) truth.column[name] = index++;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::istringstream line(lines[i]);
    std::vector<double> row;
    for (std::string cell; std::getline(line, cell, ',');) row.push_back(std::stod(cell));
    if (row.size() == truth.column.size()) truth.rows.push_back(row);  // a row cut short: ignored
  }
  return truth;
}

// The frames the simulator advanced past without their command, in order.
inline std::vector<std::pair<long, double>> LockstepTimeouts(const std::string& output) {
  std::vector<std::pair<long, double>> frames;
  const std::regex pattern("lockstep_timeout .*for frame ([0-9]+) \\(t = ([0-9.]+) s\\)");
  for (auto it = std::sregex_iterator(output.begin(), output.end(), pattern);
       it != std::sregex_iterator(); ++it) {
    frames.emplace_back(std::stol((*it)[1]), std::stod((*it)[2]));
  }
  return frames;
}

// The first frame of the first run of `length` consecutive frames without a command: where the
// outage began (a single late command on a loaded machine is not one).
inline std::optional<std::pair<long, double>> OutageStart(
    const std::vector<std::pair<long, double>>& timeouts, std::size_t length) {
  for (std::size_t i = 0; i + length <= timeouts.size(); ++i) {
    if (timeouts[i + length - 1].first - timeouts[i].first == static_cast<long>(length - 1)) {
      return timeouts[i];
    }
  }
  return std::nullopt;
}

// What ExpectFailsafeLanding measured.
struct FailsafeLanding {
  double outage_t_s = 0.0;         // [s] simulated time of the first frame without a command
  double outage_height_m = 0.0;    // [m] above the surface then
  double reaction_s = 0.0;         // [s] from there to the autopilot's failsafe
  double max_thrust_step_N = 0.0;  // [N] largest change a frame under the failsafe
  double impact_speed_mps = 0.0;   // [m/s] at touchdown
};

// A flight whose commands stopped in the descent (a fault upstream of the autopilot): the
// commands stopped between 0.3 m and 1.95 m above the ground; the simulated autopilot's
// failsafe engaged 200 ms later (a frame or two of slack either side: the last command came a
// frame before the first frame without one), not before; from then on it flew the vehicle to
// the ground without ever handing back (no stale or resumed setpoint applied), the thrust moving
// by at most kMaxThrustStep_N a frame, touching down below 1 m/s, not crashed.
inline void ExpectFailsafeLandingInto(const Truth& truth, const std::string& output,
                                      FailsafeLanding* result) {
  // the commands stopped in the descent, between 0.3 m and 1.95 m above the ground
  const auto outage = OutageStart(LockstepTimeouts(output), 5);
  ASSERT_TRUE(outage.has_value()) << "no outage";
  const double outage_t_s = outage->second;
  result->outage_t_s = outage_t_s;
  std::size_t row = 0;
  while (row < truth.rows.size() && truth.t_s(row) < outage_t_s) ++row;
  ASSERT_LT(row, truth.rows.size());
  EXPECT_GT(truth.at(row, "height_above_surface_m"), 0.3);
  EXPECT_LT(truth.at(row, "height_above_surface_m"), 1.95);
  result->outage_height_m = truth.at(row, "height_above_surface_m");
  // AND the autopilot's failsafe engaged within its 200 ms command timeout (a frame of slack
  // either side: the last command came a frame before the first frame without one), not before
  std::size_t onset = 0;
  while (onset < truth.rows.size() && truth.at(onset, "failsafe") == 0.0) ++onset;
  ASSERT_LT(onset, truth.rows.size()) << "no failsafe";
  const double reaction_s = truth.t_s(onset) - outage_t_s;
  result->reaction_s = reaction_s;
  EXPECT_GE(reaction_s, kCommandTimeout_s - 2.0 * kFrame_s);
  EXPECT_LE(reaction_s, kCommandTimeout_s + 2.0 * kFrame_s);
  // AND from then on the failsafe flies it down to the ground: it never hands back to the
  // resumed pipeline (no stale or resumed setpoint applied), the thrust moves smoothly, and it
  // touches down at the failsafe's bounded descent speed, not crashed
  double max_step_N = 0.0;
  double max_step_t_s = 0.0;
  bool impact = false;
  std::size_t contact = onset;
  for (; contact < truth.rows.size() && truth.at(contact, "contact") == 0.0; ++contact) {
    EXPECT_EQ(truth.at(contact, "failsafe"), 1.0)
        << "failsafe released at t = " << truth.t_s(contact);
    // The thrust moves smoothly until the ground stops the descent (the gear's impact reverses
    // the vertical speed, and the failsafe's speed loop answers it).
    if (contact > onset && truth.at(contact, "vz_mps") < 0.0 && !impact) {
      const double step_N =
          std::abs(truth.at(contact, "thrust_N") - truth.at(contact - 1, "thrust_N"));
      if (step_N > max_step_N) {
        max_step_N = step_N;
        max_step_t_s = truth.t_s(contact);
      }
    }
    impact = impact || (contact > onset && truth.at(contact, "vz_mps") >= 0.0);
  }
  ASSERT_LT(contact, truth.rows.size()) << "no touchdown";
  EXPECT_LE(max_step_N, kMaxThrustStep_N) << "at t = " << max_step_t_s;
  result->max_thrust_step_N = max_step_N;
  const std::size_t last = truth.rows.size() - 1;
  EXPECT_EQ(truth.at(last, "crashed"), 0.0);
  EXPECT_LT(truth.at(last, "impact_speed_mps"), 1.0);
  result->impact_speed_mps = truth.at(last, "impact_speed_mps");
}

inline FailsafeLanding ExpectFailsafeLanding(const Truth& truth, const std::string& output) {
  FailsafeLanding result;
  ExpectFailsafeLandingInto(truth, output, &result);
  return result;
}

}  // namespace flowindi::testing
