// The console's command language and session: valid commands become the right setpoints,
// invalid ones are rejected with a message and send nothing, waits end on their condition or
// their timeout.
#include <cmath>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/ground_station/console_session.h"
#include "recording_sink.h"

namespace gs = flowindi::ground_station;

namespace {

gs::ConsoleLimits Limits() {
  gs::ConsoleLimits limits;
  limits.Validate();
  return limits;
}

std::string ErrorOf(std::string_view line) {
  const gs::ParseResult result = gs::ParseCommand(line, Limits());
  EXPECT_FALSE(result.command.has_value()) << line;
  return result.error;
}

gs::ConsoleCommand CommandOf(std::string_view line) {
  const gs::ParseResult result = gs::ParseCommand(line, Limits());
  EXPECT_TRUE(result.command.has_value()) << line << ": " << result.error;
  return result.command.value_or(gs::ConsoleCommand{});
}

using gs::testing::RecordingSink;

// A session on a manual clock: sleep() advances it, so waits are deterministic.
struct SessionFixture {
  gs::ConsoleStatus status{1.0};
  RecordingSink sink;
  std::int64_t now_ns = 1'000'000'000;
  std::function<void(std::int64_t)> on_sleep;  // lets a test change the world while waiting
  std::ostringstream out;
  std::ostringstream err;
  gs::ConsoleSession session{Limits(), &status, &sink, Environment(false), &out, &err};

  // `at` counts the same manual clock; scheduling as on simulation time, or not.
  gs::SessionEnvironment Environment(bool schedule) {
    gs::SessionEnvironment env;
    env.now_ns = [this] { return now_ns; };
    env.sleep = [this](double s) {
      now_ns += static_cast<std::int64_t>(std::llround(s * 1e9));
      if (on_sleep) on_sleep(now_ns);
      return true;
    };
    env.run_clock_ns = [this] { return now_ns; };
    env.schedule_at_stamp = schedule;
    env.schedule_lead_s = 0.5;
    return env;
  }
};

}  // namespace

TEST(ConsoleCommands, ValidCommandsParse) {
  EXPECT_EQ(CommandOf("arm").kind, gs::CommandKind::kArm);
  EXPECT_EQ(CommandOf("  hover  ").kind, gs::CommandKind::kHover);
  EXPECT_EQ(CommandOf("# a comment").kind, gs::CommandKind::kEmpty);
  EXPECT_EQ(CommandOf("").kind, gs::CommandKind::kEmpty);
  const gs::ConsoleCommand land = CommandOf("land -0.2");
  EXPECT_EQ(land.kind, gs::CommandKind::kLand);
  EXPECT_DOUBLE_EQ(land.flow_radps[2], -0.2);
  EXPECT_DOUBLE_EQ(CommandOf("land").flow_radps[2], -0.1);  // the configured default
  const gs::ConsoleCommand track = CommandOf("track 0 -0.8 -0.1");
  EXPECT_DOUBLE_EQ(track.flow_radps[1], -0.8);
  EXPECT_DOUBLE_EQ(track.flow_radps[2], -0.1);
  const gs::ConsoleCommand set = CommandOf("set y +0.3");
  EXPECT_EQ(set.axis, 1);
  EXPECT_DOUBLE_EQ(set.value, 0.3);
  const gs::ConsoleCommand wait = CommandOf("wait mode touchdown timeout 90");
  EXPECT_EQ(wait.condition.kind, gs::ConditionKind::kMode);
  EXPECT_EQ(wait.condition.mode, gs::ControllerMode::kTouchdown);
  EXPECT_DOUBLE_EQ(wait.timeout_s, 90.0);
  EXPECT_DOUBLE_EQ(CommandOf("wait link").timeout_s, 60.0);
  EXPECT_EQ(CommandOf("wait touchdown").condition.mode, gs::ControllerMode::kTouchdown);
  EXPECT_EQ(CommandOf("wait healthy controller").condition.node, "controller");
}

