// A console restarted in flight (issue 19): a script whose first setpoint arms is a mission from
// its start, and is not replayed into a flight in progress; what shows a flight in progress is
// the controller's telemetry (hover, track, land or failsafe), and only fresh telemetry counts.
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/ground_station/console_session.h"
#include "recording_sink.h"

namespace gs = flowindi::ground_station;

namespace {

using gs::testing::RecordingSink;

// A session whose controller last reported `mode` at t = 1 s, run at `now_ns`.
struct Restart {
  explicit Restart(gs::ControllerMode mode, std::int64_t now = 1'100'000'000) : now_ns(now) {
    gs::TelemetryView telemetry;
    telemetry.mode = mode;
    status.OnTelemetry(telemetry, 1'000'000'000);
  }
  bool Run(const std::vector<std::string>& script) {
    gs::SessionEnvironment env;
    env.now_ns = [this] { return now_ns; };
    env.sleep = [this](double s) {
      now_ns += static_cast<std::int64_t>(s * 1e9);
      return true;
    };
    env.run_clock_ns = [this] { return now_ns; };
    env.flight_in_progress = [this] {
      ++checks;
      return status.FlightInProgress(now_ns);
    };
    gs::ConsoleLimits limits;
    gs::ConsoleSession session(limits, &status, &sink, env, &out, &err);
    return session.RunScript(script, "mission.console");
  }
  gs::ConsoleStatus status{1.0};  // telemetry older than 1 s is not fresh
  RecordingSink sink;
  std::int64_t now_ns;
  int checks = 0;
  std::ostringstream out, err;
};

const std::vector<std::string> kMission = {"at 0.10 arm", "at 0.15 land -0.2",
                                           "wait mode touchdown timeout 1"};

TEST(ConsoleRestart, AMissionIsNotReplayedIntoAFlightInProgress) {
  for (gs::ControllerMode mode : {gs::ControllerMode::kHover, gs::ControllerMode::kTrack,
                                  gs::ControllerMode::kLand, gs::ControllerMode::kFailsafe}) {
    // GIVEN a controller flying in `mode` WHEN a (restarted) console runs its mission
    Restart restart(mode);
    // THEN the script fails before its first setpoint: nothing sent, and why is said
    EXPECT_FALSE(restart.Run(kMission)) << static_cast<int>(mode);
    EXPECT_TRUE(restart.sink.sent.empty()) << static_cast<int>(mode);
    EXPECT_NE(restart.err.str().find("mission.console:1: the vehicle is already in flight"),
              std::string::npos)
        << restart.err.str();
    EXPECT_EQ(restart.checks, 1);
  }
}

TEST(ConsoleRestart, AMissionFliesFromIdleOrAfterTheFlight) {
  for (gs::ControllerMode mode :
       {gs::ControllerMode::kIdle, gs::ControllerMode::kDisarmed, gs::ControllerMode::kTouchdown}) {
    // GIVEN a controller not flying WHEN the mission runs THEN it arms and lands
    Restart restart(mode);
    restart.Run(kMission);  // (its wait times out: nothing answers)
    ASSERT_EQ(restart.sink.sent.size(), 2u) << static_cast<int>(mode) << restart.err.str();
    EXPECT_EQ(restart.sink.sent[0].mode_request, gs::ModeRequest::kArm);
    EXPECT_EQ(restart.sink.sent[1].mode_request, gs::ModeRequest::kLand);
  }
}

TEST(ConsoleRestart, OnlyFreshTelemetryShowsAFlight) {
  // GIVEN a controller that reported landing 2 s ago, longer than the link timeout
  Restart restart(gs::ControllerMode::kLand, 3'000'000'000);
  // WHEN the mission runs THEN it is sent: stale telemetry shows no flight
  restart.Run(kMission);
  EXPECT_EQ(restart.sink.sent.size(), 2u) << restart.err.str();
}

TEST(ConsoleRestart, AnOperatorsCommandToAFlyingVehicleIsNotRefused) {
  // GIVEN a hovering controller WHEN a script lands it (it does not arm)
  Restart restart(gs::ControllerMode::kHover);
  EXPECT_TRUE(restart.Run({"land -0.2"})) << restart.err.str();
  // THEN it is sent, without a check
  ASSERT_EQ(restart.sink.sent.size(), 1u);
  EXPECT_EQ(restart.sink.sent[0].mode_request, gs::ModeRequest::kLand);
  EXPECT_EQ(restart.checks, 0);
}

}  // namespace
