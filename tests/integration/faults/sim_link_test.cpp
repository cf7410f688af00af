// Fault campaign (issue 19): the simulator's link to the vehicle stopped and restarted in the
// middle of a lockstep landing. The flight launch file runs across the network namespaces of
// deploy/netns/hosts.sh (DESIGN.md §9): the simulator, which plays the vehicle's sensors and
// autopilot, on the simulation host; vision, estimator and controller on the vehicle; recorder
// and console on the ground station; all over UDP. The link is the simulation host's cable to
// the switch (its veth port on the hub's bridge): set down, every sample between the simulated
// vehicle and its onboard pipeline is lost both ways, while the simulated vehicle flies on;
// set up again, the same participants find each other again. This is the layout's own link
// (the hal's UDP link to Paparazzi on a Bebop): killing the simulation process instead would
// take the vehicle with it.
//
// As in the kill test, the simulator advances without a frame's command after 100 ms of wall
// time (timing.lockstep_timeout_action CONTINUE), so that the simulated autopilot's command
// timeout takes over as on a vehicle. Where namespaces cannot be made (no root, no
// CAP_NET_ADMIN) it is skipped.
#include <unistd.h>

#include <chrono>
#include <cstdio>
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

// Frames the simulator advances without a command before the link comes back: 40 frames are
// 0.44 s of simulated time, twice the autopilot's command timeout.
constexpr std::size_t kOutageFrames = 40;

std::string HostsScript() {
  return SourceDir() + "/deploy/netns/hosts.sh";
}

std::string Tail(const std::string& text) {
  return text.substr(text.size() > 8000 ? text.size() - 8000 : 0);
}

// The hosts of one test, taken down however the test ends.
struct Hosts {
  std::string prefix;
  ~Hosts() { RunCommand(HostsScript(), {"down", prefix}, 60.0); }
  std::string Host(const std::string& role) const { return prefix + role; }
  // The simulation host's cable at the switch.
  CommandResult SetSimulationLink(bool up) const {
    return RunCommand(
        "ip", {"-n", prefix + "hub", "link", "set", prefix + "simh", up ? "up" : "down"}, 30.0);
  }
};

TEST(SimulatorLinkCut, TheFailsafeLandsAndTheRestoredLinkAppliesNoStaleCommand) {
  const auto check = RunCommand(HostsScript(), {"check"}, 30.0);
  if (check.exit_status != 0) {
    GTEST_SKIP() << "network namespaces cannot be made here: " << check.out << check.err;
  }
  // GIVEN the three hosts, and a lockstep landing of static_landing_020 across them
  Hosts hosts{"l" + std::to_string(getpid() % 100000)};
  const auto up = RunCommand(HostsScript(), {"up", hosts.prefix}, 60.0);
  ASSERT_EQ(up.exit_status, 0) << up.out << up.err;
  TempDir dir("faults_sim_link");
  const std::string scenario = WriteFaultScenario(dir);
  const std::string vehicle = UniqueVehicle("flink");
  const std::string out = dir.path() + "/out";
  const std::set<std::string> shm_before = runtime::FastDdsShmFiles();
  ShmWatch shm_watch(CommandLineContains(vehicle));
  CapturedOutput captured;
  runtime::ProcessSpec spec;
  spec.executable = Binary("flowindi_launch");
  spec.args = {"flight",
               "--output",
               out,
               "--vehicle",
               vehicle,
               "--domain",
               std::to_string(UniqueDomain()),
               "--profile",
               "udp",
               "--netns",
               "simulation=" + hosts.Host("sim"),
               "--netns",
               "vehicle=" + hosts.Host("veh"),
               "--netns",
               "ground_station=" + hosts.Host("gs"),
               "--set",
               "scenario=" + scenario};
  runtime::Subprocess launcher(spec, captured.Handler());

  // WHEN the simulator reports t = 5 s (the descent, about 0.75 m up), its link goes down
  const auto wait_for = [&](const std::function<bool(const std::string&)>& done, int seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (!done(captured.Get()) && std::chrono::steady_clock::now() < deadline &&
           launcher.Running()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return done(captured.Get());
  };
  ASSERT_TRUE(wait_for(
      [](const std::string& o) { return o.find("simulation progress t_s=5") != std::string::npos; },
      300))
      << Tail(captured.Get());
  const std::size_t timeouts_before = LockstepTimeouts(captured.Get()).size();
  ASSERT_EQ(hosts.SetSimulationLink(false).exit_status, 0);
  // AND comes back once the simulator has advanced kOutageFrames frames without a command
  const bool outage_seen = wait_for(
      [&](const std::string& o) {
        return LockstepTimeouts(o).size() >= timeouts_before + kOutageFrames;
      },
      120);
  ASSERT_EQ(hosts.SetSimulationLink(true).exit_status, 0);
  ASSERT_TRUE(outage_seen) << Tail(captured.Get());
  const auto at_restore = LockstepTimeouts(captured.Get());
  const double restored_t_s = at_restore.back().second;

  const std::optional<int> exit_status = launcher.Wait(std::chrono::seconds(600));
  if (!exit_status) launcher.Stop();
  const std::string output = captured.Get();
  const Truth truth = ReadTruth(out + "/truth.csv");
  KeepForInspection({out});
  ASSERT_TRUE(exit_status.has_value()) << Tail(output);
  ASSERT_GT(truth.rows.size(), 90u) << Tail(output);

  // THEN the autopilot's failsafe took over 200 ms after the last command came through, and
  // flew the vehicle to the ground: the commands that came over the restored link (the pipeline
  // answers frames again) never reached the motors
  const FailsafeLanding landing = ExpectFailsafeLanding(truth, output);
  if (::testing::Test::HasFatalFailure()) return;
  // AND the link did come back: the simulator's frames were answered again (the lockstep stopped
  // timing out well before the end of the run)
  const auto timeouts = LockstepTimeouts(output);
  const std::size_t last = truth.rows.size() - 1;
  EXPECT_LT(timeouts.back().second, truth.t_s(last) - 1.0) << "the lockstep never resumed";
  // AND the controller, without a flow state for longer than its fault timeout (0.3 s), went
  // to its own failsafe and stayed there: the restored link handed it no landing back either
  EXPECT_NE(output.find("controller mode_change from=land to=failsafe"), std::string::npos)
      << Tail(output);
  EXPECT_EQ(output.find("mode_change from=failsafe"), std::string::npos) << Tail(output);
  // AND nothing is left: processes and shared memory
  EXPECT_TRUE(ProcessesWith(vehicle).empty()) << "processes of " << vehicle << " left";
  const auto left = RemoveShmLeftBy(shm_watch, shm_before);
  EXPECT_TRUE(left.empty()) << *left.begin();
  std::printf(
      "link cut at t = %.3f s (height %.2f m), back at t = %.3f s: failsafe after %.0f "
      "ms, thrust step <= %.3f N, touchdown at %.2f m/s; %zu frames advanced without a "
      "command, the last at t = %.3f s\n",
      landing.outage_t_s, landing.outage_height_m, restored_t_s, landing.reaction_s * 1e3,
      landing.max_thrust_step_N, landing.impact_speed_mps, timeouts.size(), timeouts.back().second);
}

}  // namespace
}  // namespace flowindi::testing
