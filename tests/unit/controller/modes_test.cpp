// The mode machine, the lockstep contract and the fault handling of the controller core
// (issue 3: "Faults: NaN in the flow state, a frozen flow state, an out-of-range setpoint: each
// held safe and reported"; DESIGN.md §7: one command per flow state).
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "flowindi/controller/controller.h"

namespace {

using namespace flowindi::controller;

constexpr std::int64_t kPeriodNs = 10'000'000;  // 100 Hz

FlowInput Sample(int k, const Eigen::Vector3d& flow = Eigen::Vector3d(0.0, 0.0, -0.1),
                 const Eigen::Vector3d& rate = Eigen::Vector3d::Zero()) {
  FlowInput input;
  input.stamp_ns = 1'000'000'000 + k * kPeriodNs;
  input.source_stamp_ns = input.stamp_ns - 3'000'000;
  input.flow_radps = flow;
  input.flow_rate_radps2 = rate;
  return input;
}

double Seconds(const FlowInput& input) {
  return static_cast<double>(input.stamp_ns) * 1e-9;
}

class ModeMachine : public ::testing::Test {
 protected:
  void Land() {
    ASSERT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm}), SetpointResult::kAccepted);
    ASSERT_EQ(controller.HandleSetpoint({{0, 0, -0.1}, ModeRequest::kLand}),
              SetpointResult::kAccepted);
  }
  // Flies k samples of a steady descent; returns the last output.
  const StepOutput& Fly(int from, int count) {
    for (int k = from; k < from + count; ++k) controller.Step(Sample(k), Seconds(Sample(k)));
    return controller.last_output();
  }
  Controller controller{ControllerParams{}};
};

TEST_F(ModeMachine, StartsIdleDisarmedAndHoldsTrim) {
  const StepOutput& out = controller.Step(Sample(0), Seconds(Sample(0)));
  EXPECT_EQ(out.command.mode, Mode::kIdle);
  EXPECT_FALSE(out.command.armed);
  EXPECT_DOUBLE_EQ(out.command.u.z(), 1.2 * kStandardGravity);
  EXPECT_EQ(out.faults, 0u);
}

TEST_F(ModeMachine, EngagingNeedsArmingFirst) {
  // GIVEN a disarmed controller WHEN land is requested THEN it is refused and reported
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, -0.1}, ModeRequest::kLand}),
            SetpointResult::kRejectedTransition);
  const StepOutput& out = controller.Step(Sample(0), Seconds(Sample(0)));
  EXPECT_EQ(out.command.mode, Mode::kIdle);
  EXPECT_NE(out.faults & fault::kSetpointRejected, 0u);
  // AND the flag is reported once, not forever
  EXPECT_EQ(controller.Step(Sample(1), Seconds(Sample(1))).faults & fault::kSetpointRejected, 0u);
}

TEST_F(ModeMachine, ArmHoverTrackLandTouchdownDisarm) {
  Land();
  EXPECT_EQ(controller.mode(), Mode::kLand);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kHover}), SetpointResult::kAccepted);
  EXPECT_EQ(controller.mode(), Mode::kHover);
  const StepOutput& hover = controller.Step(Sample(0), Seconds(Sample(0)));
  EXPECT_EQ(hover.setpoint_radps, Eigen::Vector3d::Zero());  // hover means theta* = 0
  EXPECT_TRUE(hover.command.armed);
  EXPECT_EQ(controller.HandleSetpoint({{0.2, -0.1, 0.05}, ModeRequest::kTrack}),
            SetpointResult::kAccepted);
  EXPECT_EQ(controller.Step(Sample(1), Seconds(Sample(1))).setpoint_radps,
            Eigen::Vector3d(0.2, -0.1, 0.05));
  // WHEN the autopilot reports contact THEN touchdown, motors off; after the delay, disarmed
  controller.HandleSetpoint({{0, 0, -0.2}, ModeRequest::kLand});
  controller.HandleStatus({.landed = true});
  const StepOutput& touchdown = controller.Step(Sample(2), Seconds(Sample(2)));
  EXPECT_EQ(touchdown.command.mode, Mode::kTouchdown);
  EXPECT_FALSE(touchdown.command.armed);
  EXPECT_EQ(touchdown.command.u, Eigen::Vector3d::Zero());
  const int after = 2 + static_cast<int>(1.0 / 0.01) + 1;  // touchdown_disarm_delay_s = 1
  EXPECT_EQ(controller.Step(Sample(after), Seconds(Sample(after))).command.mode, Mode::kDisarmed);
  // AND reset brings it back to idle, disarmed
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kReset}), SetpointResult::kAccepted);
  EXPECT_EQ(controller.mode(), Mode::kIdle);
  EXPECT_FALSE(controller.armed());
}