TEST(ConsoleCommands, InvalidValuesAreRejectedWithAnActionableMessage) {
  EXPECT_EQ(ErrorOf("land 0.1"),
            "land: theta_z* must be negative (approaching the surface), got 0.1 rad/s");
  EXPECT_EQ(ErrorOf("land -0.01"),
            "land: theta_z* = -0.01 rad/s is too slow; use at most -0.02 rad/s "
            "(console.min_landing_divergence_radps)");
  EXPECT_EQ(ErrorOf("land -0.9"),
            "land: theta_z* = -0.9 is outside [-0.5, 0] (console.max_divergence_radps)");
  EXPECT_EQ(ErrorOf("land nan"), "land: theta_z*: nan is not finite");
  EXPECT_EQ(ErrorOf("land -inf"), "land: theta_z*: -inf is not finite");
  EXPECT_EQ(ErrorOf("land -0.1x"), "land: theta_z*: '-0.1x' is not a number");
  EXPECT_EQ(ErrorOf("track 2 0 0"),
            "track: theta_x* = 2 is outside [-1.5, 1.5] (console.max_lateral_flow_radps)");
  EXPECT_EQ(ErrorOf("track 0 0"),
            "track: wrong number of arguments (2); usage: track <theta_x> <theta_y> <theta_z>");
  EXPECT_EQ(ErrorOf("set w 0.1"), "set: axis must be x, y or z, got 'w'");
  EXPECT_EQ(ErrorOf("set z 0.7"),
            "set: theta_z* = 0.7 is outside [-0.5, 0.5] (console.max_divergence_radps)");
  EXPECT_EQ(ErrorOf("hover now"), "hover: wrong number of arguments (1); usage: hover");
  EXPECT_EQ(ErrorOf("wait mode flying"),
            "wait mode: unknown mode 'flying' (idle, hover, track, land, touchdown, disarmed, "
            "failsafe)");
  EXPECT_EQ(ErrorOf("wait link timeout 0"),
            "wait: timeout = 0 s is outside (0, 3600] (console.max_wait_timeout_s)");
  EXPECT_EQ(ErrorOf("launch"), "unknown command 'launch' (type 'help' for the list)");
}

TEST(ConsoleCommands, LimitsAreValidatedWithTheirFieldNames) {
  gs::ConsoleLimits limits;
  limits.max_divergence_radps = 0.0;
  try {
    limits.Validate();
    FAIL();
  } catch (const std::invalid_argument& error) {
    EXPECT_EQ(std::string(error.what()).rfind("console.max_divergence_radps must be in (0, 5]", 0),
              0u);
  }
  limits = gs::ConsoleLimits{};
  limits.default_landing_divergence_radps = 0.1;
  EXPECT_THROW(limits.Validate(), std::invalid_argument);
}

TEST(ConsoleCommands, SetpointsKeepWhatACommandDoesNotChange) {
  const std::array<double, 3> current = {0.0, -0.8, -0.1};
  const auto land = gs::ToSetpoint(CommandOf("land -0.3"), current);
  EXPECT_EQ(land->mode_request, gs::ModeRequest::kLand);
  EXPECT_EQ(land->flow_radps, (std::array<double, 3>{0.0, -0.8, -0.3}));
  const auto hover = gs::ToSetpoint(CommandOf("hover"), current);
  EXPECT_EQ(hover->mode_request, gs::ModeRequest::kHover);
  EXPECT_EQ(hover->flow_radps, (std::array<double, 3>{0.0, 0.0, 0.0}));
  const auto set = gs::ToSetpoint(CommandOf("set x 0.2"), current);
  EXPECT_EQ(set->mode_request, gs::ModeRequest::kNone);
  EXPECT_EQ(set->flow_radps, (std::array<double, 3>{0.2, -0.8, -0.1}));
  EXPECT_EQ(gs::ToSetpoint(CommandOf("abort"), current)->mode_request, gs::ModeRequest::kAbort);
  EXPECT_EQ(gs::ToSetpoint(CommandOf("reset"), current)->mode_request, gs::ModeRequest::kReset);
  EXPECT_FALSE(gs::ToSetpoint(CommandOf("status"), current).has_value());
  EXPECT_FALSE(gs::ToSetpoint(CommandOf("wait link"), current).has_value());
}

TEST(ConsoleCommands, HelpCoversEveryCommand) {
  const std::string help = gs::HelpText();
  for (std::string_view word : gs::CommandWords()) {
    if (word == "exit") continue;
    EXPECT_NE(help.find(std::string(word)), std::string::npos) << word;
    EXPECT_FALSE(gs::HelpText(word).empty()) << word;
  }
  EXPECT_TRUE(gs::HelpText("fly").empty());
}

TEST(ConsoleSession, InvalidInputSendsNothing) {
  // GIVEN a session WHEN invalid lines are entered
  SessionFixture f;
  EXPECT_EQ(f.session.Execute("land 0.5"), gs::LineOutcome::kError);
  EXPECT_EQ(f.session.Execute("track 0 0 nan"), gs::LineOutcome::kError);
  EXPECT_EQ(f.session.Execute("set q 1"), gs::LineOutcome::kError);
  // THEN nothing was sent, and every error says so
  EXPECT_TRUE(f.sink.sent.empty());
  EXPECT_EQ(f.session.sent_count(), 0u);
  EXPECT_NE(f.err.str().find("land: theta_z* must be negative"), std::string::npos);
  EXPECT_NE(f.err.str().find("(nothing sent)"), std::string::npos);
  // AND a valid line afterwards is sent exactly once
  EXPECT_EQ(f.session.Execute("land -0.2"), gs::LineOutcome::kOk);
  ASSERT_EQ(f.sink.sent.size(), 1u);
  EXPECT_DOUBLE_EQ(f.sink.sent[0].flow_radps[2], -0.2);
}

