// The estimator core on synthetic raw flow with known truth: noise reduction, the derivative
// INDI needs (both methods), the divergence gate, validity with its timeout and warm-up, and no
// allocation per step.
#include "flowindi/estimator/flow_estimator.h"

#include <cmath>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "heap_counter.h"

namespace flowindi::estimator {
namespace {

constexpr double kRateHz = 90.0;
constexpr double kDt = 1.0 / kRateHz;

FlowMeasurement Valid(double t_s, const Eigen::Vector3d& flow) {
  FlowMeasurement m;
  m.stamp_s = t_s;
  m.flow_radps = flow;
  m.status = FlowStatus::kValid;
  return m;
}

FlowMeasurement Invalid(double t_s, FlowStatus reason) {
  FlowMeasurement m;
  m.stamp_s = t_s;
  m.status = reason;
  return m;
}

struct ErrorStats {
  double flow_rms = 0.0;  // over the three channels
  double rate_rms = 0.0;
  Eigen::Vector3d flow_rms_per_channel = Eigen::Vector3d::Zero();
  Eigen::Vector3d rate_bias = Eigen::Vector3d::Zero();  // mean of y-dot - truth
  int samples = 0;
};

// Runs the estimator over `seconds` of truth(t) (and its derivative) plus white noise of the
// given standard deviation per channel, and measures the errors after `settle_s`.
ErrorStats RunSequence(FlowEstimator* estimator, double seconds, double settle_s,
                       const std::function<Eigen::Vector3d(double)>& truth,
                       const std::function<Eigen::Vector3d(double)>& truth_rate,
                       const Eigen::Vector3d& noise_std, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  ErrorStats stats;
  double flow_sum2 = 0.0, rate_sum2 = 0.0;
  Eigen::Vector3d channel_sum2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d rate_sum = Eigen::Vector3d::Zero();
  const int n = static_cast<int>(seconds * kRateHz);
  for (int k = 0; k < n; ++k) {
    const double t = k * kDt;
    Eigen::Vector3d raw = truth(t);
    for (int i = 0; i < 3; ++i) raw(i) += noise_std(i) * gauss(rng);
    const FlowEstimate& e = estimator->Step(Valid(t, raw));
    if (t < settle_s) continue;
    EXPECT_TRUE(e.valid) << "t=" << t;
    const Eigen::Vector3d flow_error = e.flow_radps - truth(t);
    const Eigen::Vector3d rate_error = e.flow_rate_radps2 - truth_rate(t);
    flow_sum2 += flow_error.squaredNorm();
    rate_sum2 += rate_error.squaredNorm();
    channel_sum2 += flow_error.cwiseAbs2();
    rate_sum += rate_error;
    ++stats.samples;
  }
  stats.flow_rms = std::sqrt(flow_sum2 / stats.samples / 3.0);
  stats.rate_rms = std::sqrt(rate_sum2 / stats.samples / 3.0);
  stats.flow_rms_per_channel = (channel_sum2 / stats.samples).cwiseSqrt();
  stats.rate_bias = rate_sum / stats.samples;
  return stats;
}

// Standard deviation of white noise after a second-order Butterworth low-pass: its equivalent
// noise bandwidth is pi / (2 sqrt 2) times the cutoff.
double ButterworthNoise(double input_std, double cutoff_hz) {
  const double bandwidth_hz = M_PI / (2.0 * std::sqrt(2.0)) * cutoff_hz;
  return input_std * std::sqrt(2.0 * bandwidth_hz / kRateHz);
}

TEST(FlowEstimator, ReducesWhiteNoiseAsItsButterworthBandwidthSays) {
  // GIVEN a hover-like constant flow, raw noise 0.04 rad/s per frame (DESIGN.md §10's figure
  // for an OpenCV pipeline before filtering), the default 5 Hz / 3 Hz cutoffs
  const FlowEstimatorParams params;
  FlowEstimator estimator(params);
  const Eigen::Vector3d truth(0.05, -0.1, -0.2);
  const ErrorStats stats = RunSequence(
      &estimator, 60.0, 1.0, [&](double) { return truth; },
      [](double) { return Eigen::Vector3d::Zero(); }, Eigen::Vector3d::Constant(0.04), 7);
  // THEN each channel's noise is what the filter's bandwidth lets through (0.014, 0.011 rad/s)
  const double lateral = ButterworthNoise(0.04, params.filter.lateral_cutoff_hz);
  const double divergence = ButterworthNoise(0.04, params.filter.divergence_cutoff_hz);
  EXPECT_NEAR(stats.flow_rms_per_channel(0), lateral, 0.15 * lateral);
  EXPECT_NEAR(stats.flow_rms_per_channel(1), lateral, 0.15 * lateral);
  EXPECT_NEAR(stats.flow_rms_per_channel(2), divergence, 0.15 * divergence);
  EXPECT_LT(stats.rate_bias.cwiseAbs().maxCoeff(), 0.02);
  EXPECT_EQ(estimator.estimate().rejected_count, 0u);
}

TEST(FlowEstimator, AnExtraDerivativeFilterTradesRateNoiseForDelay) {
  const Eigen::Vector3d truth(0.0, 0.0, -0.2);
  FlowEstimator plain{FlowEstimatorParams()};
  FlowEstimatorParams smoothed_params;
  smoothed_params.derivative.cutoff_hz = 2.0;
  FlowEstimator smoothed(smoothed_params);
  const auto run = [&](FlowEstimator* e) {
    return RunSequence(
        e, 30.0, 1.0, [&](double) { return truth; }, [](double) { return Eigen::Vector3d::Zero(); },
        Eigen::Vector3d::Constant(0.04), 9);
  };
  const ErrorStats a = run(&plain);
  const ErrorStats b = run(&smoothed);
  EXPECT_LT(b.rate_rms, 0.6 * a.rate_rms) << a.rate_rms << " vs " << b.rate_rms;
  EXPECT_NEAR(a.flow_rms, b.flow_rms, 1e-12);  // y itself is the same
}

TEST(FlowEstimator, FilteredDifferenceGivesTheRateOfARamp) {
  // GIVEN a flow changing at a constant rate, without noise
  FlowEstimator estimator{FlowEstimatorParams()};
  const Eigen::Vector3d slope(0.2, -0.3, -0.1);
  const ErrorStats stats = RunSequence(
      &estimator, 5.0, 1.5, [&](double t) { return Eigen::Vector3d(slope * t); },
      [&](double) { return slope; }, Eigen::Vector3d::Zero(), 1);
  // THEN y-dot is the slope once the filter has settled, and y lags by the filter's delay
  EXPECT_LT(stats.rate_rms, 1e-3);
  const double lag_s =
      std::abs(estimator.estimate().flow_radps(2) - slope(2) * 5.0 + slope(2) * kDt) /
      std::abs(slope(2));
  // A second-order Butterworth's ramp lag is sqrt(2) / (2 pi fc): 75 ms at 3 Hz.
  EXPECT_NEAR(lag_s, std::sqrt(2.0) / (2.0 * M_PI * 3.0), 0.01);
}

TEST(FlowEstimator, KalmanFollowsANoisyRampWithoutLag) {
  // GIVEN the Kalman derivative and a noisy ramp in divergence (a landing that speeds up)
  FlowEstimatorParams params;
  params.derivative.method = DerivativeMethod::kKalman;
  FlowEstimator estimator(params);
  const Eigen::Vector3d slope(0.05, -0.05, -0.1);
  const ErrorStats stats = RunSequence(
      &estimator, 60.0, 2.0, [&](double t) { return Eigen::Vector3d(slope * t); },
      [&](double) { return slope; }, Eigen::Vector3d(0.02, 0.02, 0.04), 3);
  // THEN y is within the measurement noise after filtering, and y-dot has no
  // steady lag (its mean error vanishes, where a low-pass lags a ramp)
  EXPECT_LT(stats.flow_rms, 0.015);
  EXPECT_LT(stats.rate_bias.cwiseAbs().maxCoeff(), 0.01);
  EXPECT_LT(stats.rate_rms, 0.25);
}

TEST(FlowEstimator, BothMethodsFollowAnOscillationAtControlBandwidth) {
  // GIVEN a 0.5 Hz oscillation of amplitude 0.2 rad/s (rate amplitude 0.63 rad/s^2) with noise
  for (DerivativeMethod method :
       {DerivativeMethod::kFilteredDifference, DerivativeMethod::kKalman}) {
    FlowEstimatorParams params;
    params.derivative.method = method;
    FlowEstimator estimator(params);
    const double w = 2.0 * M_PI * 0.5;
    const ErrorStats stats = RunSequence(
        &estimator, 20.0, 2.0,
        [&](double t) { return Eigen::Vector3d::Constant(0.2 * std::sin(w * t)); },
        [&](double t) { return Eigen::Vector3d::Constant(0.2 * w * std::cos(w * t)); },
        Eigen::Vector3d(0.02, 0.02, 0.04), 11);
    // THEN the errors, delay included, are a fraction of the signal
    EXPECT_LT(stats.flow_rms, 0.05) << static_cast<int>(method);
    EXPECT_LT(stats.rate_rms, 0.25) << static_cast<int>(method);
  }
}

TEST(FlowEstimator, IsInvalidUntilWarmedUpThenValid) {
  FlowEstimatorParams params;
  params.validity.warmup_samples = 4;
  FlowEstimator estimator(params);
  for (int k = 0; k < 3; ++k) {
    const FlowEstimate& e = estimator.Step(Valid(k * kDt, Eigen::Vector3d(0, 0, -0.1)));
    EXPECT_FALSE(e.valid) << k;
    EXPECT_EQ(e.status, FlowStatus::kFirstFrame) << k;
  }
  const FlowEstimate& e = estimator.Step(Valid(3 * kDt, Eigen::Vector3d(0, 0, -0.1)));
  EXPECT_TRUE(e.valid);
  EXPECT_EQ(e.status, FlowStatus::kValid);
  EXPECT_NEAR(e.flow_radps(2), -0.1, 1e-12);
}

TEST(FlowEstimator, PassesTheVisionReasonThroughBeforeAnyValidSample) {
  FlowEstimator estimator{FlowEstimatorParams()};
  EXPECT_EQ(estimator.Step(Invalid(0.0, FlowStatus::kFirstFrame)).status, FlowStatus::kFirstFrame);
  EXPECT_EQ(estimator.Step(Invalid(kDt, FlowStatus::kLowTexture)).status, FlowStatus::kLowTexture);
  EXPECT_FALSE(estimator.estimate().valid);
}

class ByMethod : public ::testing::TestWithParam<DerivativeMethod> {};

TEST_P(ByMethod, BridgesShortDropoutsAndGoesStaleAfterTheTimeout) {
  // GIVEN a settled estimator with a 0.1 s timeout, tracking a flow that rises at 0.09 rad/s^2
  FlowEstimatorParams params;
  params.validity.timeout_s = 0.1;
  params.derivative.method = GetParam();
  FlowEstimator estimator(params);
  double t = 0.0;
  for (int k = 0; k < 180; ++k, t += kDt) {
    estimator.Step(Valid(t, Eigen::Vector3d(0.0, 0.0, 0.09 * t)));
  }
  const double last_valid_t = t - kDt;
  const Eigen::Vector3d before = estimator.estimate().flow_radps;
  // WHEN the vision reports invalid frames
  int bridged = 0;
  for (; t - last_valid_t <= 0.1 + 1e-9; t += kDt) {
    const FlowEstimate& e = estimator.Step(Invalid(t, FlowStatus::kTrackingLost));
    // THEN within the timeout the output stays valid, extrapolated along its rate, with its age
    ASSERT_TRUE(e.valid);
    EXPECT_TRUE(e.bridged);
    EXPECT_NEAR(e.age_s, t - last_valid_t, 1e-9);
    ++bridged;
  }
  EXPECT_EQ(bridged, 9);
  EXPECT_GT(estimator.estimate().flow_radps(2), before(2));
  // AND past it the output is invalid and stale
  const FlowEstimate& stale = estimator.Step(Invalid(t, FlowStatus::kTrackingLost));
  EXPECT_FALSE(stale.valid);
  EXPECT_EQ(stale.status, FlowStatus::kStale);
  EXPECT_GT(stale.age_s, 0.1);
  t += kDt;
  // AND a valid sample restarts the filters from it, through the warm-up again
  const std::uint32_t restarts = estimator.estimate().restart_count;
  const FlowEstimate& restart = estimator.Step(Valid(t, Eigen::Vector3d(0.0, 0.0, -0.3)));
  EXPECT_FALSE(restart.valid);
  EXPECT_EQ(restart.status, FlowStatus::kFirstFrame);
  EXPECT_EQ(restart.restart_count, restarts + 1);
  EXPECT_DOUBLE_EQ(restart.flow_radps(2), -0.3);
  for (std::uint32_t k = 1; k < params.validity.warmup_samples; ++k) {
    t += kDt;
    estimator.Step(Valid(t, Eigen::Vector3d(0.0, 0.0, -0.3)));
  }
  EXPECT_TRUE(estimator.estimate().valid);
  EXPECT_NEAR(estimator.estimate().flow_radps(2), -0.3, 1e-12);
}

INSTANTIATE_TEST_SUITE_P(Derivatives, ByMethod,
                         ::testing::Values(DerivativeMethod::kFilteredDifference,
                                           DerivativeMethod::kKalman),
                         [](const ::testing::TestParamInfo<DerivativeMethod>& param_info) {
                           return param_info.param == DerivativeMethod::kKalman
                                      ? std::string("kalman")
                                      : std::string("filtered_difference");
                         });

TEST(FlowEstimator, GateRejectsADivergenceSpikeButNotTheLateralFlow) {
  FlowEstimator estimator{FlowEstimatorParams()};
  double t = 0.0;
  for (int k = 0; k < 90; ++k, t += kDt) estimator.Step(Valid(t, Eigen::Vector3d(0.3, 0.0, -0.2)));
  // WHEN one frame reports a divergence 1 rad/s off (a bad frame pair) and a lateral change
  const FlowEstimate& e = estimator.Step(Valid(t, Eigen::Vector3d(0.5, 0.0, 0.8)));
  // THEN the divergence is rejected and counted, the estimate stays put, the lateral flow moves
  EXPECT_TRUE(e.rejected);
  EXPECT_EQ(e.rejected_count, 1u);
  EXPECT_TRUE(e.valid);
  EXPECT_NEAR(e.flow_radps(2), -0.2, 1e-3);
  EXPECT_GT(e.flow_radps(0), 0.3 + 1e-3);
  EXPECT_DOUBLE_EQ(e.raw_flow_radps(2), 0.8);
}

TEST(FlowEstimator, GateAcceptsAPersistentJump) {
  // GIVEN a gate that gives up after 3 rejections in a row
  FlowEstimatorParams params;
  params.gate.max_consecutive_rejections = 3;
  params.gate.persistence_window = 0;
  FlowEstimator estimator(params);
  double t = 0.0;
  for (int k = 0; k < 90; ++k, t += kDt) estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -0.1)));
  // WHEN the divergence steps by 1 rad/s and stays (flying over a step in the terrain)
  for (int k = 0; k < 3; ++k, t += kDt) {
    EXPECT_TRUE(estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -1.1))).rejected);
  }
  const FlowEstimate& e = estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -1.1)));
  // THEN the fourth is taken as real: the divergence channel restarts there
  EXPECT_EQ(e.rejected_count, 4u);
  EXPECT_NEAR(e.flow_radps(2), -1.1, 1e-9);
  EXPECT_FALSE(e.valid);  // warming up again, its rate is not known yet
  for (std::uint32_t k = 0; k < params.validity.warmup_samples; ++k) {
    t += kDt;
    estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -1.1)));
  }
  EXPECT_TRUE(estimator.estimate().valid);
  EXPECT_NEAR(estimator.estimate().flow_radps(2), -1.1, 1e-9);
}

