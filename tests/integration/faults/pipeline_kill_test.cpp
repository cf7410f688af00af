// Fault campaign (issue 19): the vision, the estimator and the console killed with SIGKILL in the
// middle of a lockstep landing flown by the flight launch file (deploy/launch/flight.pbtxt, every
// component its own process over DDS). Two changes to the flight make the fault observable in
// simulated time: the simulator advances without a frame's command after 100 ms of wall time
// (timing.lockstep_timeout_action CONTINUE) instead of failing the run, so that the simulated
// autopilot's command timeout takes over as on a vehicle; and the killed process has the launch
// policy under test (RESTART for the vision and the estimator, IGNORE for the console).
#include <signal.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "../launch/flight_outputs.h"
#include "flowindi/runtime/launch.h"
#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

constexpr double kFrame_s = 1.0 / 90.0;   // the scenario's camera rate
constexpr double kCommandTimeout_s = 0.2;  // the simulated autopilot's failsafe.command_timeout_s
// Largest thrust change from one frame to the next while the failsafe flies the vehicle [N]:
// its descent loop (gain 3/s, 0.536 kg) moves the thrust by about 1.6 N per m/s of speed error,
// and the speed error changes by a fraction of 1 m/s per frame; a stale or resumed setpoint
// applied instead would jump by the difference to the controller's thrust.
constexpr double kMaxThrustStep_N = 0.5;

// The truth log's rows as numbers, by column name.
struct Truth {
  std::map<std::string, std::size_t> column;
  std::vector<std::vector<double>> rows;
  double at(std::size_t row, const std::string& name) const { return rows[row][column.at(name)]; }
  double t_s(std::size_t row) const { return at(row, "stamp_ns") * 1e-9; }
};