TEST(ConsoleSession, SetChangesOneComponentOfTheSetpointInForce) {
  SessionFixture f;
  EXPECT_EQ(f.session.Execute("track 1.5 0 0"), gs::LineOutcome::kOk);
  EXPECT_EQ(f.session.Execute("set y -1.5"), gs::LineOutcome::kOk);
  EXPECT_EQ(f.sink.sent.back().flow_radps, (std::array<double, 3>{1.5, -1.5, 0.0}));
}

TEST(ConsoleSession, ScriptIsCheckedWholeBeforeAnythingIsSent) {
  // GIVEN a script whose third line is invalid
  SessionFixture f;
  const std::vector<std::string> script = {"arm", "hover", "land +0.1", "wait touchdown"};
  // WHEN it runs THEN it fails naming the line, and not even line 1 was sent
  EXPECT_FALSE(f.session.RunScript(script, "landing.txt"));
  EXPECT_TRUE(f.sink.sent.empty());
  EXPECT_NE(f.err.str().find("landing.txt:3: land: theta_z* must be negative"), std::string::npos);
  EXPECT_NE(f.err.str().find("script rejected, nothing sent"), std::string::npos);
}

TEST(ConsoleSession, WaitEndsWhenTheConditionHolds) {
  // GIVEN telemetry that reports touchdown 12 s after the wait starts
  SessionFixture f;
  const std::int64_t start = f.now_ns;
  f.on_sleep = [&](std::int64_t now) {
    gs::TelemetryView t;
    t.mode =
        now - start >= 12'000'000'000 ? gs::ControllerMode::kTouchdown : gs::ControllerMode::kLand;
    f.status.OnTelemetry(t, now);
  };
  // WHEN the script lands and waits
  const bool ok = f.session.RunScript({"land -0.1", "wait mode touchdown timeout 20"}, "s");
  // THEN it succeeds at 12 s
  EXPECT_TRUE(ok) << f.err.str();
  EXPECT_NEAR(static_cast<double>(f.now_ns - start) * 1e-9, 12.0, 0.02);
  EXPECT_NE(f.out.str().find("wait mode touchdown: reached after 12.0"), std::string::npos);
}

TEST(ConsoleSession, WaitTimesOutAndFailsTheScript) {
  // GIVEN telemetry stuck in land
  SessionFixture f;
  f.on_sleep = [&](std::int64_t now) {
    gs::TelemetryView t;
    t.mode = gs::ControllerMode::kLand;
    f.status.OnTelemetry(t, now);
  };
  // WHEN a script waits 5 s for touchdown THEN it fails at the timeout with the status
  const std::int64_t start = f.now_ns;
  EXPECT_FALSE(f.session.RunScript({"wait mode touchdown timeout 5", "hover"}, "s"));
  EXPECT_NEAR(static_cast<double>(f.now_ns - start) * 1e-9, 5.0, 0.02);
  EXPECT_NE(f.err.str().find("s:1: wait mode touchdown: timed out after 5 s; status: mode land"),
            std::string::npos);
  EXPECT_TRUE(f.sink.sent.empty());  // the line after the failure never ran
}

