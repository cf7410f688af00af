// Bad values at run time in what the controller accepts (issue 19): flow states with NaN,
// infinities or values beyond any camera's range, repeated and reordered flow states, setpoints
// with NaN, infinite or out-of-range theta* or an unknown mode request, vehicle statuses with a
// NaN, infinite, negative or impossible hover thrust or sonar height, measured attitudes beyond
// any flight. Each is refused and counted (the node adds each to health's faults); none reaches a
// command: a bad flow state holds the last command, and a bad setpoint or status changes no
// command at all.
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/controller/applied_input_history.h"
#include "flowindi/controller/controller.h"

namespace {

using namespace flowindi::controller;
using flowindi::estimator::kMaxPlausibleFlowRadps;
using flowindi::estimator::kMaxPlausibleFlowRateRadps2;

constexpr std::int64_t kPeriodNs = 10'000'000;  // 100 Hz
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A landing's flow state at step k: the divergence tracking its setpoint with some noise-free
// wobble, so the identification has something to do.
FlowInput Sample(int k) {
  FlowInput input;
  input.stamp_ns = 1'000'000'000 + k * kPeriodNs;
  input.source_stamp_ns = input.stamp_ns - 3'000'000;
  input.flow_radps =
      Eigen::Vector3d(0.02 * std::sin(0.1 * k), 0.0, -0.1 + 0.02 * std::cos(0.07 * k));
  input.flow_rate_radps2 =
      Eigen::Vector3d(0.2 * std::cos(0.1 * k), 0.0, -0.14 * std::sin(0.07 * k));
  return input;
}

double Seconds(const FlowInput& input) {
  return static_cast<double>(input.stamp_ns) * 1e-9;
}

Controller Landing() {
  Controller controller{ControllerParams{}};
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm}), SetpointResult::kAccepted);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, -0.1}, ModeRequest::kLand}),
            SetpointResult::kAccepted);
  return controller;
}

TEST(ControllerBadFlow, EachBadFlowStateHoldsTheLastCommandAndIsCounted) {
  struct Case {
    const char* name;
    void (*spoil)(FlowInput*);
    std::uint64_t ControllerCounters::*counter;
  };
  const std::vector<Case> cases = {
      {"NaN flow", [](FlowInput* f) { f->flow_radps.z() = kNaN; },
       &ControllerCounters::nonfinite_inputs},
      {"infinite rate", [](FlowInput* f) { f->flow_rate_radps2.x() = -kInf; },
       &ControllerCounters::nonfinite_inputs},
      {"NaN age", [](FlowInput* f) { f->age_s = kNaN; }, &ControllerCounters::nonfinite_inputs},
      {"flow beyond range", [](FlowInput* f) { f->flow_radps.x() = 2.0 * kMaxPlausibleFlowRadps; },
       &ControllerCounters::implausible_inputs},
      {"rate beyond range",
       [](FlowInput* f) { f->flow_rate_radps2.z() = 2.0 * kMaxPlausibleFlowRateRadps2; },
       &ControllerCounters::implausible_inputs},
  };
  for (const Case& c : cases) {
    // GIVEN a landing flown for 50 steps
    Controller controller = Landing();
    for (int k = 0; k < 50; ++k) controller.Step(Sample(k), Seconds(Sample(k)));
    const Eigen::Vector3d last = controller.last_output().command.u;
    // WHEN the next flow state carries the bad value
    FlowInput bad = Sample(50);
    c.spoil(&bad);
    const StepOutput& out = controller.Step(bad, Seconds(bad));
    // THEN its command is the last one, held, still in the landing, and the fault is reported
    EXPECT_EQ(out.command.u, last) << c.name;
    EXPECT_TRUE(out.command.u.allFinite()) << c.name;
    EXPECT_EQ(out.command.mode, Mode::kLand) << c.name;
    EXPECT_NE(out.faults & fault::kCommandHeld, 0u) << c.name;
    EXPECT_EQ(controller.counters().*c.counter, 1u) << c.name;
    EXPECT_EQ(controller.counters().held_commands, 1u) << c.name;
    // AND the value is not what telemetry reports as the flow used
    EXPECT_TRUE(out.flow_radps.allFinite() && out.flow_rate_radps2.allFinite()) << c.name;
    EXPECT_LE(out.flow_radps.cwiseAbs().maxCoeff(), 1.0) << c.name;
    // AND the next good flow state flies on
    const StepOutput& next = controller.Step(Sample(51), Seconds(Sample(51)));
    EXPECT_EQ(next.faults & fault::kCommandHeld, 0u) << c.name;
    EXPECT_TRUE(next.command.u.allFinite()) << c.name;
  }
}

