// The options the controller adds to the paper's identification, each on its own (issue 15,
// point 3): the sign projection, the step limit and the excitation hold of the RLS; the
// prediction of G-dagger with the divergence; u_k from what the vehicle reports it flies with
// instead of a model; and the divergence's second opinion on the low-height shutdown.
#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>

#include "flowindi/controller/applied_input_history.h"
#include "flowindi/controller/controller.h"
#include "flowindi/controller/effectiveness_estimator.h"
#include "flowindi/controller/indi_law.h"

namespace {

using namespace flowindi::controller;
using Vector1 = Eigen::Matrix<double, 1, 1>;

Vector1 One(double v) { return Vector1::Constant(v); }

TEST(SignProjection, ADiagonalElementNeverCrossesZero) {
  // GIVEN G-dagger's diagonal starting at +2, with the sign projection
  RlsParams rls;
  rls.forgetting_factor = 0.5;
  rls.diagonal = true;
  rls.keep_diagonal_sign = true;
  EffectivenessEstimator<1> estimator(Variant::kProposedInverse, rls);
  estimator.Reset(Vector1::Constant(2.0));
  // WHEN the pairs say the element is -1 (noise that would turn the law against itself)
  for (int k = 1; k <= 50; ++k) estimator.Update(One(-1.0 * (k % 2 ? 1 : -1)), One(k % 2 ? 1 : -1));
  // THEN it stops at its floor, 1e-3 of the initial, on the initial's side of zero
  EXPECT_DOUBLE_EQ(estimator.applied_inverse()(0, 0), 2e-3);
  // AND without the projection the same pairs take it below zero
  rls.keep_diagonal_sign = false;
  EffectivenessEstimator<1> free(Variant::kProposedInverse, rls);
  free.Reset(Vector1::Constant(2.0));
  for (int k = 1; k <= 50; ++k) free.Update(One(-1.0 * (k % 2 ? 1 : -1)), One(k % 2 ? 1 : -1));
  EXPECT_LT(free.applied_inverse()(0, 0), -0.9);
}

TEST(StepLimit, OneOutlierPairMovesTheEstimateByAtMostTheLimit) {
  // GIVEN an estimate at the truth 0.5 and a limit of 5 % per update
  RlsParams rls;
  rls.forgetting_factor = 0.9;
  rls.max_relative_step = 0.05;
  EffectivenessEstimator<1> estimator(Variant::kProposedInverse, rls);
  estimator.Reset(Vector1::Constant(0.5));
  // WHEN one pair says 50 (a noisy pair aligned with the instrument could)
  estimator.Update(One(50.0), One(1.0));
  // THEN the estimate moved by 5 % of itself, no more
  EXPECT_NEAR(estimator.applied_inverse()(0, 0), 0.525, 1e-12);
  // AND consistent pairs still reach a new truth, 5 % at a time
  for (int k = 0; k < 200; ++k) estimator.Update(One(0.1 * (k % 2 ? 1 : -1)), One(k % 2 ? 1 : -1));
  EXPECT_NEAR(estimator.applied_inverse()(0, 0), 0.1, 1e-3);
}

TEST(ExcitationHold, EachChipIsHeldForTheConfiguredSteps) {
  // GIVEN a law whose virtual control is its excitation alone (no gains, no error), chips held
  // for 4 steps
  IndiLaw<1>::Settings settings;
  settings.excitation_amplitude = One(0.1);
  settings.excitation_hold_steps = 4;
  settings.u_min = One(-100.0);
  settings.u_max = One(100.0);
  IndiLaw<1> law(settings, Variant::kProposedInverse, RlsParams{});
  law.Engage(One(0.0), Vector1::Constant(1.0));
  IndiLaw<1>::Result result;
  std::vector<double> nu;
  for (int k = 0; k < 64; ++k) {
    law.Step(One(0.0), One(0.0), One(0.0), 0.01, true, One(0.0), 0, &result);
    nu.push_back(result.virtual_control[0]);
  }
  // THEN nu is +-0.1, constant within each block of 4, and both signs occur
  int changes = 0;
  for (std::size_t k = 0; k < nu.size(); ++k) {
    EXPECT_DOUBLE_EQ(std::abs(nu[k]), 0.1);
    if (k % 4 != 0) {
      EXPECT_EQ(nu[k], nu[k - 1]) << k;
    }
    if (k > 0 && nu[k] != nu[k - 1]) ++changes;
  }
  EXPECT_GT(changes, 3);
}

TEST(DivergencePrediction, GDaggerScalesWithTheHeightTheDivergenceImplies) {
  // GIVEN G-dagger 0.5 and no excitation (nothing to learn from), predicted by the divergence
  for (const Variant variant : {Variant::kProposedInverse, Variant::kConventional}) {
    IndiLaw<1>::Settings settings;
    settings.predict_with_divergence = true;
    settings.u_min = One(-100.0);
    settings.u_max = One(100.0);
    IndiLaw<1> law(settings, variant, RlsParams{});
    law.Engage(One(5.0), Vector1::Constant(0.5));
    IndiLaw<1>::Result result;
    // WHEN 100 samples 10 ms apart read a divergence of -0.2 1/s
    for (int k = 0; k < 101; ++k) {
      law.Step(One(-0.2), One(0.0), One(-0.2), 0.01, true, One(0.0), 0, &result);
    }
    // THEN the inverse applied shrank with the height, by exp(-0.2 * 1 s)
    EXPECT_NEAR(law.estimator().applied_inverse()(0, 0), 0.5 * std::exp(-0.2), 1e-9);
    // AND the conventional variant's G grew by the inverse factor
    const double identified = law.estimator().identified()(0, 0);
    EXPECT_NEAR(identified, variant == Variant::kProposedInverse ? 0.5 * std::exp(-0.2)
                                                                 : 2.0 * std::exp(0.2),
                1e-9);
  }
}

// A vertical plant whose thrust follows the command through a motor lag: y-dot = g (T - T0).
struct LaggedVerticalPlant {
  double g = 2.0;              // [rad/s^2 per N]: 1 / (M h)
  double hover_N = 5.0;
  double tau_s = 0.02;         // the real motors
  double thrust_N = 5.0;
  double Step(double command_N, double dt_s) {
    thrust_N += (1.0 - std::exp(-dt_s / tau_s)) * (command_N - thrust_N);
    return g * (thrust_N - hover_N);
  }
};

double IdentifiedAfterFlight(InputSource source) {
  // The controller's model of the motor lag: five times slower than the motors are.
  IndiLaw<1>::Settings settings;
  settings.excitation_amplitude = One(0.5);
  settings.excitation_hold_steps = 3;
  settings.kp = One(1.0);
  settings.u_min = One(0.0);
  settings.u_max = One(20.0);
  settings.actuator_time_constant_s = One(0.1);
  RlsParams rls;
  rls.forgetting_factor = 0.98;
  IndiLaw<1> law(settings, Variant::kProposedInverse, rls);
  law.Engage(One(5.0), Vector1::Constant(1.0));
  LaggedVerticalPlant plant;
  IndiLaw<1>::Result result;
  double flow = 0.0, rate = 0.0;
  for (int k = 0; k < 900; ++k) {
    law.Step(One(flow), One(rate), One(0.0), 1.0 / 90.0, true, One(plant.thrust_N),
             source == InputSource::kMeasured ? 1 : 0, &result);
    rate = plant.Step(result.u[0], 1.0 / 90.0);
    flow += rate / 90.0;
  }
  return law.estimator().applied_inverse()(0, 0);
}

TEST(AppliedInput, TheMeasuredThrustIdentifiesWhatTheModelOfAWrongLagCannot) {
  // GIVEN motors five times faster than the controller's model of them, true G-dagger 0.5
  // WHEN a landing's worth of identification runs with u_k from the model, then measured
  const double modelled = IdentifiedAfterFlight(InputSource::kModel);
  const double measured = IdentifiedAfterFlight(InputSource::kMeasured);
  // THEN the measured thrust gives G-dagger within 5 %, the wrong model does not
  EXPECT_NEAR(measured, 0.5, 0.025);
  EXPECT_GT(std::abs(modelled - 0.5), 0.1) << modelled;
}

TEST(AppliedInput, TheNewestReportAtOrBeforeTheFrameWithinItsAge) {
  AppliedInputHistory history;
  history.AddAttitude(100, 0.01, -0.02);
  history.AddAttitude(200, 0.03, -0.04);
  history.AddAttitude(300, 0.05, -0.06);  // after the frame at 250
  history.AddThrust(200, 5.5);
  const AppliedInput at = history.At(250, 1000);
  EXPECT_TRUE(at.attitude_known);
  EXPECT_DOUBLE_EQ(at.pitch_rad, 0.03);
  EXPECT_DOUBLE_EQ(at.roll_rad, -0.04);
  EXPECT_TRUE(at.thrust_known);
  EXPECT_DOUBLE_EQ(at.thrust_N, 5.5);
  // Too old, or unknown to the vehicle (-1), it is not known.
  EXPECT_FALSE(history.At(250, 20).attitude_known);
  history.AddThrust(240, -1.0);
  EXPECT_FALSE(history.At(250, 1000).thrust_known);
  EXPECT_FALSE(history.At(50, 1000).attitude_known);
}

TEST(AppliedInput, AFrameIsCoveredOnceItsOwnReportsHaveCome) {
  // GIVEN the reports of a frame stamped 200 arriving one by one
  AppliedInputHistory history;
  EXPECT_FALSE(history.Covers(200, true, true));
  history.AddAttitude(100, 0.0, 0.0);
  history.AddThrust(100, 5.0);
  // THEN it is not covered while either report stops short of its stamp
  EXPECT_FALSE(history.Covers(200, true, true));
  history.AddAttitude(200, 0.0, 0.0);
  EXPECT_FALSE(history.Covers(200, true, true));
  EXPECT_TRUE(history.Covers(200, true, false));  // the attitude alone was asked for
  // AND covered once both have, a report the vehicle does not know (-1) included
  history.AddThrust(200, -1.0);
  EXPECT_TRUE(history.Covers(200, true, true));
  EXPECT_TRUE(history.Covers(150, true, true));
  // AND nothing asked for covers every frame
  EXPECT_TRUE(AppliedInputHistory().Covers(1000, false, false));
}

TEST(AppliedInput, AMissingReportFallsBackToTheModelAndIsCounted) {
  ControllerParams params;
  params.dims = 1;
  params.applied_input.thrust = InputSource::kMeasured;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kHover});
  FlowInput input;
  AppliedInput applied;
  applied.thrust_N = 11.0;
  applied.thrust_known = true;
  for (int k = 0; k < 10; ++k) {
    input.stamp_ns = input.source_stamp_ns = 1'000'000'000 + std::int64_t{k} * 10'000'000;
    controller.Step(input, static_cast<double>(input.stamp_ns) * 1e-9,
                    k % 2 == 0 ? &applied : nullptr);
  }
  EXPECT_EQ(controller.counters().applied_input_missing, 5u);
}

