// Bad values at run time in what the estimator accepts (issue 19): flow/raw samples flagged
// valid whose flow is NaN, infinite or beyond any camera's range, samples repeated, reordered,
// or stamped after the source's clock went back. Each is refused and counted (refused_count; the
// node adds it to health's faults): a broken sample is treated exactly as an invalid one, and a
// sample out of time order changes nothing at all.
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/estimator/flow_estimator.h"

namespace flowindi::estimator {
namespace {

constexpr double kDt = 1.0 / 90.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

FlowMeasurement Sample(int k, FlowStatus status = FlowStatus::kValid) {
  FlowMeasurement m;
  m.stamp_s = k * kDt;
  m.flow_radps = Eigen::Vector3d(0.1 * std::sin(0.05 * k), -0.05, -0.2 + 0.001 * k);
  m.status = status;
  return m;
}

void ExpectSameEstimate(const FlowEstimate& a, const FlowEstimate& b, int k) {
  EXPECT_EQ(a.flow_radps, b.flow_radps) << k;
  EXPECT_EQ(a.flow_rate_radps2, b.flow_rate_radps2) << k;
  EXPECT_EQ(a.valid, b.valid) << k;
  EXPECT_EQ(a.status, b.status) << k;
  EXPECT_EQ(a.age_s, b.age_s) << k;
}

TEST(EstimatorBadValues, ABrokenValidSampleIsTreatedAsAnInvalidOne) {
  // The bad values, each in one channel of a sample flagged valid.
  const std::vector<std::pair<int, double>> broken = {
      {0, kNaN}, {1, kInf}, {2, -kInf}, {2, 1e6}, {0, -(kMaxPlausibleFlowRadps + 1.0)}};
  for (const auto& [channel, value] : broken) {
    // GIVEN two estimators fed the same 60 samples; at sample 30 one gets the broken value,
    // the other the same sample flagged invalid (tracking lost)
    FlowEstimator dirty{FlowEstimatorParams()}, reference{FlowEstimatorParams()};
    for (int k = 0; k < 60; ++k) {
      FlowMeasurement m = Sample(k);
      FlowMeasurement r = m;
      if (k == 30) {
        m.flow_radps(channel) = value;
        r.status = FlowStatus::kTrackingLost;
      }
      const FlowEstimate& e = dirty.Step(m);
      reference.Step(r);
      // THEN every estimate is the reference's: the broken value was bridged over, never
      // filtered, and the output stays finite
      ExpectSameEstimate(e, reference.estimate(), k);
      ASSERT_TRUE(e.flow_radps.allFinite() && e.flow_rate_radps2.allFinite()) << value;
      if (k == 30) {
        EXPECT_TRUE(e.bridged) << value;
      }
    }
    // AND it was counted once, as refused, not as a gate rejection
    EXPECT_EQ(dirty.estimate().refused_count, 1u) << value;
    EXPECT_EQ(dirty.estimate().rejected_count, 0u) << value;
    EXPECT_EQ(reference.estimate().refused_count, 0u);
  }
}

TEST(EstimatorBadValues, TheBoundIsInclusive) {
  // GIVEN a running estimator WHEN a sample at exactly the plausible bound arrives
  FlowEstimator estimator{FlowEstimatorParams()};
  for (int k = 0; k < 10; ++k) estimator.Step(Sample(k));
  FlowMeasurement m = Sample(10);
  m.flow_radps.x() = kMaxPlausibleFlowRadps;
  estimator.Step(m);
  // THEN it is a measurement (not refused)
  EXPECT_EQ(estimator.estimate().refused_count, 0u);
  EXPECT_FALSE(estimator.estimate().bridged);
}

TEST(EstimatorBadValues, RepeatedAndReorderedSamplesChangeNothing) {
  // GIVEN two estimators fed the same 60 samples; one also gets, after sample 30, a repeat of
  // it with another flow, then sample 25 again (reordered, late), then one stamped before
  // anything (the clock gone back, once)
  FlowEstimator dirty{FlowEstimatorParams()}, clean{FlowEstimatorParams()};
  for (int k = 0; k < 60; ++k) {
    dirty.Step(Sample(k));
    clean.Step(Sample(k));
    // THEN every in-order sample's estimate is the clean run's, to the last bit
    ExpectSameEstimate(dirty.estimate(), clean.estimate(), k);
    if (k == 30) {
      FlowMeasurement repeat = Sample(30);
      repeat.flow_radps *= 3.0;
      for (const FlowMeasurement& m : {repeat, Sample(25), Sample(-1000)}) {
        const FlowEstimate& e = dirty.Step(m);
        // AND each out-of-order one is refused as bad timing: flagged invalid (the node does
        // not answer it), the filter's output kept
        EXPECT_FALSE(e.valid);
        EXPECT_EQ(e.status, FlowStatus::kBadTiming);
        EXPECT_EQ(e.flow_radps, clean.estimate().flow_radps);
      }
    }
  }
  EXPECT_EQ(dirty.estimate().refused_count, 3u);
  EXPECT_EQ(clean.estimate().refused_count, 0u);
}

TEST(EstimatorBadValues, AClockThatStaysBackIsRefusedUntilItPassesTheLastStamp) {
  // GIVEN a running estimator at t = 1 s
  FlowEstimator estimator{FlowEstimatorParams()};
  for (int k = 0; k <= 90; ++k) estimator.Step(Sample(k));
  ASSERT_TRUE(estimator.estimate().valid);
  // WHEN its source restarts from t = 0 (the clock went back for good)
  for (int k = 0; k <= 90; ++k) {
    const FlowEstimate& e = estimator.Step(Sample(k));
    // THEN every sample is refused and the output is never valid: the controller holds, then
    // goes to failsafe (its fault timeout), rather than fly on stamps it cannot order
    ASSERT_FALSE(e.valid) << k;
    ASSERT_EQ(e.status, FlowStatus::kBadTiming) << k;
  }
  EXPECT_EQ(estimator.estimate().refused_count, 91u);
  // AND once the stamps pass the last one again, it restarts from the next valid sample
  estimator.Step(Sample(200));
  EXPECT_EQ(estimator.estimate().status, FlowStatus::kFirstFrame);
}

}  // namespace
}  // namespace flowindi::estimator