// A real change seen through noisy frames: the raw divergence jumps from -0.1 to +1.0 rad/s
// (the ground falls away under the vehicle), but every third frame happens to read close to
// the old value. Returns the frames it took the estimate to follow (0: never, within 60).
int FramesToFollowANoisyStep(const FlowEstimatorParams& params) {
  FlowEstimator estimator(params);
  double t = 0.0;
  for (int k = 0; k < 90; ++k, t += kDt) estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -0.1)));
  for (int k = 1; k <= 60; ++k, t += kDt) {
    const double raw = k % 3 == 0 ? 0.3 : 1.0;  // 0.3 is within the gate of -0.1
    const FlowEstimate& e = estimator.Step(Valid(t, Eigen::Vector3d(0, 0, raw)));
    if (e.flow_radps(2) > 0.5) return k;
  }
  return 0;
}

TEST(FlowEstimator, PersistenceGateFollowsAChangeThatNoiseLetsThroughNowAndThen) {
  // GIVEN a gate that counts only rejections in a row (10), and the default, which also
  // accepts 4 same-side rejections within the last 6 samples
  FlowEstimatorParams consecutive;
  consecutive.gate.persistence_window = 0;
  FlowEstimatorParams persistent;
  ASSERT_EQ(persistent.gate.persistence_window, 6u);
  ASSERT_EQ(persistent.gate.persistent_rejections, 4u);
  // WHEN the divergence steps and stays, every third frame reading within the gate
  const int by_consecutive = FramesToFollowANoisyStep(consecutive);
  const int by_persistence = FramesToFollowANoisyStep(persistent);
  // THEN the consecutive count, restarted by every third frame, never gets there: the
  // estimate is held at the old value while the vehicle's divergence is 1 rad/s. The
  // persistence rule follows on the 5th frame (4 of the first 5 rejected above).
  EXPECT_EQ(by_consecutive, 0);
  EXPECT_EQ(by_persistence, 5);
}