// Lands a vertical controller over a plant at `true_height_m` (fixed: the vehicle "hovers" at
// -0.2 rad/s of measured divergence) while its initial G-dagger assumes 1 m; returns the time of
// the shutdown, or -1.
double ShutdownTime(bool fusion, double true_height_m) {
  ControllerParams params;
  params.dims = 1;
  params.vehicle.mass_kg = 0.5;
  params.rls.forgetting_factor = 0.5;
  params.rls.excitation_radps2 = Eigen::Vector3d(0.0, 0.0, 0.2);
  params.safety.low_height_shutdown_m = 0.03;
  params.safety.height_fusion.enabled = fusion;
  params.limits.min_thrust_N = 0.5;
  params.limits.max_thrust_N = 20.0;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, -0.2}, ModeRequest::kLand});
  const double g = 1.0 / (params.vehicle.mass_kg * true_height_m);
  const double hover = params.vehicle.HoverThrustN();
  double rate = 0.0;
  for (int k = 0; k < 1000; ++k) {
    FlowInput input;
    input.stamp_ns = input.source_stamp_ns = 1'000'000'000 + std::int64_t{k} * 10'000'000;
    input.flow_radps.z() = -0.2;
    input.flow_rate_radps2.z() = rate;
    const StepOutput& out = controller.Step(input, static_cast<double>(input.stamp_ns) * 1e-9);
    if (controller.mode() == Mode::kTouchdown) return k * 0.01;
    rate = g * (out.command.u.z() - hover);
  }
  return -1.0;
}

