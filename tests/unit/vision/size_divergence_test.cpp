// Size divergence (paper eq. size_divergence) on corner sets with known motion.
#include "flowindi/vision/size_divergence.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace flowindi::vision {
namespace {

constexpr double kDt = 1.0 / 90.0;

// Corners of a level camera over flat ground, seen from h0 and then from h1: normalised
// coordinates scale by h0 / h1.
struct Frames {
  std::vector<Eigen::Vector2d> previous, current;
};

Frames Approach(int n, double h0_m, double h1_m, double noise, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> where(-0.35, 0.35);
  std::normal_distribution<double> gauss(0.0, noise);
  Frames f;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p(where(rng), where(rng));
    f.previous.push_back(p + Eigen::Vector2d(gauss(rng), gauss(rng)));
    f.current.push_back(p * h0_m / h1_m + Eigen::Vector2d(gauss(rng), gauss(rng)));
  }
  return f;
}

// The paper's estimator over pairs (not the default robust fit).
VisionParams::Divergence Pairs() {
  VisionParams::Divergence params;
  params.fit = DivergenceFit::kPairs;
  return params;
}

SizeDivergence::Result Compute(const VisionParams::Divergence& params, const Frames& f,
                               std::uint64_t frame_index = 0) {
  SizeDivergence divergence(params, static_cast<std::uint32_t>(f.previous.size()));
  return divergence.Compute(f.previous.data(), f.current.data(), f.previous.size(), kDt, 0.02,
                            frame_index);
}

TEST(SizeDivergence, GivesVzOverHeightWhileApproaching) {
  // GIVEN 50 corners seen from 2 m and, 1/90 s later, after descending at 0.4 m/s
  const double h0 = 2.0, vz = -0.4, h1 = h0 + vz * kDt;
  const Frames f = Approach(50, h0, h1, 0.0, 1);
  // WHEN all pairs are used
  const SizeDivergence::Result r = Compute(Pairs(), f);
  // THEN theta_z = v_z / h at the newer frame, negative (approaching), from all 1225 pairs
  // less those closer than the minimum distance
  ASSERT_TRUE(r.ok);
  EXPECT_NEAR(r.divergence_radps, vz / h1, 1e-9);
  EXPECT_LT(r.divergence_radps, 0.0);
  EXPECT_GT(r.pairs, 1000u);
  EXPECT_LE(r.pairs, 1225u);
}

TEST(SizeDivergence, IsPositiveWhileClimbingAndZeroInHover) {
  EXPECT_NEAR(Compute(Pairs(), Approach(30, 1.0, 1.0 + 0.3 * kDt, 0.0, 2))
                  .divergence_radps,
              0.3 / (1.0 + 0.3 * kDt), 1e-9);
  EXPECT_NEAR(Compute(Pairs(), Approach(30, 1.0, 1.0, 0.0, 3)).divergence_radps,
              0.0, 1e-12);
}

TEST(SizeDivergence, IgnoresPureTranslationAndRotationAboutTheOpticalAxis) {
  // Distances between corners do not change when the image shifts or spins.
  Frames f = Approach(40, 1.0, 1.0, 0.0, 4);
  const double angle = 0.05;
  for (std::size_t i = 0; i < f.current.size(); ++i) {
    const Eigen::Vector2d p = f.current[i];
    f.current[i] = Eigen::Vector2d(std::cos(angle) * p.x() - std::sin(angle) * p.y() + 0.03,
                                   std::sin(angle) * p.x() + std::cos(angle) * p.y() - 0.02);
  }
  EXPECT_NEAR(Compute(Pairs(), f).divergence_radps, 0.0, 1e-12);
}

