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

#include "flight_truth.h"
#include "flowindi/runtime/launch.h"
#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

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
  const std::string scenario = WriteFaultScenario(dir);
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
  // AND the autopilot's failsafe took over within 200 ms of the last command and flew it to the
  // ground, never handing back to the resumed pipeline
  const FailsafeLanding landing = ExpectFailsafeLanding(flight.truth, flight.output);
  if (::testing::Test::HasFatalFailure()) return;
  const std::size_t last = truth.rows.size() - 1;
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
              process.c_str(), landing.outage_t_s, landing.outage_height_m,
              landing.reaction_s * 1e3, landing.max_thrust_step_N, landing.impact_speed_mps,
              timeouts.size());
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
