#include "flowindi/vision/vision_params.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace flowindi::vision {
namespace {

template <class T>
std::string Text(T value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

template <class T>
void RequireRange(const char* field, T value, T low, T high) {
  if (!(value >= low && value <= high)) {  // also false for NaN
    throw std::invalid_argument(std::string(field) + " must be in [" + Text(low) + ", " +
                                Text(high) + "], got " + Text(value));
  }
}

}  // namespace

void VisionParams::Validate() const {
  RequireRange<std::uint32_t>("detection.target_corners", detection.target_corners, 4, kMaxCorners);
  RequireRange<std::uint32_t>("detection.fast_threshold_min", detection.fast_threshold_min, 1, 254);
  RequireRange<std::uint32_t>("detection.fast_threshold_max", detection.fast_threshold_max,
                              detection.fast_threshold_min, 254);
  RequireRange<std::uint32_t>("detection.fast_threshold", detection.fast_threshold,
                              detection.fast_threshold_min, detection.fast_threshold_max);
  RequireRange<std::uint32_t>("detection.fast_threshold_step", detection.fast_threshold_step, 0,
                              50);
  RequireRange("detection.min_distance_px", detection.min_distance_px, 1.0, 100.0);
  RequireRange<std::uint32_t>("detection.border_px", detection.border_px, 3, 100);
  RequireRange("detection.redetect_fraction", detection.redetect_fraction, 0.0, 1.0);
  RequireRange<std::uint32_t>("detection.grid_cells", detection.grid_cells, 0, 8);

  if (tracking.window_px % 2 == 0) {
    throw std::invalid_argument("tracking.window_px must be odd and in [5, 41], got " +
                                Text(tracking.window_px));
  }
  RequireRange<std::uint32_t>("tracking.window_px", tracking.window_px, 5, 41);
  RequireRange<std::uint32_t>("tracking.pyramid_levels", tracking.pyramid_levels, 0, 5);
  RequireRange<std::uint32_t>("tracking.max_iterations", tracking.max_iterations, 1, 100);
  RequireRange("tracking.epsilon_px", tracking.epsilon_px, 1e-4, 1.0);
  RequireRange("tracking.min_eigenvalue", tracking.min_eigenvalue, 0.0, 1.0);
  RequireRange("tracking.max_forward_backward_error_px", tracking.max_forward_backward_error_px,
               0.01, 10.0);
  RequireRange<std::uint32_t>("tracking.keyframe_interval", tracking.keyframe_interval, 1, 90);
  RequireRange("tracking.keyframe_max_scale_change", tracking.keyframe_max_scale_change, 0.0, 0.1);
  RequireRange<std::uint32_t>("tracking.max_keyframes", tracking.max_keyframes, 1,
                              kMaxKeyframes);

  if (flow.lateral_statistic != FlowStatistic::kMedian &&
      flow.lateral_statistic != FlowStatistic::kMean) {
    throw std::invalid_argument("flow.lateral_statistic must be MEDIAN or MEAN");
  }
  RequireRange<std::uint32_t>("flow.min_inliers", flow.min_inliers, 2, detection.target_corners);

  if (derotation.source != RotationSource::kGyro &&
      derotation.source != RotationSource::kAttitude) {
    throw std::invalid_argument("derotation.source must be GYRO or ATTITUDE");
  }
  if (derotation.frame != DerotationFrame::kLevel &&
      derotation.frame != DerotationFrame::kPreviousCamera) {
    throw std::invalid_argument("derotation.frame must be LEVEL or PREVIOUS_CAMERA");
  }
  RequireRange("derotation.max_extrapolation_s", derotation.max_extrapolation_s, 0.0, 0.5);

  RequireRange<std::uint32_t>("divergence.max_pairs", divergence.max_pairs, 0, 1000000);
  RequireRange("divergence.min_pair_distance_px", divergence.min_pair_distance_px, 0.0, 500.0);
  if (divergence.statistic != FlowStatistic::kMedian &&
      divergence.statistic != FlowStatistic::kMean) {
    throw std::invalid_argument("divergence.statistic must be MEDIAN or MEAN");
  }
  if (divergence.weighting != PairWeighting::kUniform &&
      divergence.weighting != PairWeighting::kLengthSquared) {
    throw std::invalid_argument("divergence.weighting must be UNIFORM or LENGTH_SQUARED");
  }
  if (divergence.fit != DivergenceFit::kPairs && divergence.fit != DivergenceFit::kRobustSimilarity &&
      divergence.fit != DivergenceFit::kRobustAffine) {
    throw std::invalid_argument("divergence.fit must be PAIRS, ROBUST_SIMILARITY or ROBUST_AFFINE");
  }
  RequireRange("divergence.robust_threshold", divergence.robust_threshold, 1.0, 10.0);
  RequireRange<std::uint32_t>("divergence.min_pairs", divergence.min_pairs, 1, 100000);
  RequireRange("divergence.slope_compensation", divergence.slope_compensation, 0.0, 1.0);
  RequireRange("divergence.slope_full_flow_radps", divergence.slope_full_flow_radps, 0.01, 10.0);
  if (divergence.slope_compensation > 0.0 && divergence.fit == DivergenceFit::kRobustSimilarity) {
    throw std::invalid_argument(
        "divergence.slope_compensation needs divergence.fit ROBUST_AFFINE or PAIRS (a similarity "
        "scales alike in every direction, so it has no slope term to correct)");
  }
  if (divergence.slope_compensation > 0.0 && divergence.fit == DivergenceFit::kPairs &&
      divergence.statistic != FlowStatistic::kMean) {
    throw std::invalid_argument(
        "divergence.slope_compensation needs divergence.statistic MEAN (it is a least-squares "
        "fit over the pairs)");
  }

  RequireRange("image.black_level", image.black_level, 0.0, 255.0);
  RequireRange("image.saturated_level", image.saturated_level, image.black_level, 255.0);
  RequireRange("image.min_contrast", image.min_contrast, 0.0, 128.0);
  RequireRange("image.max_frame_interval_s", image.max_frame_interval_s, 1e-3, 10.0);
}

}  // namespace flowindi::vision