TEST(HeightFusion, AnIdentifiedHeightFarBelowThePriorCannotStopTheMotorsAtOnce) {
  // GIVEN increments that say the vehicle is 2 cm up (G-dagger identified within a few samples)
  // while its initial estimate says 1 m and it flies a divergence of -0.2 1/s
  // WHEN it lands on the identified height alone, THEN it shuts down at once
  const double alone = ShutdownTime(false, 0.02);
  EXPECT_GE(alone, 0.0);
  EXPECT_LT(alone, 0.2);
  // WHEN the fused height must agree, THEN the identified one is an outlier until the divergence
  // has carried the fused height to within the gate of it: seconds, not samples
  const double fused = ShutdownTime(true, 0.02);
  EXPECT_GT(fused, 1.5);
  EXPECT_LT(fused, 10.0);
}

// A descent from `start_m` at theta_z = -0.2 1/s seen by the fusion at 90 Hz, with an identified
// height `identified(t, h)`; returns the largest |ln(fused / true)| after `settle_s`.
template <class Identified>
double WorstLogError(double prior_m, double start_m, double seconds, double settle_s,
                     Identified identified, HeightFusion* fusion) {
  *fusion = HeightFusion(HeightFusionParams{true, 1.5, 1.0, 0.02, 3.0, 3.0}, 1.0);
  fusion->Reset(prior_m);
  const double dt = 1.0 / 90.0;
  double worst = 0.0;
  for (int k = 1; k * dt <= seconds; ++k) {
    const double t = k * dt;
    const double h = start_m * std::exp(-0.2 * t);
    const double fused = fusion->Update(-0.2, dt, identified(t, h));
    if (t >= settle_s) worst = std::max(worst, std::abs(std::log(fused / h)));
  }
  return worst;
}