TEST_F(ModeMachine, DisarmInFlightIsRefusedAbortIsNot) {
  Land();
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kDisarm}),
            SetpointResult::kRejectedTransition);
  EXPECT_EQ(controller.mode(), Mode::kLand);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kAbort}), SetpointResult::kAccepted);
  const StepOutput& out = controller.Step(Sample(0), Seconds(Sample(0)));
  EXPECT_EQ(out.command.mode, Mode::kFailsafe);
  EXPECT_TRUE(out.command.failsafe);
  EXPECT_TRUE(out.command.armed);  // the autopilot's failsafe descends under power
}

TEST_F(ModeMachine, TheAutopilotsFailsafeTakesOver) {
  Land();
  controller.HandleStatus({.failsafe = true});
  EXPECT_EQ(controller.mode(), Mode::kFailsafe);
  // AND while it lasts the controller does not engage again
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kReset});
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kHover}),
            SetpointResult::kRejectedTransition);
}

TEST_F(ModeMachine, OutOfRangeSetpointsAreRefusedAndTheOldOneKept) {
  Land();
  Fly(0, 5);
  // WHEN theta* beyond the limit, NaN, a land request that climbs, or an unknown request come
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, -5.0}, ModeRequest::kNone}),
            SetpointResult::kRejectedOutOfRange);
  EXPECT_EQ(controller.HandleSetpoint({{std::nan(""), 0, -0.1}, ModeRequest::kTrack}),
            SetpointResult::kRejectedNonfinite);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0.1}, ModeRequest::kLand}),
            SetpointResult::kRejectedNotDescending);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, 0.1}, ModeRequest::kNone}),
            SetpointResult::kRejectedNotDescending);
  EXPECT_EQ(controller.HandleSetpoint({{0, 0, -0.1}, static_cast<ModeRequest>(42)}),
            SetpointResult::kRejectedUnknown);
  // THEN the landing goes on with the old theta*, and the next step reports the rejection
  const StepOutput& out = controller.Step(Sample(5), Seconds(Sample(5)));
  EXPECT_EQ(out.command.mode, Mode::kLand);
  EXPECT_EQ(out.setpoint_radps, Eigen::Vector3d(0, 0, -0.1));
  EXPECT_NE(out.faults & fault::kSetpointRejected, 0u);
  EXPECT_EQ(controller.counters().rejected_setpoints, 5u);
  EXPECT_TRUE(out.command.u.allFinite());
}

TEST_F(ModeMachine, EveryFlowStateGetsOneCommandWithItsStamps) {
  // GIVEN samples that are good, NaN, invalid, repeated (frozen) and old, in any mode
  Land();
  std::vector<FlowInput> inputs;
  for (int k = 0; k < 10; ++k) inputs.push_back(Sample(k));
  inputs[3].flow_radps.x() = std::numeric_limits<double>::quiet_NaN();
  inputs[5].valid = false;
  inputs[6] = inputs[5];  // frozen: the same stamp again
  inputs[8].age_s = 5.0;  // the estimator lost its input long ago
  std::uint64_t sequence = 0;
  for (const FlowInput& input : inputs) {
    // WHEN each is stepped THEN it gets its own command with its stamps, a fresh sequence
    // number and a finite output
    const StepOutput& out = controller.Step(input, Seconds(input));
    EXPECT_EQ(out.command.stamp_ns, input.stamp_ns);
    EXPECT_EQ(out.command.source_stamp_ns, input.source_stamp_ns);
    EXPECT_EQ(out.command.sequence_number, ++sequence);
    EXPECT_TRUE(out.command.u.allFinite());
    EXPECT_TRUE(out.flow_radps.allFinite());
  }
  EXPECT_EQ(controller.counters().steps, inputs.size());
}