TEST(FlowEstimator, PersistenceGateStillRejectsSpikesOnBothSides) {
  // GIVEN the default persistence gate, 4 same-side rejections of 6
  FlowEstimator estimator{FlowEstimatorParams()};
  double t = 0.0;
  for (int k = 0; k < 90; ++k, t += kDt) estimator.Step(Valid(t, Eigen::Vector3d(0, 0, -0.2)));
  // WHEN bad frame pairs spike the divergence 1 rad/s up and down, alternately, 3 of every 6
  std::uint32_t rejected = 0;
  for (int k = 0; k < 60; ++k, t += kDt) {
    const double raw = k % 2 == 0 ? -0.2 : (k % 4 == 1 ? 0.8 : -1.2);
    const FlowEstimate& e = estimator.Step(Valid(t, Eigen::Vector3d(0, 0, raw)));
    rejected += e.rejected ? 1u : 0u;
    // THEN no spike is ever taken for a change: the estimate stays at -0.2
    ASSERT_NEAR(e.flow_radps(2), -0.2, 1e-6) << "frame " << k;
    ASSERT_TRUE(e.valid) << "frame " << k;
  }
  EXPECT_EQ(rejected, 30u);
  EXPECT_EQ(estimator.estimate().restart_count, 1u);  // the first sample's start only
}