TEST(HeightFusion, FollowsTheDescentFromAWrongPriorAndIgnoresACollapse) {
  HeightFusion fusion;
  // GIVEN a prior of 1 m for a vehicle at 5 m, and an identified height 20 % high, wobbling
  // WHEN it descends for 10 s, THEN after 3 s the fused height is within 25 % of the truth
  const auto wobbly = [](double t, double h) { return 1.2 * h * (1.0 + 0.2 * std::sin(3.0 * t)); };
  EXPECT_LT(WorstLogError(1.0, 5.0, 10.0, 3.0, wobbly, &fusion), std::log(1.25));
  // GIVEN a correct identified height until 20 s, then falling to a quarter in 2 s (poor flow
  // near the ground), WHEN the vehicle descends from 2 m for 25 s
  const auto collapsing = [](double t, double h) {
    return t < 20.0 ? h : h * std::max(0.25, 1.0 - 0.375 * (t - 20.0));
  };
  // THEN the fused height stays within 20 % of the truth to the end, while the identified one
  // was 4 times too low, and identified heights were left out by the gate
  EXPECT_LT(WorstLogError(2.0, 2.0, 25.0, 1.0, collapsing, &fusion), std::log(1.2));
  EXPECT_GT(fusion.rejected(), 0u);
}

TEST(FinalApproach, BelowItsHeightTheVehicleGoesDownLevelOnACommittedThrust) {
  // GIVEN a vertical controller landing, whose initial estimate says 5 cm, with a final approach
  // below 10 cm, 1.5 % under the thrust it flew with
  ControllerParams params;
  params.dims = 1;
  params.initial_estimate.height_m = 0.05;
  params.rls.excitation_radps2.setZero();
  params.safety.final_approach_height_m = 0.1;
  params.safety.low_height_shutdown_m = 0.06;  // would stop the motors at once without it
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, -0.2}, ModeRequest::kLand});
  const double hover = params.vehicle.HoverThrustN();
  FlowInput input;
  const auto step = [&](int k, bool valid) {
    input.stamp_ns = input.source_stamp_ns = 1'000'000'000 + std::int64_t{k} * 10'000'000;
    input.flow_radps.z() = -0.2;
    input.flow_rate_radps2.z() = 0.01 * (k % 3);  // identification updates the estimate
    input.valid = valid;
    return controller.Step(input, static_cast<double>(input.stamp_ns) * 1e-9);
  };
  // WHEN it flies below the final approach's height, its flow then failing
  for (int k = 0; k < 20; ++k) step(k, true);
  const Eigen::Vector3d committed = step(20, true).command.u;
  // THEN it stays in land mode (no shutdown) on the committed thrust, level, whatever the flow
  EXPECT_EQ(controller.mode(), Mode::kLand);
  EXPECT_NEAR(committed.z(), hover * (1.0 - 0.015), 1e-3 * hover);
  EXPECT_EQ(committed.head<2>(), Eigen::Vector2d::Zero());
  for (int k = 21; k < 100; ++k) {
    const StepOutput& out = step(k, k % 2 == 0);
    ASSERT_EQ(controller.mode(), Mode::kLand) << k;
    EXPECT_EQ(out.command.u, committed) << k;
    // AND its telemetry says so: the flow is no longer tracked
    EXPECT_TRUE(out.final_approach) << k;
  }
  // WHEN the vehicle reports it landed, THEN touchdown
  controller.HandleStatus({true, false, 0.0, -1.0});
  step(100, true);
  EXPECT_EQ(controller.mode(), Mode::kTouchdown);
}