Truth ReadTruth(const std::string& path) {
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
std::vector<std::pair<long, double>> LockstepTimeouts(const std::string& output) {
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
std::optional<std::pair<long, double>> OutageStart(
    const std::vector<std::pair<long, double>>& timeouts, std::size_t length) {
  for (std::size_t i = 0; i + length <= timeouts.size(); ++i) {
    if (timeouts[i + length - 1].first - timeouts[i].first == static_cast<long>(length - 1)) {
      return timeouts[i];
    }
  }
  return std::nullopt;
}

// The flight launch file with `policy` (e.g. "on_exit: RESTART") for the process `name`: its
// own on_exit line replaced, or the policy added after its name.
std::string FlightLaunchWith(const std::string& name, const std::string& policy) {
  std::string text = ReadFile(BinDir() + "/../share/flowindi/launch/flight.pbtxt");
  const std::string anchor = "process {\n  name: \"" + name + "\"";
  const std::size_t at = text.find(anchor);
  if (at == std::string::npos) return "";
  const std::size_t block_end = text.find("\n}", at);
  const std::size_t on_exit = text.find("on_exit:", at);
  if (on_exit != std::string::npos && on_exit < block_end) {
    text.erase(on_exit, text.find('\n', on_exit) - on_exit);
    text.insert(on_exit, policy);
  } else {
    text.insert(at + anchor.size(), "\n  " + policy);
  }
  return text;
}

struct KilledFlight {
  std::string output;
  std::optional<int> exit_status;
  Truth truth;
  std::vector<std::string> shm_left;
};

// Flies static_landing_020 with `process` under `policy`, and kills it with SIGKILL once the
// simulator reports t = 5 s (at about 0.75 m, a third of the way into the landing's 14 s
// descent from 2 m; a little later in simulated time on an idle machine, that runs the lockstep
// faster than real time).
KilledFlight FlyAndKill(const std::string& process, const std::string& policy) {
  TempDir dir("faults_kill_" + process);
  const std::string scenario = dir.WriteFile(
      "landing.pbtxt",
      ReadFile(SourceDir() + "/deploy/config/scenarios/static_landing_020.pbtxt") +
          "timing { lockstep_timeout_s: 0.1 lockstep_timeout_action: CONTINUE }\n");
  const std::string launch = FlightLaunchWith(process, policy);
  EXPECT_FALSE(launch.empty());
  const std::string launch_path = dir.WriteFile("flight.pbtxt", launch);
  const std::string vehicle = UniqueVehicle("fk" + process.substr(0, 3));
  const std::string out = dir.path() + "/out";
  const std::set<std::string> shm_before = runtime::FastDdsShmFiles();
  ShmWatch shm_watch(CommandLineContains(vehicle));

  CapturedOutput captured;
  runtime::ProcessSpec spec;
  spec.executable = Binary("flowindi_launch");
  spec.args = {launch_path, "--output", out, "--vehicle", vehicle,
               "--domain", std::to_string(UniqueDomain()), "--set", "scenario=" + scenario};
  runtime::Subprocess launcher(spec, captured.Handler());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(240);
  while (captured.Get().find("simulation progress t_s=5") == std::string::npos &&
         std::chrono::steady_clock::now() < deadline && launcher.Running()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<pid_t> victims;
  for (pid_t pid : ProcessesWith(vehicle)) {
    const std::string cmdline = ReadFile("/proc/" + std::to_string(pid) + "/cmdline");
    const std::string executable = cmdline.substr(0, cmdline.find('\0'));
    if (std::filesystem::path(executable).filename() == "flowindi_" + process) victims.push_back(pid);
  }
  EXPECT_EQ(victims.size(), 1u) << "flowindi_" << process << " processes of " << vehicle;
  for (pid_t pid : victims) kill(pid, SIGKILL);

  KilledFlight flight;
  flight.exit_status = launcher.Wait(std::chrono::seconds(600));
  if (!flight.exit_status) launcher.Stop();
  flight.output = captured.Get();
  flight.truth = ReadTruth(out + "/truth.csv");
  const auto left = RemoveShmLeftBy(shm_watch, shm_before);
  flight.shm_left.assign(left.begin(), left.end());
  EXPECT_TRUE(ProcessesWith(vehicle).empty()) << "processes of " << vehicle << " left";
  KeepForInspection({out});
  return flight;
}

std::string Tail(const std::string& text) {
  return text.substr(text.size() > 8000 ? text.size() - 8000 : 0);
}

// A pipeline stage killed and restarted by the launcher: the autopilot's failsafe flies the
// vehicle down, and the restarted stage's output, though it reaches the controller again, never
// reaches the motors before an operator's reset.
void ExpectFailsafeLandingAndSafeResume(const std::string& process, const std::string& resumed) {
  const KilledFlight flight = FlyAndKill(process, "on_exit: RESTART restart_delay_s: 3");
  const Truth& truth = flight.truth;
  ASSERT_GT(truth.rows.size(), 90u) << Tail(flight.output);
  ASSERT_TRUE(flight.exit_status.has_value()) << Tail(flight.output);
  // THEN the launcher restarted it once, as its policy says
  EXPECT_NE(flight.output.find("restart process=" + process + " attempt=1"), std::string::npos)
      << Tail(flight.output);
  EXPECT_EQ(flight.output.find("attempt=2"), std::string::npos) << Tail(flight.output);
  // AND the commands stopped in the descent, between 0.3 m and 1.95 m above the ground
  const auto outage = OutageStart(LockstepTimeouts(flight.output), 5);
  ASSERT_TRUE(outage.has_value()) << Tail(flight.output);
  const double outage_t_s = outage->second;
  std::size_t row = 0;
  while (row < truth.rows.size() && truth.t_s(row) < outage_t_s) ++row;
  ASSERT_LT(row, truth.rows.size());
  EXPECT_GT(truth.at(row, "height_above_surface_m"), 0.3);
  EXPECT_LT(truth.at(row, "height_above_surface_m"), 1.95);
  // AND the autopilot's failsafe engaged within its 200 ms command timeout (a frame of slack
  // either side: the last command came a frame before the first frame without one), not before
  std::size_t onset = 0;
  while (onset < truth.rows.size() && truth.at(onset, "failsafe") == 0.0) ++onset;
  ASSERT_LT(onset, truth.rows.size()) << "no failsafe";
  const double reaction_s = truth.t_s(onset) - outage_t_s;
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
    EXPECT_EQ(truth.at(contact, "failsafe"), 1.0) << "failsafe released at t = " << truth.t_s(contact);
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
  const std::size_t last = truth.rows.size() - 1;
  EXPECT_EQ(truth.at(last, "crashed"), 0.0);
  EXPECT_LT(truth.at(last, "impact_speed_mps"), 1.0);
  // AND the restarted process took its place in the lockstep again: it processed frames, and
  // frames after its return were answered (the simulator stopped timing out)
  const std::regex counted(process + " +\\| .* stopped " + resumed + "=([0-9]+)");
  std::smatch match;
  ASSERT_TRUE(std::regex_search(flight.output, match, counted)) << Tail(flight.output);
  EXPECT_GT(std::stol(match[1]), 100) << match[0];
  const auto timeouts = LockstepTimeouts(flight.output);
  EXPECT_LT(timeouts.back().second, truth.t_s(last) - 1.0) << "the lockstep never resumed";
  // AND the launcher removed the shared memory the killed process left
  EXPECT_TRUE(flight.shm_left.empty()) << flight.shm_left.front();
  std::printf("%s killed at t = %.3f s (height %.2f m): failsafe after %.0f ms, thrust step "
              "<= %.3f N, touchdown at %.2f m/s; %zu frames advanced without a command\n",
              process.c_str(), outage_t_s, truth.at(row, "height_above_surface_m"),
              reaction_s * 1e3, max_step_N, truth.at(last, "impact_speed_mps"), timeouts.size());
}

TEST(PipelineKilledInDescent, VisionRestartedWhileTheFailsafeLands) {
  // GIVEN a lockstep landing, the vision under the RESTART policy
  // WHEN the vision is killed with SIGKILL in the descent
  ExpectFailsafeLandingAndSafeResume("vision", "frames");
}

TEST(PipelineKilledInDescent, EstimatorRestartedWhileTheFailsafeLands) {
  // GIVEN a lockstep landing, the estimator under the RESTART policy
  // WHEN the estimator is killed with SIGKILL in the descent
  ExpectFailsafeLandingAndSafeResume("estimator", "flow_raw_in");
}

TEST(PipelineKilledInDescent, ConsoleKilledTheVehicleLandsOnItsLastSetpoint) {
  // GIVEN a lockstep landing whose console (the ground station) runs under IGNORE
  // WHEN the console is killed with SIGKILL in the descent
  const KilledFlight flight = FlyAndKill("console", "on_exit: IGNORE");
  const Truth& truth = flight.truth;
  ASSERT_GT(truth.rows.size(), 90u) << Tail(flight.output);
  // THEN the launcher reports its death and lets the flight go on
  EXPECT_NE(flight.output.find("exited process=console how=\"killed by SIGKILL\""),
            std::string::npos)
      << Tail(flight.output);
  // AND the vehicle never notices: the controller holds the last setpoint (transient local), its
  // commands keep coming (no failsafe), and it lands gently
  for (std::size_t i = 0; i < truth.rows.size(); ++i) {
    ASSERT_EQ(truth.at(i, "failsafe"), 0.0) << "failsafe at t = " << truth.t_s(i);
  }
  const std::size_t last = truth.rows.size() - 1;
  EXPECT_EQ(truth.at(last, "touchdown"), 1.0);
  EXPECT_EQ(truth.at(last, "crashed"), 0.0);
  EXPECT_LT(truth.at(last, "impact_speed_mps"), 1.0);
  // AND the run ends when the simulator completes it, its verdict the report's
  ASSERT_TRUE(flight.exit_status.has_value());
  EXPECT_NE(flight.output.find("exited process=simulation"), std::string::npos);
  EXPECT_TRUE(flight.shm_left.empty()) << flight.shm_left.front();
}

}  // namespace
}  // namespace flowindi::testing