TEST(FlowEstimator, ANonFiniteSampleIsNeverUsed) {
  FlowEstimator estimator{FlowEstimatorParams()};
  double t = 0.0;
  for (int k = 0; k < 20; ++k, t += kDt) estimator.Step(Valid(t, Eigen::Vector3d(0.1, 0.1, -0.1)));
  const FlowEstimate& e = estimator.Step(Valid(t, Eigen::Vector3d(0.1, std::nan(""), -0.1)));
  EXPECT_TRUE(e.flow_radps.allFinite());
  EXPECT_TRUE(e.flow_rate_radps2.allFinite());
  EXPECT_TRUE(e.bridged);
  EXPECT_EQ(e.refused_count, 1u);
  EXPECT_EQ(e.rejected_count, 0u);  // the gate never saw it
}

TEST(FlowEstimator, ARepeatedStampChangesNothing) {
  FlowEstimator estimator{FlowEstimatorParams()};
  for (int k = 0; k < 20; ++k) estimator.Step(Valid(k * kDt, Eigen::Vector3d(0.1, 0.1, -0.1)));
  const Eigen::Vector3d before = estimator.estimate().flow_radps;
  const FlowEstimate& e = estimator.Step(Valid(19 * kDt, Eigen::Vector3d(1.0, 1.0, 1.0)));
  EXPECT_FALSE(e.valid);
  EXPECT_EQ(e.status, FlowStatus::kBadTiming);
  EXPECT_EQ(e.flow_radps, before);
  // The next good sample carries on from where it was.
  EXPECT_TRUE(estimator.Step(Valid(20 * kDt, Eigen::Vector3d(0.1, 0.1, -0.1))).valid);
}