TEST(SizeDivergence, ADeterministicSampleAgreesWithAllPairs) {
  // GIVEN noisy corners (0.05 px at f = 307 px) and a 100-pair sample, as Paparazzi does
  const Frames f = Approach(80, 2.0, 2.0 - 0.6 * kDt, 0.05 / 307.0, 5);
  VisionParams::Divergence sampled = Pairs();
  sampled.max_pairs = 400;
  const SizeDivergence::Result all = Compute(Pairs(), f);
  const SizeDivergence::Result a = Compute(sampled, f, 17);
  const SizeDivergence::Result b = Compute(sampled, f, 17);
  const SizeDivergence::Result c = Compute(sampled, f, 18);
  // THEN the same frame gives the same sample, another frame another one, all close to the
  // estimate over all 3160 pairs
  EXPECT_EQ(a.divergence_radps, b.divergence_radps);
  EXPECT_NE(a.divergence_radps, c.divergence_radps);
  EXPECT_LE(a.pairs, 400u);
  EXPECT_GT(a.pairs, 300u);
  EXPECT_NEAR(a.divergence_radps, all.divergence_radps, 0.05);
  EXPECT_NEAR(all.divergence_radps, -0.6 / (2.0 - 0.6 * kDt), 0.05);
}

TEST(SizeDivergence, MedianResistsABadTrack) {
  // GIVEN one corner tracked 30 px off
  Frames f = Approach(30, 2.0, 2.0 - 0.4 * kDt, 0.0, 6);
  f.current[7] += Eigen::Vector2d(0.1, 0.0);
  VisionParams::Divergence median = Pairs();
  median.statistic = FlowStatistic::kMedian;
  const double truth = -0.4 / (2.0 - 0.4 * kDt);
  // THEN the mean is thrown off by it, the median barely
  EXPECT_GT(std::abs(Compute(Pairs(), f).divergence_radps - truth), 0.1);
  EXPECT_NEAR(Compute(median, f).divergence_radps, truth, 0.01);
}

TEST(SizeDivergence, TheRobustFitResistsABadTrackAndAgreesWithThePairsOnGoodOnes) {
  // GIVEN 30 corners approaching at theta_z = -0.2 with 0.03 px of noise, and a shift and a
  // rotation of 0.01 rad about the optical axis on top
  const double truth = -0.4 / (2.0 - 0.4 * kDt);
  Frames f = Approach(30, 2.0, 2.0 - 0.4 * kDt, 0.03 / 307.0, 6);
  for (Eigen::Vector2d& q : f.current) {
    q = Eigen::Vector2d(std::cos(0.01) * q.x() - std::sin(0.01) * q.y() + 0.01,
                        std::sin(0.01) * q.x() + std::cos(0.01) * q.y() - 0.02);
  }
  // WHEN all tracks are good THEN the fit (the default) agrees with the weighted pairs
  const SizeDivergence::Result good = Compute(VisionParams::Divergence(), f);
  ASSERT_TRUE(good.ok);
  EXPECT_NEAR(good.divergence_radps, Compute(Pairs(), f).divergence_radps, 0.01);
  EXPECT_NEAR(good.divergence_radps, truth, 0.02);
  // WHEN one corner is tracked 3 px off THEN the pairs' mean moves by more than 0.05 1/s and
  // the robust fit by less than a tenth of that
  f.current[7] += Eigen::Vector2d(3.0 / 307.0, 0.0);
  const double pairs_error = Compute(Pairs(), f).divergence_radps - truth;
  const double fit_error = Compute(VisionParams::Divergence(), f).divergence_radps - truth;
  std::printf("[ figures ] one corner 3 px off: pairs' error %+.4f, robust fit's %+.4f 1/s\n",
              pairs_error, fit_error);
  EXPECT_GT(std::abs(pairs_error), 0.05);
  EXPECT_LT(std::abs(fit_error - (good.divergence_radps - truth)), 0.005);
}