TEST(ControllerBadFlow, RepeatedAndReorderedFlowStatesAreStaleAndHeld) {
  // GIVEN a landing flown for 50 steps
  Controller controller = Landing();
  for (int k = 0; k < 50; ++k) controller.Step(Sample(k), Seconds(Sample(k)));
  const Eigen::Vector3d last = controller.last_output().command.u;
  // WHEN step 49 comes again, then step 45 (late), then one from before the clock went back
  FlowInput back = Sample(-500);
  for (const FlowInput& f : {Sample(49), Sample(45), back}) {
    const StepOutput& out = controller.Step(f, Seconds(Sample(49)));
    // THEN each holds the last command
    EXPECT_EQ(out.command.u, last);
    EXPECT_NE(out.faults & fault::kStaleInput, 0u);
  }
  EXPECT_EQ(controller.counters().stale_inputs, 3u);
  EXPECT_EQ(controller.mode(), Mode::kLand);
}

TEST(ControllerBadSetpoint, BadSetpointsAreRefusedCountedAndChangeNoCommand) {
  // GIVEN two landings flown on the same flow states; one is also sent, every 10 steps, a
  // setpoint with NaN, an infinite, an out-of-range or an ascending theta*, or an unknown request
  Controller clean = Landing(), dirty = Landing();
  const std::vector<SetpointInput> bad = {
      {{kNaN, 0.0, -0.1}, ModeRequest::kNone},
      {{0.0, kInf, -0.1}, ModeRequest::kTrack},
      {{0.0, 0.0, -50.0}, ModeRequest::kLand},
      {{5.0, 0.0, -0.1}, ModeRequest::kNone},
      {{0.0, 0.0, 0.3}, ModeRequest::kNone},  // landing needs theta_z* < 0
      {{0.0, 0.0, -0.1}, static_cast<ModeRequest>(99)},
  };
  const std::vector<SetpointResult> expected = {
      SetpointResult::kRejectedNonfinite,     SetpointResult::kRejectedNonfinite,
      SetpointResult::kRejectedOutOfRange,    SetpointResult::kRejectedOutOfRange,
      SetpointResult::kRejectedNotDescending, SetpointResult::kRejectedUnknown,
  };
  for (int k = 0; k < 80; ++k) {
    if (k % 10 == 5 && static_cast<std::size_t>(k / 10) < bad.size()) {
      const std::size_t i = static_cast<std::size_t>(k / 10);
      EXPECT_EQ(dirty.HandleSetpoint(bad[i]), expected[i]) << i;
    }
    const StepOutput& a = clean.Step(Sample(k), Seconds(Sample(k)));
    const StepOutput& b = dirty.Step(Sample(k), Seconds(Sample(k)));
    // THEN every command is the clean run's, to the last bit, and theta* never moved
    EXPECT_EQ(a.command.u, b.command.u) << k;
    EXPECT_EQ(b.command.mode, Mode::kLand) << k;
    EXPECT_EQ(b.setpoint_radps, Eigen::Vector3d(0.0, 0.0, -0.1)) << k;
  }
  // AND each was counted
  EXPECT_EQ(dirty.counters().rejected_setpoints, bad.size());
  EXPECT_EQ(clean.counters().rejected_setpoints, 0u);
}