TEST(ConsoleStatus, LinkIsLostWhenTelemetryStops) {
  gs::ConsoleStatus status(0.5);
  gs::WaitCondition link;
  link.kind = gs::ConditionKind::kLink;
  EXPECT_FALSE(status.Satisfied(link, 0));
  gs::TelemetryView t;
  t.mode = gs::ControllerMode::kHover;
  t.effectiveness_inverse = {0.11, 0, 0, 0, -0.12, 0, 0, 0, 2.5};
  status.OnTelemetry(t, 1'000'000'000);
  EXPECT_TRUE(status.Satisfied(link, 1'400'000'000));
  EXPECT_FALSE(status.Satisfied(link, 1'600'000'000));
  const std::string line = status.StatusLine(1'100'000'000);
  EXPECT_NE(line.find("mode hover"), std::string::npos) << line;
  EXPECT_NE(line.find("diag(G+) [+0.110 -0.120 +2.500]"), std::string::npos) << line;
  EXPECT_NE(line.find("link ctrl ok 100ms"), std::string::npos) << line;
  EXPECT_NE(status.StatusLine(2'000'000'000).find("link ctrl LOST"), std::string::npos);
}

TEST(ConsoleStatus, SetpointConditionNeedsTheControllerToEchoTheLastSetpoint) {
  gs::ConsoleStatus status(1.0);
  gs::WaitCondition acknowledged;
  acknowledged.kind = gs::ConditionKind::kSetpoint;
  status.OnSent({0.0, 0.0, -0.2});
  gs::TelemetryView t;
  t.setpoint_radps = {0.0, 0.0, -0.1};
  status.OnTelemetry(t, 10);
  EXPECT_FALSE(status.Satisfied(acknowledged, 20));
  t.setpoint_radps = {0.0, 0.0, -0.2};
  status.OnTelemetry(t, 30);
  EXPECT_TRUE(status.Satisfied(acknowledged, 40));
}

TEST(ConsoleCommands, AtTakesATimeAndOneSetpointCommand) {
  const gs::ConsoleCommand arm = CommandOf("at 0.5 arm");
  EXPECT_EQ(arm.kind, gs::CommandKind::kArm);
  ASSERT_TRUE(arm.at_s.has_value());
  EXPECT_DOUBLE_EQ(*arm.at_s, 0.5);
  const gs::ConsoleCommand track = CommandOf("at 2 track 0 -0.8 -0.1");
  EXPECT_EQ(track.kind, gs::CommandKind::kTrack);
  EXPECT_DOUBLE_EQ(track.flow_radps[1], -0.8);
  EXPECT_DOUBLE_EQ(*track.at_s, 2.0);
  EXPECT_FALSE(CommandOf("arm").at_s.has_value());
  // The inner command is checked as on its own, and only setpoint commands may be scheduled.
  EXPECT_NE(ErrorOf("at 1 land 0.3").find("at: "), std::string::npos);
  EXPECT_NE(ErrorOf("at 1 wait link").find("sends no setpoint"), std::string::npos);
  EXPECT_NE(ErrorOf("at 1").find("give a time and a setpoint command"), std::string::npos);
  EXPECT_NE(ErrorOf("at soon arm").find("at: time"), std::string::npos);
  EXPECT_NE(ErrorOf("at -1 arm").find("outside [0, 86400]"), std::string::npos);
  EXPECT_NE(ErrorOf("at 1 at 2 arm").find("at: "), std::string::npos);
}

TEST(ConsoleSession, AtOnSimulationTimeSendsAheadStampedWithItsTime) {
  // GIVEN a session scheduling in simulation time, 0.5 s ahead, at t = 0
  SessionFixture f;
  f.now_ns = 0;
  gs::ConsoleSession session(Limits(), &f.status, &f.sink, f.Environment(true), &f.out, &f.err);
  // WHEN a mission schedules arm at 0.2 s and land at 2 s
  ASSERT_TRUE(session.RunScript({"at 0.2 arm", "at 2 land -0.2"}, "mission"));
  // THEN arm goes out at once and land at 1.5 s, each stamped with the time it takes effect
  ASSERT_EQ(f.sink.sent.size(), 2u);
  EXPECT_EQ(f.sink.sent[0].mode_request, gs::ModeRequest::kArm);
  EXPECT_EQ(f.sink.sent[0].at_stamp_ns, std::optional<std::int64_t>(200'000'000));
  EXPECT_EQ(f.sink.sent[1].mode_request, gs::ModeRequest::kLand);
  EXPECT_EQ(f.sink.sent[1].at_stamp_ns, std::optional<std::int64_t>(2'000'000'000));
  EXPECT_EQ(f.now_ns, 1'500'000'000);
  EXPECT_NE(f.out.str().find("to take effect at t = 2.000 s"), std::string::npos) << f.out.str();
  EXPECT_TRUE(f.err.str().empty()) << f.err.str();
  // AND one scheduled for a time already past still goes, stamped, with a warning
  ASSERT_EQ(session.Execute("at 1 hover"), gs::LineOutcome::kOk);
  EXPECT_EQ(f.sink.sent.back().at_stamp_ns, std::optional<std::int64_t>(1'000'000'000));
  EXPECT_NE(f.err.str().find("the setpoint applies late"), std::string::npos) << f.err.str();
}

TEST(ConsoleSession, AtOnTheWallClockWaitsAndSendsForArrival) {
  // GIVEN a session not on simulation time, its run clock at 0
  SessionFixture f;
  f.now_ns = 0;
  // WHEN a script schedules arm at 1.5 s
  ASSERT_EQ(f.session.Execute("at 1.5 arm"), gs::LineOutcome::kOk);
  // THEN it is sent at 1.5 s, to apply on arrival
  ASSERT_EQ(f.sink.sent.size(), 1u);
  EXPECT_FALSE(f.sink.sent[0].at_stamp_ns.has_value());
  EXPECT_EQ(f.now_ns, 1'500'000'000);
}