TEST(SizeDivergence, WeightingByLengthLowersTheErrorOfSubPixelNoise) {
  // GIVEN 25 corners approaching at theta_z = -0.2 with 0.03 px of position noise (f = 307 px),
  // over 400 frames
  const double truth = -0.2 / (1.5 - 0.2 * kDt);
  VisionParams::Divergence uniform = Pairs();
  uniform.weighting = PairWeighting::kUniform;
  double uniform2 = 0.0, weighted2 = 0.0;
  for (std::uint32_t seed = 1; seed <= 400; ++seed) {
    const Frames f = Approach(25, 1.5, 1.5 - 0.2 * kDt, 0.03 / 307.0, 100 + seed);
    const double u = Compute(uniform, f).divergence_radps - truth;
    const double w = Compute(Pairs(), f).divergence_radps - truth;
    uniform2 += u * u;
    weighted2 += w * w;
  }
  // WHEN the pairs are weighted by their squared length (the default) or not (the paper)
  // THEN the weighted mean's RMS error is well below the plain mean's
  const double uniform_rms = std::sqrt(uniform2 / 400), weighted_rms = std::sqrt(weighted2 / 400);
  std::printf("[ figures ] divergence RMS under 0.03 px noise: plain mean %.4f, weighted %.4f 1/s\n",
              uniform_rms, weighted_rms);
  EXPECT_LT(weighted_rms, 0.92 * uniform_rms);
}

TEST(SizeDivergence, TooFewPairsIsNotOk) {
  VisionParams::Divergence params;
  params.min_pairs = 10;
  // Four corners make six pairs.
  const SizeDivergence::Result r = Compute(params, Approach(4, 1.0, 0.99, 0.0, 7));
  EXPECT_FALSE(r.ok);
  EXPECT_LE(r.pairs, 6u);
  // A non-positive interval gives nothing.
  SizeDivergence divergence(params, 10);
  const Frames f = Approach(10, 1.0, 0.99, 0.0, 8);
  EXPECT_FALSE(divergence.Compute(f.previous.data(), f.current.data(), 10, 0.0, 0.0, 0).ok);
}

// Corners on the plane n . P = d (camera coordinates, Z along the optical axis), seen before and
// after the camera moved by velocity * kDt; the true divergence is d-dot / d at the later frame.
struct PlaneFrames {
  Frames frames;
  double true_divergence_radps = 0.0;
};

PlaneFrames OverPlane(int n, const Eigen::Vector3d& normal, double d_m,
                      const Eigen::Vector3d& velocity_mps, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> where(-0.35, 0.35);
  const Eigen::Vector3d unit = normal.normalized();
  const Eigen::Vector3d moved = velocity_mps * kDt;
  PlaneFrames out;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d ray(where(rng), where(rng), 1.0);
    const Eigen::Vector3d p = ray * d_m / unit.dot(ray);
    const Eigen::Vector3d q = p - moved;
    out.frames.previous.push_back(p.head<2>() / p.z());
    out.frames.current.push_back(q.head<2>() / q.z());
  }
  const double d1 = d_m - unit.dot(moved);
  out.true_divergence_radps = (d1 - d_m) / (d1 * kDt);
  return out;
}

VisionParams::Divergence Compensated() {
  VisionParams::Divergence params = Pairs();
  params.slope_compensation = 1.0;
  return params;
}

TEST(SizeDivergence, OverASlopeItSeesTheSlopeBackwardsUnlessCompensated) {
  // GIVEN a surface rising 0.3 m per m ahead (+y), 1 m below the camera, flown towards at
  // 0.8 m/s while descending at 0.1 m/s: the surface comes closer at 0.34 m/s
  const double slope = 0.3;
  const PlaneFrames p = OverPlane(25, Eigen::Vector3d(0.0, slope, 1.0),
                                  1.0 / std::sqrt(1.0 + slope * slope),
                                  Eigen::Vector3d(0.0, 0.8, 0.1), 11);
  ASSERT_NEAR(p.true_divergence_radps, -0.34, 0.01);
  // WHEN the divergence is measured plain and with the slope correction
  const SizeDivergence::Result plain = Compute(Pairs(), p.frames);
  const SizeDivergence::Result corrected = Compute(Compensated(), p.frames);
  // THEN the plain size divergence reads -(0.1 - 0.24 / 2) = +0.02: the rise as moving away
  ASSERT_TRUE(plain.ok);
  EXPECT_NEAR(plain.divergence_radps, 0.02, 0.02);
  EXPECT_EQ(plain.compensation, 0.0);
  // AND the corrected one gives the truth
  ASSERT_TRUE(corrected.ok);
  EXPECT_EQ(corrected.compensation, 1.0);
  EXPECT_NEAR(corrected.divergence_radps, p.true_divergence_radps, 0.01);
}