TEST_F(ModeMachine, NanInTheFlowStateHoldsTheLastCommandAndIsReported) {
  Land();
  const Eigen::Vector3d before = Fly(0, 20).command.u;
  FlowInput bad = Sample(20);
  bad.flow_rate_radps2.z() = std::numeric_limits<double>::infinity();
  bad.flow_radps.y() = std::numeric_limits<double>::quiet_NaN();
  const StepOutput& out = controller.Step(bad, Seconds(bad));
  EXPECT_EQ(out.command.u, before);
  EXPECT_EQ(out.command.mode, Mode::kLand);
  EXPECT_NE(out.faults & fault::kNonfiniteInput, 0u);
  EXPECT_NE(out.faults & fault::kCommandHeld, 0u);
  EXPECT_TRUE(out.flow_radps.allFinite());  // the NaN never reaches telemetry either
  EXPECT_EQ(controller.counters().nonfinite_inputs, 1u);
  // AND the next good sample flies on
  const StepOutput& next = controller.Step(Sample(21), Seconds(Sample(21)));
  EXPECT_EQ(next.faults, 0u);
}

TEST_F(ModeMachine, AFrozenFlowStateIsHeldThenFailsafe) {
  // GIVEN a landing WHEN the estimator keeps sending its last sample (same stamps)
  Land();
  const Eigen::Vector3d before = Fly(0, 20).command.u;
  const FlowInput frozen = Sample(19);
  double now_s = Seconds(frozen);
  int held = 0;
  while (controller.mode() == Mode::kLand && held < 1000) {
    now_s += 0.01;
    const StepOutput& out = controller.Step(frozen, now_s);
    if (out.command.mode != Mode::kLand) break;
    // THEN each is answered with the last command, flagged stale and held
    EXPECT_EQ(out.command.u, before);
    EXPECT_EQ(out.faults & (fault::kStaleInput | fault::kCommandHeld),
              fault::kStaleInput | fault::kCommandHeld);
    ++held;
  }
  // AND after safety.fault_failsafe_timeout_s (0.3 s) without good input: failsafe
  EXPECT_EQ(controller.mode(), Mode::kFailsafe);
  EXPECT_NEAR(held, 29, 2);
  EXPECT_TRUE(controller.last_output().command.failsafe);
}

TEST_F(ModeMachine, AClockBehindTheLastGoodSampleDoesNotShortenTheFailsafeTimeout) {
  // GIVEN a landing whose node clock (sim/clock, on its own reader) lags its flow states by
  // 90 ms, then catches up
  Land();
  for (int k = 0; k < 20; ++k) controller.Step(Sample(k), Seconds(Sample(k)) - 0.09);
  // WHEN the estimator reports invalid flow from then on
  int held = 0;
  for (int k = 20; k < 100 && controller.mode() == Mode::kLand; ++k) {
    FlowInput invalid = Sample(k);
    invalid.valid = false;
    if (controller.Step(invalid, Seconds(invalid)).command.mode == Mode::kLand) ++held;
  }
  // THEN the failsafe comes after fault_failsafe_timeout_s (0.3 s) past the last good sample,
  // not 90 ms sooner: a clock behind a sample it reads is late, the sample is not early
  EXPECT_EQ(controller.mode(), Mode::kFailsafe);
  EXPECT_EQ(held, 29);
}

TEST(Faults, RepeatedValuesWithFreshStampsCountAsFrozenWhenEnabled) {
  ControllerParams params;
  params.safety.frozen_sample_limit = 10;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, -0.1}, ModeRequest::kLand});
  std::uint32_t faults = 0;
  int first_stale = -1;
  for (int k = 0; k < 20; ++k) {
    faults = controller.Step(Sample(k), Seconds(Sample(k))).faults;
    if ((faults & fault::kStaleInput) != 0 && first_stale < 0) first_stale = k;
  }
  EXPECT_EQ(first_stale, 9);  // the tenth bit-identical sample
}

TEST(Faults, AnOldSampleIsStaleByTheNodeClock) {
  Controller controller{ControllerParams{}};
  const FlowInput input = Sample(0);
  EXPECT_EQ(controller.Step(input, Seconds(input) + 0.5).faults & fault::kStaleInput,
            fault::kStaleInput);
}

