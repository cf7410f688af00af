#include "vision_config.h"

#include <stdexcept>
#include <string>

namespace flowindi::vision {
namespace {

FlowStatistic Statistic(flowindi::config::VisionConfig::Statistic s) {
  return s == flowindi::config::VisionConfig::MEAN ? FlowStatistic::kMean : FlowStatistic::kMedian;
}

}  // namespace

VisionParams ToParams(const flowindi::config::VisionConfig& config) {
  VisionParams p;
  const auto& d = config.detection();
  p.detection.target_corners = d.target_corners();
  p.detection.fast_threshold = d.fast_threshold();
  p.detection.fast_threshold_min = d.fast_threshold_min();
  p.detection.fast_threshold_max = d.fast_threshold_max();
  p.detection.fast_threshold_step = d.fast_threshold_step();
  p.detection.min_distance_px = d.min_distance_px();
  p.detection.border_px = d.border_px();
  p.detection.redetect_fraction = d.redetect_fraction();
  p.detection.grid_cells = d.grid_cells();
  const auto& t = config.tracking();
  p.tracking.window_px = t.window_px();
  p.tracking.pyramid_levels = t.pyramid_levels();
  p.tracking.max_iterations = t.max_iterations();
  p.tracking.epsilon_px = t.epsilon_px();
  p.tracking.min_eigenvalue = t.min_eigenvalue();
  p.tracking.max_forward_backward_error_px = t.max_forward_backward_error_px();
  p.tracking.predict_motion = t.predict_motion();
  p.tracking.keyframe_interval = t.keyframe_interval();
  p.tracking.max_keyframes = t.max_keyframes();
  p.tracking.keyframe_max_scale_change = t.keyframe_max_scale_change();
  p.flow.lateral_statistic = Statistic(config.flow().lateral_statistic());
  p.flow.min_inliers = config.flow().min_inliers();
  const auto& r = config.derotation();
  p.derotation.enabled = r.enabled();
  p.derotation.source = r.source() == flowindi::config::VisionDerotation::ATTITUDE
                            ? RotationSource::kAttitude
                            : RotationSource::kGyro;
  p.derotation.frame = r.frame() == flowindi::config::VisionDerotation::PREVIOUS_CAMERA
                           ? DerotationFrame::kPreviousCamera
                           : DerotationFrame::kLevel;
  p.derotation.max_extrapolation_s = r.max_extrapolation_s();
  p.derotation.require_rotation = r.require_imu();
  const auto& v = config.divergence();
  p.divergence.max_pairs = v.max_pairs();
  p.divergence.min_pair_distance_px = v.min_pair_distance_px();
  p.divergence.statistic = Statistic(v.statistic());
  p.divergence.weighting = v.weighting() == flowindi::config::VisionDivergence::UNIFORM
                               ? PairWeighting::kUniform
                               : PairWeighting::kLengthSquared;
  switch (v.fit()) {
    case flowindi::config::VisionDivergence::PAIRS:
      p.divergence.fit = DivergenceFit::kPairs;
      break;
    case flowindi::config::VisionDivergence::ROBUST_AFFINE:
      p.divergence.fit = DivergenceFit::kRobustAffine;
      break;
    default:
      p.divergence.fit = DivergenceFit::kRobustSimilarity;
      break;
  }
  p.divergence.robust_threshold = v.robust_threshold();
  p.divergence.min_pairs = v.min_pairs();
  p.divergence.sample_seed = v.sample_seed();
  p.divergence.slope_compensation = v.slope_compensation();
  p.divergence.slope_full_flow_radps = v.slope_full_flow_radps();
  const auto& i = config.image();
  p.image.black_level = i.black_level();
  p.image.saturated_level = i.saturated_level();
  p.image.min_contrast = i.min_contrast();
  p.image.max_frame_interval_s = i.max_frame_interval_s();
  return p;
}

void VisionNodeSettings::Validate() const {
  if (!(imu_wait_s >= 0.0 && imu_wait_s <= 0.1)) {
    throw std::invalid_argument("derotation.imu_wait_s must be in [0, 0.1], got " +
                                std::to_string(imu_wait_s));
  }
  if (!(debug_image_rate_hz >= 0.0 && debug_image_rate_hz <= 30.0)) {
    throw std::invalid_argument("debug_image.rate_hz must be in [0, 30], got " +
                                std::to_string(debug_image_rate_hz));
  }
  if (imu_history < 16 || imu_history > 100000) {
    throw std::invalid_argument("derotation.imu_history must be in [16, 100000], got " +
                                std::to_string(imu_history));
  }
}

VisionNodeSettings ToNodeSettings(const flowindi::config::VisionConfig& config) {
  VisionNodeSettings s;
  s.imu_wait_s = config.derotation().imu_wait_s();
  s.imu_history = config.derotation().imu_history();
  s.debug_image_rate_hz = config.debug_image().rate_hz();
  return s;
}

}  // namespace flowindi::vision