TEST(SizeDivergence, TheCorrectionHoldsForAnySlopeDirectionAndLeavesFlatGroundAlone) {
  // GIVEN the same flight over a surface rising sideways (+x), then obliquely, then flat
  for (const Eigen::Vector3d& normal :
       {Eigen::Vector3d(0.3, 0.0, 1.0), Eigen::Vector3d(0.2, -0.25, 1.0),
        Eigen::Vector3d(0.0, 0.0, 1.0)}) {
    const double d = 1.0 / normal.norm();
    const PlaneFrames p = OverPlane(25, normal, d, Eigen::Vector3d(0.0, 0.8, 0.1), 12);
    // THEN the corrected divergence is the truth
    const SizeDivergence::Result corrected = Compute(Compensated(), p.frames);
    ASSERT_TRUE(corrected.ok);
    EXPECT_NEAR(corrected.divergence_radps, p.true_divergence_radps, 0.01) << normal.transpose();
  }
  // AND over flat ground both agree with the paper's
  const PlaneFrames flat = OverPlane(25, Eigen::Vector3d(0.0, 0.0, 1.0), 1.0,
                                     Eigen::Vector3d(0.3, 0.8, 0.1), 13);
  EXPECT_NEAR(Compute(Compensated(), flat.frames).divergence_radps,
              Compute(Pairs(), flat.frames).divergence_radps, 1e-3);
}

TEST(SizeDivergence, TheCorrectionFadesOutWithTheLateralFlow) {
  // GIVEN the rising surface flown towards at a quarter of the full-correction flow
  VisionParams::Divergence params = Compensated();
  params.slope_full_flow_radps = 3.2;  // the flow is 0.8 rad/s at 1 m
  const double slope = 0.3;
  const PlaneFrames p = OverPlane(25, Eigen::Vector3d(0.0, slope, 1.0),
                                  1.0 / std::sqrt(1.0 + slope * slope),
                                  Eigen::Vector3d(0.0, 0.8, 0.1), 14);
  const double plain = Compute(Pairs(), p.frames).divergence_radps;
  const SizeDivergence::Result r = Compute(params, p.frames);
  // THEN a quarter of the correction is applied
  EXPECT_NEAR(r.compensation, 0.25, 0.02);
  EXPECT_NEAR(r.divergence_radps, plain + r.compensation * (p.true_divergence_radps - plain),
              0.01);
  // AND in hover there is nothing to correct and no direction to correct along
  const PlaneFrames still = OverPlane(25, Eigen::Vector3d(0.0, slope, 1.0), 1.0,
                                      Eigen::Vector3d(0.0, 0.0, 0.0), 15);
  const SizeDivergence::Result hover = Compute(Compensated(), still.frames);
  EXPECT_EQ(hover.compensation, 0.0);
  EXPECT_NEAR(hover.divergence_radps, 0.0, 1e-12);
}

VisionParams::Divergence Affine() {
  VisionParams::Divergence params;
  params.fit = DivergenceFit::kRobustAffine;
  params.slope_compensation = 1.0;
  return params;
}