TEST(FinalApproach, WithoutALandingReportTheFailsafeTakesOverAtItsTimeout) {
  ControllerParams params;
  params.dims = 1;
  params.initial_estimate.height_m = 0.05;
  params.rls.excitation_radps2.setZero();
  params.safety.final_approach_height_m = 0.1;
  params.safety.final_approach_timeout_s = 2.0;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, -0.2}, ModeRequest::kLand});
  FlowInput input;
  int k = 0;
  for (; k < 1000 && controller.mode() == Mode::kLand; ++k) {
    input.stamp_ns = input.source_stamp_ns = 1'000'000'000 + std::int64_t{k} * 10'000'000;
    input.flow_radps.z() = -0.2;
    input.flow_rate_radps2.z() = 0.01 * (k % 3);
    controller.Step(input, static_cast<double>(input.stamp_ns) * 1e-9);
  }
  // The approach begins once the identified height counts (3 updates), then 2 s pass.
  EXPECT_EQ(controller.mode(), Mode::kFailsafe);
  EXPECT_NEAR(k * 0.01, 2.0 + 0.04, 0.03);
}

// A vertical controller landing at -0.2 1/s from an initial estimate of `height_m`, with the
// final approach on flow loss below 0.2 m (and none by height); after 20 good samples one
// sample the controller cannot use. Returns the command of each later sample, and whether
// the final approach was reported.
struct FlowLossRun {
  Mode mode_after = Mode::kIdle;
  bool final_approach = false;
  Eigen::Vector3d held = Eigen::Vector3d::Zero();       // the command on the bad sample
  Eigen::Vector3d before = Eigen::Vector3d::Zero();     // the command just before it
};
FlowLossRun LoseFlowAt(double height_m, double flow_loss_height_m) {
  ControllerParams params;
  params.dims = 1;
  params.initial_estimate.height_m = height_m;
  params.rls.excitation_radps2.setZero();
  params.safety.final_approach_flow_loss_height_m = flow_loss_height_m;
  Controller controller(params);
  controller.HandleSetpoint({{0, 0, 0}, ModeRequest::kArm});
  controller.HandleSetpoint({{0, 0, -0.2}, ModeRequest::kLand});
  FlowInput input;
  const auto step = [&](int k, bool valid) {
    input.stamp_ns = input.source_stamp_ns = 1'000'000'000 + std::int64_t{k} * 10'000'000;
    input.flow_radps.z() = -0.2;
    input.flow_rate_radps2.z() = 0.01 * (k % 3);
    input.valid = valid;
    return controller.Step(input, static_cast<double>(input.stamp_ns) * 1e-9);
  };
  FlowLossRun run;
  for (int k = 0; k < 20; ++k) run.before = step(k, true).command.u;
  const StepOutput& out = step(20, false);
  run.held = out.command.u;
  run.final_approach = out.final_approach;
  // The flow comes back: a final approach stays committed, a held command resumes INDI.
  for (int k = 21; k < 30; ++k) step(k, true);
  run.mode_after = controller.mode();
  return run;
}

TEST(FinalApproach, AFlowLostBelowItsHeightStartsTheApproachInsteadOfHoldingTheCommand) {
  const double hover = ControllerParams{}.vehicle.HoverThrustN();
  // GIVEN a landing 10 cm up (its identified height), the flow-loss height 20 cm
  // WHEN one sample comes invalid
  const FlowLossRun low = LoseFlowAt(0.1, 0.2);
  // THEN the final approach starts on it: level, 1.5 % under the thrust flown, still landing
  EXPECT_TRUE(low.final_approach);
  EXPECT_EQ(low.mode_after, Mode::kLand);
  EXPECT_NEAR(low.held.z(), hover * (1.0 - 0.015), 2e-3 * hover);
  EXPECT_EQ(low.held.head<2>(), Eigen::Vector2d::Zero());
  // GIVEN the same 50 cm up, WHEN the flow fails, THEN the command is held as without the option
  const FlowLossRun high = LoseFlowAt(0.5, 0.2);
  EXPECT_FALSE(high.final_approach);
  EXPECT_EQ(high.held, high.before);
  // AND off (0), even 10 cm up
  const FlowLossRun off = LoseFlowAt(0.1, 0.0);
  EXPECT_FALSE(off.final_approach);
  EXPECT_EQ(off.held, off.before);
}

}  // namespace
