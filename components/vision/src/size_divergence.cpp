#include "flowindi/vision/size_divergence.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace flowindi::vision {
namespace {

// splitmix64: a small, well-mixed generator, so the pair sample is the same on every machine.
std::uint64_t SplitMix64(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace

SizeDivergence::SizeDivergence(const VisionParams::Divergence& params, std::uint32_t max_points)
    : params_(params), max_points_(max_points) {
  const std::size_t all_pairs = static_cast<std::size_t>(max_points) * (max_points - 1) / 2;
  const std::size_t most =
      params.max_pairs == 0 ? all_pairs : std::min<std::size_t>(params.max_pairs, all_pairs);
  ratios_.reserve(most);
  if (params.weighting == PairWeighting::kLengthSquared) weights_.reserve(most);
  if (params.slope_compensation > 0.0) directions_.reserve(most);
  for (auto* v : {&corner_weights_, &residuals_, &sorted_}) v->reserve(max_points);
}

SizeDivergence::Result SizeDivergence::RobustSimilarity(const Eigen::Vector2d* previous,
                                                        const Eigen::Vector2d* current,
                                                        std::size_t n, double dt_s) noexcept {
  Result result;
  corner_weights_.assign(n, 1.0);
  residuals_.resize(n);
  double scale = 1.0;
  constexpr int kIterations = 4;
  for (int iteration = 0; iteration < kIterations; ++iteration) {
    Eigen::Vector2d p_mean, q_mean;
    WeightedMeans(previous, current, n, &p_mean, &q_mean);
    // The similarity current = [a -b; b a] previous + t: a rotation left over from the
    // derotation changes no distance, and does not change the scale either.
    double spp = 0.0, dot = 0.0, cross = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d dp = previous[i] - p_mean, dq = current[i] - q_mean;
      spp += corner_weights_[i] * dp.squaredNorm();
      dot += corner_weights_[i] * dp.dot(dq);
      cross += corner_weights_[i] * (dp.x() * dq.y() - dp.y() * dq.x());
    }
    if (!(spp > 0.0)) return result;
    const double a = dot / spp, b = cross / spp;
    scale = std::hypot(a, b);
    if (iteration + 1 == kIterations) break;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d dp = previous[i] - p_mean;
      const Eigen::Vector2d fitted(a * dp.x() - b * dp.y(), b * dp.x() + a * dp.y());
      residuals_[i] = (current[i] - q_mean - fitted).norm();
    }
    Reweight(n);
  }
  result.divergence_radps = (1.0 - scale) / dt_s;
  result.pairs = static_cast<std::uint32_t>(n * (n - 1) / 2);
  result.ok = result.pairs >= params_.min_pairs;
  return result;
}

void SizeDivergence::WeightedMeans(const Eigen::Vector2d* previous, const Eigen::Vector2d* current,
                                   std::size_t n, Eigen::Vector2d* p_mean,
                                   Eigen::Vector2d* q_mean) const noexcept {
  double w_sum = 0.0;
  *p_mean = Eigen::Vector2d::Zero();
  *q_mean = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    w_sum += corner_weights_[i];
    *p_mean += corner_weights_[i] * previous[i];
    *q_mean += corner_weights_[i] * current[i];
  }
  *p_mean /= w_sum;
  *q_mean /= w_sum;
}

void SizeDivergence::Reweight(std::size_t n) noexcept {
  sorted_.assign(residuals_.begin(), residuals_.begin() + static_cast<std::ptrdiff_t>(n));
  const auto middle = sorted_.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(sorted_.begin(), middle, sorted_.end());
  const double c = params_.robust_threshold * *middle;
  for (std::size_t i = 0; i < n; ++i) {
    corner_weights_[i] = residuals_[i] <= c ? 1.0 : c / residuals_[i];
  }
}

double SizeDivergence::CompensationShare(const Eigen::Vector2d& motion,
                                         double dt_s) const noexcept {
  return params_.slope_compensation *
         std::min(1.0, motion.norm() / dt_s / params_.slope_full_flow_radps);
}

SizeDivergence::Result SizeDivergence::RobustAffine(const Eigen::Vector2d* previous,
                                                    const Eigen::Vector2d* current,
                                                    std::size_t n, double dt_s) noexcept {
  Result result;
  if (n < 3) return result;
  corner_weights_.assign(n, 1.0);
  residuals_.resize(n);
  Eigen::Matrix2d m = Eigen::Matrix2d::Identity();
  Eigen::Vector2d p_mean, q_mean;
  constexpr int kIterations = 4;
  for (int iteration = 0; iteration < kIterations; ++iteration) {
    WeightedMeans(previous, current, n, &p_mean, &q_mean);
    // current - q_mean = M (previous - p_mean): M = S_qp S_pp^-1.
    Eigen::Matrix2d s_pp = Eigen::Matrix2d::Zero(), s_qp = Eigen::Matrix2d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d dp = previous[i] - p_mean, dq = current[i] - q_mean;
      s_pp.noalias() += corner_weights_[i] * dp * dp.transpose();
      s_qp.noalias() += corner_weights_[i] * dq * dp.transpose();
    }
    // Corners (nearly) on a line leave the map across it unknown.
    const double trace = s_pp.trace();
    if (!(trace > 0.0) || !(s_pp.determinant() > 1e-4 * trace * trace)) return result;
    m = s_qp * s_pp.inverse();
    if (iteration + 1 == kIterations) break;
    for (std::size_t i = 0; i < n; ++i) {
      residuals_[i] = (current[i] - q_mean - m * (previous[i] - p_mean)).norm();
    }
    Reweight(n);
  }
  const double det = m.determinant();
  if (!(det > 0.0)) return result;  // a map that flips the image is no frame-to-frame motion
  result.divergence_radps = (1.0 - std::sqrt(det)) / dt_s;
  result.pairs = static_cast<std::uint32_t>(n * (n - 1) / 2);
  result.ok = result.pairs >= params_.min_pairs;
  const Eigen::Vector2d motion = q_mean - p_mean;
  const double share = params_.slope_compensation > 0.0 && motion.norm() > 0.0
                           ? CompensationShare(motion, dt_s)
                           : 0.0;
  if (result.ok && share > 0.0) {
    const Eigen::Vector2d along = motion.normalized();
    const Eigen::Vector2d across(-along.y(), along.x());
    const Eigen::Matrix2d g = m - Eigen::Matrix2d::Identity();
    const double corrected = along.dot(g * along) - 2.0 * across.dot(g * across);
    result.divergence_radps += share * (corrected / dt_s - result.divergence_radps);
    result.compensation = share;
  }
  return result;
}