TEST(LowHeight, TheShutdownFiresInLandModeOnlyAndReportsIt) {
  // GIVEN the identified height source and an initial estimate for 2 cm above the surface
  ControllerParams params;
  params.initial_estimate.height_m = 0.02;
  params.rls.excitation_radps2.setZero();
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kHover});
  // The estimate only counts once identification updated it: feed changing rates.
  auto sample = [](int k) {
    return Sample(k, Eigen::Vector3d(0, 0, -0.1),
                  Eigen::Vector3d(0.01 * (k % 2), -0.01 * (k % 3), 0.02 * (k % 2)));
  };
  for (int k = 0; k < 20; ++k) controller.Step(sample(k), Seconds(sample(k)));
  // THEN hovering low is allowed
  EXPECT_EQ(controller.mode(), Mode::kHover);
  EXPECT_GE(controller.last_output().height_estimate_m, 0.0);
  EXPECT_LT(controller.last_output().height_estimate_m, params.safety.low_height_shutdown_m);
  // WHEN landing THEN after low_height_confirm_samples samples the controller shuts down
  controller.HandleSetpoint({{0, 0, -0.1}, ModeRequest::kLand});
  std::uint32_t faults = 0;
  int k = 20;
  for (; k < 40 && controller.mode() == Mode::kLand; ++k) {
    faults = controller.Step(sample(k), Seconds(sample(k))).faults;
  }
  EXPECT_EQ(k - 20, static_cast<int>(params.safety.low_height_confirm_samples));
  EXPECT_EQ(controller.mode(), Mode::kTouchdown);
  EXPECT_NE(faults & fault::kLowHeightShutdown, 0u);
  EXPECT_EQ(controller.last_output().command.u, Eigen::Vector3d::Zero());
}

TEST(Saturation, CommandsStayWithinTheLimitsAndAreFlagged) {
  // GIVEN a controller told to track a large flow with a large initial G-dagger
  ControllerParams params;
  params.initial_estimate.height_m = 50.0;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{1.0, -1.0, 0.8}, ModeRequest::kTrack});
  const StepOutput& out = controller.Step(Sample(0, Eigen::Vector3d::Zero()), Seconds(Sample(0)));
  // THEN every input is at its limit (+theta_x needs pitch up, -theta_y roll up since
  // G-dagger_yy < 0, +theta_z thrust up) and flagged
  EXPECT_DOUBLE_EQ(out.command.u.x(), params.limits.max_pitch_rad);
  EXPECT_DOUBLE_EQ(out.command.u.y(), params.limits.max_roll_rad);
  EXPECT_DOUBLE_EQ(out.command.u.z(), params.limits.max_thrust_N);
  EXPECT_EQ(out.command.saturation, saturation::kPitch | saturation::kRoll | saturation::kThrust);
}

TEST(AntiWindup, TheIntegralDoesNotGrowWhileItsInputIsSaturated) {
  // GIVEN an integral gain and a thrust pinned at its upper limit by a large setpoint error
  ControllerParams params;
  params.dims = 1;
  params.gains.ki = Eigen::Vector3d::Constant(2.0);
  params.gains.integral_limit_rad = Eigen::Vector3d::Constant(10.0);
  params.initial_estimate.height_m = 50.0;
  params.rls.excitation_radps2.setZero();
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, 0.8}, ModeRequest::kTrack});
  // y_z stays at 0 (the vehicle cannot follow): the error is -0.8 all along
  for (int k = 0; k < 100; ++k) {
    controller.Step(Sample(k, Eigen::Vector3d::Zero()), Seconds(Sample(k)));
  }
  const StepOutput& out = controller.last_output();
  EXPECT_EQ(out.command.saturation, saturation::kThrust);
  // THEN it integrated only the first sample's interval (before saturation), not 1 s of error
  EXPECT_GT(out.integral_rad.z(), -0.8 * 0.011);
  EXPECT_LE(out.integral_rad.z(), 0.0);
}

TEST(VerticalOnly, PitchAndRollAreHeldLevel) {
  ControllerParams params;
  params.dims = 1;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0.3, 0.3, -0.1}, ModeRequest::kLand});
  const StepOutput& out =
      controller.Step(Sample(0, Eigen::Vector3d(0.5, -0.5, 0.0)), Seconds(Sample(0)));
  EXPECT_EQ(out.command.u.x(), 0.0);
  EXPECT_EQ(out.command.u.y(), 0.0);
  EXPECT_LT(out.command.u.z(), 1.2 * kStandardGravity);  // descending
  EXPECT_EQ(out.dims, 1);
  EXPECT_EQ(out.effectiveness_inverse(0, 0), 0.0);
  EXPECT_GT(out.effectiveness_inverse(2, 2), 0.0);
}

}  // namespace