TEST(SizeDivergence, TheRobustAffineFitCorrectsTheSlopeAsThePairsDo) {
  // GIVEN the flights over a surface rising ahead, sideways, obliquely, and over flat ground
  for (const Eigen::Vector3d& normal :
       {Eigen::Vector3d(0.0, 0.3, 1.0), Eigen::Vector3d(0.3, 0.0, 1.0),
        Eigen::Vector3d(0.2, -0.25, 1.0), Eigen::Vector3d(0.0, 0.0, 1.0)}) {
    const PlaneFrames p = OverPlane(25, normal, 1.0 / normal.norm(),
                                    Eigen::Vector3d(0.0, 0.8, 0.1), 16);
    // WHEN the robust affine fit measures the divergence with the correction
    const SizeDivergence::Result affine = Compute(Affine(), p.frames);
    // THEN it gives the truth, as the corrected pairs do
    ASSERT_TRUE(affine.ok) << normal.transpose();
    EXPECT_EQ(affine.compensation, 1.0);
    EXPECT_NEAR(affine.divergence_radps, p.true_divergence_radps, 0.01) << normal.transpose();
    EXPECT_NEAR(affine.divergence_radps, Compute(Compensated(), p.frames).divergence_radps, 0.01);
  }
  // AND without the correction it is the size divergence (the similarity's, on flat ground)
  VisionParams::Divergence plain = Affine();
  plain.slope_compensation = 0.0;
  const PlaneFrames flat = OverPlane(25, Eigen::Vector3d(0.0, 0.0, 1.0), 1.0,
                                     Eigen::Vector3d(0.3, 0.8, 0.1), 17);
  EXPECT_NEAR(Compute(plain, flat.frames).divergence_radps,
              Compute(VisionParams::Divergence(), flat.frames).divergence_radps, 1e-4);
  EXPECT_EQ(Compute(plain, flat.frames).compensation, 0.0);
}

TEST(SizeDivergence, OneCornerTrackedWrongBreaksThePairsCorrectionButNotTheRobustAffineOne) {
  // GIVEN 25 corners over the rising surface, 0.05 px of tracking noise, and one corner tracked
  // 20 px off (as a top-up corner over the undulating terrain was, at 0.3 m, seed 31)
  const double slope = 0.3;
  PlaneFrames p = OverPlane(25, Eigen::Vector3d(0.0, slope, 1.0),
                            1.0 / std::sqrt(1.0 + slope * slope),
                            Eigen::Vector3d(0.0, 0.8, 0.1), 18);
  std::mt19937 rng(19);
  std::normal_distribution<double> noise(0.0, 0.05 / 307.0);
  for (Eigen::Vector2d& q : p.frames.current) q += Eigen::Vector2d(noise(rng), noise(rng));
  p.frames.current[20] += Eigen::Vector2d(6.0 / 307.0, 19.0 / 307.0);
  // WHEN both corrected fits measure it
  const double pairs_error =
      Compute(Compensated(), p.frames).divergence_radps - p.true_divergence_radps;
  const double affine_error =
      Compute(Affine(), p.frames).divergence_radps - p.true_divergence_radps;
  std::printf("[ figures ] slope 0.3, one corner 20 px off: corrected pairs' error %+.3f, "
              "robust affine's %+.3f 1/s\n",
              pairs_error, affine_error);
  // THEN the pairs' correction is off by more than 1 rad/s, the robust affine one by < 0.05
  EXPECT_GT(std::abs(pairs_error), 1.0);
  EXPECT_LT(std::abs(affine_error), 0.05);
}

TEST(SizeDivergence, TheRobustAffineFitNeedsCornersThatSpanTheImage) {
  // GIVEN corners all on one line, and too few corners
  Frames line = Approach(10, 1.0, 0.99, 0.0, 20);
  for (auto* v : {&line.previous, &line.current}) {
    for (Eigen::Vector2d& q : *v) q.y() = 0.5 * q.x();
  }
  // THEN there is no divergence from them
  EXPECT_FALSE(Compute(Affine(), line).ok);
  EXPECT_FALSE(Compute(Affine(), Approach(2, 1.0, 0.99, 0.0, 21)).ok);
}

TEST(SizeDivergence, SlopeCompensationNeedsTheMeanOverPairs) {
  VisionParams params;
  params.divergence.slope_compensation = 1.0;
  EXPECT_THROW(params.Validate(), std::invalid_argument);  // the default robust fit
  params.divergence.fit = DivergenceFit::kRobustAffine;
  EXPECT_NO_THROW(params.Validate());
  params.divergence.fit = DivergenceFit::kPairs;
  params.divergence.statistic = FlowStatistic::kMedian;
  EXPECT_THROW(params.Validate(), std::invalid_argument);
  params.divergence.statistic = FlowStatistic::kMean;
  EXPECT_NO_THROW(params.Validate());
  params.divergence.slope_compensation = 1.5;
  EXPECT_THROW(params.Validate(), std::invalid_argument);
}

}  // namespace
}  // namespace flowindi::vision
