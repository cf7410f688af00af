// Flow divergence from the change of distances between tracked corners (paper eq.
// size_divergence, after Ho et al. 2018):
//
//   theta_z = 1/M * 1/dt * sum_i (kappa_{t-dt,i} - kappa_{t,i}) / kappa_{t-dt,i}
//
// over M corner pairs, kappa the distance between the two corners of a pair. Approaching a
// surface spreads the corners apart (kappa grows), so theta_z < 0. Both frames' corners must be
// in the same camera orientation (derotated), and in normalised image coordinates so that fx and
// fy may differ. Over all pairs, or a deterministic sample; mean (the paper) or median. The
// mean may weight each pair by kappa_{t-dt}^2 (weighting LENGTH_SQUARED, the default): a
// corner's sub-pixel error e moves a pair's ratio by about e / kappa, so the plain mean is
// dominated by the shortest pairs; the weighted one is the least-squares scale change of the
// corners' displacements. Under lateral motion Lucas-Kanade's sub-pixel errors differ from
// corner to corner (they follow each corner's sub-pixel position and texture), and the
// weighting takes a fifth to a sixth off the divergence's error (issue 20).
//
// fit ROBUST_SIMILARITY (the default) takes theta_z dt = 1 - s from the similarity (scale s, a
// rotation, a shift) that maps the earlier frame's corners onto the later ones' in the least-
// squares sense: the same estimate as the length-squared mean over pairs when every track is
// good, at O(n) rather than O(n^2) (a quarter of the whole frame's time at 100 corners). It is
// refitted three times with Huber weights, corners whose residual exceeds robust_threshold times
// the median residual weighted down in proportion, so that a corner tracked wrong (a repeated
// texture, an edge) moves the frame's divergence little; under lateral motion over brick that
// takes 5 % off the divergence's error (issue 20).
//
// Over a sloped surface, with lateral motion. For a plane n . P = d in camera coordinates and
// a camera velocity T, the flow's gradient at the image centre is
//   A = (T_z n_z / d) I - (1/d) T_xy n_xy^T,
// so a pair along the unit direction e changes length at the rate e^T A e: the approach term
// a = T_z n_z / d alike in every direction, less a term along the motion. The true divergence,
// d-dot / d, is -(a + L) with L = T . n_xy / d; the size divergence, the mean over
// directions, is -(a - L / 2): the slope's term with the wrong sign and half its size
// (flying towards a rise compresses the image along the motion while the surface comes
// closer). Fitting each pair's ratio against its direction phi to the motion,
//   ratio = b0 + b1 cos^2 phi + b2 sin phi cos phi,
// gives b0 = -a dt (across the motion) and b1 = L dt (along it), so theta_z = (b0 - b1) / dt,
// whatever the slope's direction. slope_compensation blends that in; it needs the lateral
// flow's direction, and is whole from slope_full_flow_radps of it.
//
// fit ROBUST_AFFINE fits the same correction without pairs: the affine map current = M
// previous + t over the corners (least squares, Huber-weighted as ROBUST_SIMILARITY), whose
// M - I is A dt. With e the direction of motion and e' across it, e'^T (M - I) e' = -b0 and
// e^T (M - I) e = -(b0 + b1), so theta_z dt = e^T (M - I) e - 2 e'^T (M - I) e'; without the
// correction, theta_z dt = 1 - sqrt(det M), the scale of the map. The pairs' fit weighs every
// pair alike, and one corner tracked wrong enters 24 of 300 pairs of 25 corners and moves the
// fitted b1 by several times its own error: over the undulating terrain at 0.15-0.25 m, in
// lockstep, the corrected pairs' divergence strays 0.21 rad/s RMS from the truth with bursts
// beyond 1 rad/s that make the vehicle climb; the robust affine fit, on the same frames, 0.10.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "flowindi/vision/vision_params.h"

namespace flowindi::vision {

class SizeDivergence {
 public:
  // Reserves for up to max_points points per frame.
  SizeDivergence(const VisionParams::Divergence& params, std::uint32_t max_points);

  struct Result {
    double divergence_radps = 0.0;  // [rad/s] theta_z
    std::uint32_t pairs = 0;        // pairs used
    bool ok = false;                // pairs >= params.min_pairs
    double compensation = 0.0;      // [-] share of the slope correction applied
  };

  // previous[i], current[i]: the same corner in both frames, normalised image coordinates.
  // min_pair_distance is in the same units (the node converts pixels with the focal length).
  // frame_index varies the pair sample from frame to frame, deterministically.
  Result Compute(const Eigen::Vector2d* previous, const Eigen::Vector2d* current, std::size_t n,
                 double dt_s, double min_pair_distance, std::uint64_t frame_index) noexcept;

 private:
  // theta_z dt corrected for the slope (the fit above), or NaN if the pairs' directions do
  // not span enough to fit it.
  double SlopeCorrected(const Eigen::Vector2d& motion) const noexcept;
  // fit kRobustSimilarity (above).
  Result RobustSimilarity(const Eigen::Vector2d* previous, const Eigen::Vector2d* current,
                          std::size_t n, double dt_s) noexcept;
  // fit kRobustAffine (above).
  Result RobustAffine(const Eigen::Vector2d* previous, const Eigen::Vector2d* current,
                      std::size_t n, double dt_s) noexcept;
  // The corners' means in both frames, weighted by corner_weights_.
  void WeightedMeans(const Eigen::Vector2d* previous, const Eigen::Vector2d* current,
                     std::size_t n, Eigen::Vector2d* p_mean, Eigen::Vector2d* q_mean) const noexcept;
  // Huber weights of the corners from residuals_: 1 within robust_threshold times the median
  // residual, proportionally less beyond.
  void Reweight(std::size_t n) noexcept;
  // The share of the slope correction for a mean corner displacement `motion` over dt_s.
  double CompensationShare(const Eigen::Vector2d& motion, double dt_s) const noexcept;

  VisionParams::Divergence params_;
  std::uint32_t max_points_;
  std::vector<double> ratios_;
  std::vector<double> weights_;  // kappa^2 of each pair, earlier frame (LENGTH_SQUARED)
  std::vector<Eigen::Vector2d> directions_;  // unit direction of each pair, earlier frame
  std::vector<double> corner_weights_, residuals_, sorted_;  // per corner (robust fits)
};

}  // namespace flowindi::vision