double SizeDivergence::SlopeCorrected(const Eigen::Vector2d& motion) const noexcept {
  // Least squares of ratio = b0 + b1 cos^2 + b2 sin cos over the pairs (normal equations).
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  const Eigen::Vector2d along = motion.normalized();
  for (std::size_t k = 0; k < ratios_.size(); ++k) {
    const double c = directions_[k].dot(along);
    const double s = along.x() * directions_[k].y() - along.y() * directions_[k].x();
    const Eigen::Vector3d x(1.0, c * c, s * c);
    normal.noalias() += x * x.transpose();
    rhs.noalias() += x * ratios_[k];
  }
  const Eigen::LDLT<Eigen::Matrix3d> solver(normal);
  // Pairs all along one direction leave b1 unknown: no correction then.
  if (solver.info() != Eigen::Success || solver.vectorD().minCoeff() <
                                             1e-3 * static_cast<double>(ratios_.size())) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const Eigen::Vector3d b = solver.solve(rhs);
  return b(0) - b(1);
}

SizeDivergence::Result SizeDivergence::Compute(const Eigen::Vector2d* previous,
                                               const Eigen::Vector2d* current, std::size_t n,
                                               double dt_s, double min_pair_distance,
                                               std::uint64_t frame_index) noexcept {
  Result result;
  ratios_.clear();
  weights_.clear();
  directions_.clear();
  n = std::min<std::size_t>(n, max_points_);
  if (n < 2 || !(dt_s > 0.0)) return result;
  if (params_.fit == DivergenceFit::kRobustSimilarity) return RobustSimilarity(previous, current, n, dt_s);
  if (params_.fit == DivergenceFit::kRobustAffine) return RobustAffine(previous, current, n, dt_s);
  const bool directions = params_.slope_compensation > 0.0;
  const bool weighted = params_.weighting == PairWeighting::kLengthSquared &&
                        params_.statistic == FlowStatistic::kMean;
  const double min_distance2 = min_pair_distance * min_pair_distance;
  const auto add_pair = [&](std::size_t i, std::size_t j) {
    const Eigen::Vector2d before = previous[i] - previous[j];
    const double before2 = before.squaredNorm();
    if (before2 < min_distance2 || before2 <= 0.0) return;
    const double after2 = (current[i] - current[j]).squaredNorm();
    // (kappa_before - kappa_after) / kappa_before
    ratios_.push_back(1.0 - std::sqrt(after2 / before2));
    if (weighted) weights_.push_back(before2);
    if (directions) directions_.push_back(before / std::sqrt(before2));
  };

  const std::size_t all_pairs = n * (n - 1) / 2;
  if (params_.max_pairs == 0 || params_.max_pairs >= all_pairs) {
    for (std::size_t i = 0; i + 1 < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) add_pair(i, j);
    }
  } else {
    std::uint64_t state = params_.sample_seed ^ (frame_index * 0x2545f4914f6cdd1dull);
    for (std::uint32_t k = 0; k < params_.max_pairs; ++k) {
      // below n, so exact in a 32-bit size_t too (the modulo is taken in 64 bits on every target)
      const auto i = static_cast<std::size_t>(SplitMix64(&state) % n);
      auto j = static_cast<std::size_t>(SplitMix64(&state) % (n - 1));
      if (j >= i) ++j;  // a pair of two different corners, uniformly
      add_pair(i, j);
    }
  }

  result.pairs = static_cast<std::uint32_t>(ratios_.size());
  if (ratios_.empty()) return result;
  double statistic = 0.0;
  if (params_.statistic == FlowStatistic::kMedian) {
    const auto middle = ratios_.begin() + static_cast<std::ptrdiff_t>(ratios_.size() / 2);
    std::nth_element(ratios_.begin(), middle, ratios_.end());
    statistic = *middle;
  } else if (weighted) {
    double weight_sum = 0.0;
    for (std::size_t k = 0; k < ratios_.size(); ++k) {
      statistic += weights_[k] * ratios_[k];
      weight_sum += weights_[k];
    }
    statistic /= weight_sum;
  } else {
    for (double r : ratios_) statistic += r;
    statistic /= static_cast<double>(ratios_.size());
  }
  result.divergence_radps = statistic / dt_s;
  result.ok = result.pairs >= params_.min_pairs;
  if (directions && result.ok) {
    Eigen::Vector2d motion = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < n; ++i) motion += current[i] - previous[i];
    motion /= static_cast<double>(n);
    const double share = CompensationShare(motion, dt_s);
    const double corrected = share > 0.0 ? SlopeCorrected(motion) : 0.0;
    if (std::isfinite(corrected)) {
      result.divergence_radps += share * (corrected / dt_s - result.divergence_radps);
      result.compensation = share;
    }
  }
  return result;
}

}  // namespace flowindi::vision