TEST(FlowEstimator, StepAllocatesNothing) {
  if (!testing::HeapCounter::kAvailable) GTEST_SKIP() << testing::HeapCounter::kWhyUnavailable;
  for (DerivativeMethod method :
       {DerivativeMethod::kFilteredDifference, DerivativeMethod::kKalman}) {
    FlowEstimatorParams params;
    params.derivative.method = method;
    params.derivative.cutoff_hz = method == DerivativeMethod::kFilteredDifference ? 10.0 : 0.0;
    FlowEstimator estimator(params);
    std::mt19937 rng(5);
    std::normal_distribution<double> gauss(0.0, 0.05);
    testing::HeapCounter::Start();
    for (int k = 0; k < 2000; ++k) {
      const double t = k * kDt;
      // Every path: valid, noisy, gated spikes, dropouts past the timeout, restarts.
      if (k % 300 > 280) {
        estimator.Step(Invalid(t, FlowStatus::kTrackingLost));
      } else {
        const double spike = k % 97 == 0 ? 2.0 : 0.0;
        estimator.Step(Valid(t, Eigen::Vector3d(gauss(rng), gauss(rng), -0.2 + spike)));
      }
    }
    const testing::HeapCounts counts = testing::HeapCounter::Stop();
    EXPECT_EQ(counts.allocations, 0u) << static_cast<int>(method);
    EXPECT_GT(estimator.estimate().rejected_count, 0u);
    EXPECT_GT(estimator.estimate().restart_count, 2u);
  }
}