TEST(ControllerBadStatus, AnUnusableHoverThrustOrSonarIsCountedAndNotUsed) {
  const std::vector<StatusInput> bad = {
      {.hover_thrust_N = kNaN}, {.hover_thrust_N = kInf}, {.hover_thrust_N = -3.0},
      {.hover_thrust_N = 1e6},  {.sonar_height_m = kNaN}, {.sonar_height_m = kInf},
      {.sonar_height_m = 1e6},
  };
  for (const StatusInput& status : bad) {
    // GIVEN an idle controller holding its trim (the model's hover thrust)
    Controller controller{ControllerParams{}};
    const double trim = controller.Step(Sample(0), Seconds(Sample(0))).command.u.z();
    // WHEN the status carries the bad value
    EXPECT_FALSE(controller.HandleStatus(status));
    // THEN it is counted, and the trim is still the model's
    EXPECT_EQ(controller.counters().rejected_statuses, 1u);
    const StepOutput& out = controller.Step(Sample(1), Seconds(Sample(1)));
    EXPECT_EQ(out.command.u.z(), trim) << status.hover_thrust_N << " " << status.sonar_height_m;
  }
  // AND a good status is taken (a hover thrust the autopilot knows, no sonar)
  Controller controller{ControllerParams{}};
  EXPECT_TRUE(controller.HandleStatus({.hover_thrust_N = 11.0, .sonar_height_m = -1.0}));
  EXPECT_EQ(controller.Step(Sample(0), Seconds(Sample(0))).command.u.z(), 11.0);
  EXPECT_EQ(controller.counters().rejected_statuses, 0u);
}

TEST(ControllerBadStatus, ABadStatusInFlightChangesNoCommand) {
  // GIVEN two landings on the same flow states, one sent a status with a NaN hover thrust and
  // an infinite sonar height every 7 steps
  Controller clean = Landing(), dirty = Landing();
  for (int k = 0; k < 60; ++k) {
    if (k % 7 == 3) dirty.HandleStatus({.hover_thrust_N = kNaN, .sonar_height_m = kInf});
    const StepOutput& a = clean.Step(Sample(k), Seconds(Sample(k)));
    const StepOutput& b = dirty.Step(Sample(k), Seconds(Sample(k)));
    // THEN the commands are the same to the last bit
    ASSERT_EQ(a.command.u, b.command.u) << k;
  }
  EXPECT_EQ(dirty.counters().rejected_statuses, 9u);
}

TEST(ControllerBadAppliedInput, AnAttitudeOrThrustBeyondAnyFlightIsNotKnown) {
  // GIVEN reports of the attitude and thrust flown at a frame
  AppliedInputHistory history;
  ASSERT_TRUE(history.AddAttitude(100, 0.1, -0.05));
  ASSERT_TRUE(history.AddThrust(100, 11.0));
  // WHEN the next reports are NaN, infinite or tilted past upside down
  EXPECT_FALSE(history.AddAttitude(200, kNaN, 0.0));
  EXPECT_FALSE(history.AddAttitude(300, 0.0, 2.0));
  EXPECT_FALSE(history.AddThrust(200, kInf));
  EXPECT_FALSE(history.AddThrust(300, kNaN));
  // THEN for those frames the applied input is not known (the model stands in), and the good
  // ones are still the good ones
  const AppliedInput at_300 = history.At(300, 1000);
  EXPECT_FALSE(at_300.attitude_known);
  EXPECT_FALSE(at_300.thrust_known);
  const AppliedInput at_150 = history.At(150, 1000);
  EXPECT_TRUE(at_150.attitude_known);
  EXPECT_EQ(at_150.pitch_rad, 0.1);
  EXPECT_EQ(at_150.thrust_N, 11.0);
  // AND a thrust the vehicle does not know (-1, VehicleStatus.idl) is no fault
  EXPECT_TRUE(history.AddThrust(400, -1.0));
  EXPECT_FALSE(history.At(400, 1000).thrust_known);
}

}  // namespace