TEST(FlowEstimatorParams, ValidationNamesTheField) {
  const auto message = [](const std::function<void(FlowEstimatorParams*)>& change) {
    FlowEstimatorParams params;
    change(&params);
    try {
      params.Validate();
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string();
  };
  EXPECT_EQ(message([](FlowEstimatorParams* p) { p->filter.divergence_cutoff_hz = -1.0; }),
            "filter.divergence_cutoff_hz must be finite and > 0, got -1");
  EXPECT_EQ(message([](FlowEstimatorParams* p) { p->validity.timeout_s = 0.0; }),
            "validity.timeout_s must be in (0, 10], got 0");
  EXPECT_EQ(message([](FlowEstimatorParams* p) { p->validity.warmup_samples = 1; }),
            "validity.warmup_samples must be in [2, 1000], got 1");
  EXPECT_EQ(message([](FlowEstimatorParams* p) { p->gate.max_jump_radps = std::nan(""); }),
            "gate.max_jump_radps must be finite and > 0, got nan");
  EXPECT_EQ(message([](FlowEstimatorParams* p) { p->gate.persistence_window = 33; }),
            "gate.persistence_window must be in [0, 32], got 33");
  EXPECT_EQ(message([](FlowEstimatorParams* p) {
              p->gate.persistence_window = 6;
              p->gate.persistent_rejections = 7;
            }),
            "gate.persistent_rejections must be in [1, gate.persistence_window = 6], got 7");
  EXPECT_EQ(message([](FlowEstimatorParams*) {}), "");
  FlowEstimatorParams bad;
  bad.derivative.kalman_divergence_measurement_noise_radps = 0.0;
  EXPECT_THROW(FlowEstimator{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace flowindi::estimator
