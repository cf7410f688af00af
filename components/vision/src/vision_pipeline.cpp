#include "flowindi/vision/vision_pipeline.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

namespace flowindi::vision {
namespace {

const VisionParams& Validated(const VisionParams& params) {
  params.Validate();
  return params;
}

// Mean and standard deviation of the grey levels on every second row and column: enough to
// tell a black, saturated or featureless frame, at a quarter of the cost.
void ImageStatistics(const GrayImageView& image, double* mean, double* std_dev) noexcept {
  std::uint64_t sum = 0, sum2 = 0, count = 0;
  for (int y = 0; y < image.height; y += 2) {
    const std::uint8_t* row = image.data + static_cast<std::ptrdiff_t>(y) * image.step;
    std::uint32_t row_sum = 0, row_sum2 = 0;
    for (int x = 0; x < image.width; x += 2) {
      const std::uint32_t v = row[x];
      row_sum += v;
      row_sum2 += v * v;
    }
    sum += row_sum;
    sum2 += row_sum2;
    count += static_cast<std::uint64_t>((image.width + 1) / 2);
  }
  const double n = static_cast<double>(count);
  *mean = static_cast<double>(sum) / n;
  *std_dev = std::sqrt(std::max(0.0, static_cast<double>(sum2) / n - *mean * *mean));
}

// Normalised image coordinates of pixel p, as a homogeneous ray.
Eigen::Vector3d Ray(const cv::Point2f& p, const CameraIntrinsics& k) {
  return Eigen::Vector3d((static_cast<double>(p.x) - k.cx_px) / k.fx_px,
                         (static_cast<double>(p.y) - k.cy_px) / k.fy_px, 1.0);
}

}  // namespace

VisionPipeline::VisionPipeline(const VisionParams& params)
    : params_(Validated(params)),
      detector_(params.detection),
      tracker_(params.tracking),
      geometry_(params),
      divergence_(params.divergence, params.detection.target_corners) {
  const std::size_t most = VisionParams::kMaxCorners;
  corners_.reserve(most);
  anchors_.reserve(most);
  keyframes_.reserve(most);
  tracked_.reserve(most);
  inlier_.reserve(most);
}

void VisionPipeline::Reserve(int width, int height) {
  detector_.Reserve(width, height);
  tracker_.Reserve(width, height);
  width_ = width;
  height_ = height;
  Restart();
}

void VisionPipeline::Restart() noexcept {
  tracker_.Restart();
  sequence_ = false;
  carry_over_pending_ = false;
  corners_.clear();
  anchors_.clear();
  keyframes_.clear();
  last_valid_ = false;
}

void VisionPipeline::Finish(FlowStatus status) noexcept {
  result_.status = status;
  result_.valid = status == FlowStatus::kValid;
  result_.fast_threshold = detector_.threshold();
  last_valid_ = result_.valid;
  if (result_.valid) last_flow_radps_ = result_.flow_radps;
}

void VisionPipeline::TopUpCorners(const cv::Mat& image) noexcept {
  const CornerDetector::Result detection = detector_.TopUp(image, &corners_);
  if (!detection.ok) ++internal_errors_;
  // New corners are anchored where they were found (the current frame, a keyframe).
  if (corners_.size() > anchors_.size()) {
    const std::uint8_t id = tracker_.HoldCurrent();
    anchors_.insert(anchors_.end(), corners_.begin() + static_cast<std::ptrdiff_t>(anchors_.size()),
                    corners_.end());
    keyframes_.resize(corners_.size(), id);
  }
  if (!detection.ran) return;
  result_.detected = true;
  result_.fast_count = detection.fast_count;
}

void VisionPipeline::MakeKeyframe(const cv::Mat& image) noexcept {
  frames_since_keyframe_ = 0;
  tracker_.ReleaseUnused(keyframes_);
  const std::uint8_t id = tracker_.HoldCurrent();
  // Anchored anew where the scale has changed too much since the keyframe, as the last
  // divergence has it.
  const double scale_rate = last_valid_ ? std::abs(last_flow_radps_(2)) * result_.dt_s : 0.0;
  if (scale_rate > 0.0) {
    const double oldest = params_.tracking.keyframe_max_scale_change / scale_rate;
    for (std::size_t i = 0; i < corners_.size(); ++i) {
      // its age when the next frame is tracked from it
      if (static_cast<double>(tracker_.Age(keyframes_[i]) + 1) <= oldest) continue;
      anchors_[i] = corners_[i];
      keyframes_[i] = id;
    }
  }
  // Over the limit: the oldest keyframe's corners are anchored anew where they are now.
  for (int oldest = tracker_.KeyframeToRelease(); oldest >= 0;
       oldest = tracker_.KeyframeToRelease()) {
    for (std::size_t i = 0; i < corners_.size(); ++i) {
      if (keyframes_[i] != oldest) continue;
      anchors_[i] = corners_[i];
      keyframes_[i] = id;
    }
    tracker_.ReleaseUnused(keyframes_);
  }
  TopUpCorners(image);
  tracker_.ReleaseUnused(keyframes_);
}

void VisionPipeline::PredictPositions(const CameraIntrinsics& k,
                                      const FrameMotion& motion) noexcept {
  tracked_.assign(corners_.begin(), corners_.end());
  if (!params_.tracking.predict_motion) return;
  const bool rotate = params_.derotation.enabled && motion.rotation_known;
  const Eigen::Matrix3d c = BodyToCamera();
  // Pure rotation: a ray r_prev in the previous camera is c R^T c^T r_prev in the current one.
  const Eigen::Matrix3d current_from_previous =
      rotate ? Eigen::Matrix3d(c * motion.previous_from_current.transpose() * c.transpose())
             : Eigen::Matrix3d::Identity();
  const double dt_s = result_.dt_s;
  const double theta_x = last_valid_ ? last_flow_radps_(0) : 0.0;
  const double theta_y = last_valid_ ? last_flow_radps_(1) : 0.0;
  const double theta_z = last_valid_ ? last_flow_radps_(2) : 0.0;
  const float width = static_cast<float>(width_ - 1), height = static_cast<float>(height_ - 1);
  for (std::size_t i = 0; i < corners_.size(); ++i) {
    const Eigen::Vector3d r = current_from_previous * Ray(corners_[i], k);
    if (r.z() <= 1e-6) continue;
    const double x = r.x() / r.z(), y = r.y() / r.z();
    // Translation as last seen: du/dt / fx = theta_y - x theta_z, dv/dt / fy = theta_x - y theta_z.
    const double xp = x + (theta_y - x * theta_z) * dt_s;
    const double yp = y + (theta_x - y * theta_z) * dt_s;
    const cv::Point2f p(static_cast<float>(xp * k.fx_px + k.cx_px),
                        static_cast<float>(yp * k.fy_px + k.cy_px));
    if (p.x >= 0.0f && p.y >= 0.0f && p.x <= width && p.y <= height) tracked_[i] = p;
  }
}

void VisionPipeline::ComputeFlow(const CameraIntrinsics& k, const FrameMotion& motion) noexcept {
  const double dt_s = result_.dt_s;
  const FlowGeometry::Derotated d =
      geometry_.Derotate(corners_, tracked_, inlier_, k, motion, dt_s);
  result_.derotated = d.derotated;
  result_.levelled = d.levelled;
  result_.inliers = static_cast<std::uint32_t>(d.count);
  result_.spread_px = d.spread_px;
  result_.derotation_radps = d.rotational_flow_radps;
  if (d.count < params_.flow.min_inliers) {
    Finish(FlowStatus::kTrackingLost);
    return;
  }
  // theta_z by size divergence.
  const double focal_px = 0.5 * (k.fx_px + k.fy_px);
  const SizeDivergence::Result divergence =
      divergence_.Compute(geometry_.previous().data(), geometry_.current().data(), d.count, dt_s,
                          params_.divergence.min_pair_distance_px / focal_px, frame_index_);
  result_.divergence_pairs = divergence.pairs;
  if (!divergence.ok) {
    Finish(FlowStatus::kDivergence);
    return;
  }
  const Eigen::Vector2d lateral = geometry_.Lateral(divergence.divergence_radps, dt_s);
  result_.flow_radps = Eigen::Vector3d(lateral(0), lateral(1), divergence.divergence_radps);
  if (!result_.flow_radps.allFinite()) {
    result_.flow_radps.setZero();
    Finish(FlowStatus::kTrackingLost);
    return;
  }
  Finish(FlowStatus::kValid);
}

const FlowFrameResult& VisionPipeline::Process(const GrayImageView& image, std::int64_t stamp_ns,
                                               const CameraIntrinsics& intrinsics,
                                               const FrameMotion& motion) noexcept {
  Measure(image, stamp_ns, intrinsics, motion);
  PrepareNextFrame();
  return result_;
}

const FlowFrameResult& VisionPipeline::Measure(const GrayImageView& image, std::int64_t stamp_ns,
                                               const CameraIntrinsics& intrinsics,
                                               const FrameMotion& motion) noexcept {
  PrepareNextFrame();  // if the caller did not, after the previous frame
  result_ = FlowFrameResult();
  result_.stamp_ns = stamp_ns;

  // 0. Frames that cannot be used at all are refused, the pipeline left as it was, so that the
  // next good frame gives what it would have given without them: a malformed frame (no pixels,
  // a size out of bounds, a row stride shorter than a row, implausible intrinsics), and one not
  // stamped after the previous frame (repeated, reordered, or the source's clock gone back).
  const int min_side = 2 * static_cast<int>(params_.detection.border_px) + 8;
  const bool well_formed = image.data != nullptr && image.width >= min_side &&
                           image.height >= min_side && image.width <= VisionParams::kMaxWidth &&
                           image.height <= VisionParams::kMaxHeight && image.step >= image.width &&
                           intrinsics.Plausible(image.width, image.height);
  if (!well_formed || (sequence_ && stamp_ns <= previous_stamp_ns_)) {
    result_.refused = true;
    ++(well_formed ? out_of_order_frames_ : malformed_frames_);
    result_.status = well_formed ? FlowStatus::kBadTiming : FlowStatus::kBadImage;
    result_.fast_threshold = detector_.threshold();
    return result_;  // not Finish(): the last valid flow stays the next frame's prediction
  }
  ++frame_index_;

  // 1. The frame itself.
  if (image.width != width_ || image.height != height_) {
    try {
      Reserve(image.width, image.height);
    } catch (...) {
      ++internal_errors_;
      width_ = height_ = 0;
      Restart();
      Finish(FlowStatus::kBadImage);
      return result_;
    }
  }
  ImageStatistics(image, &result_.image_mean, &result_.image_contrast);
  if (result_.image_mean < params_.image.black_level ||
      result_.image_mean > params_.image.saturated_level) {
    Restart();
    Finish(FlowStatus::kBadImage);
    return result_;
  }
  if (result_.image_contrast < params_.image.min_contrast) {
    Restart();
    Finish(FlowStatus::kLowTexture);
    return result_;
  }

  // 2. The interval from the stamps.
  FlowStatus start_status = FlowStatus::kFirstFrame;
  if (sequence_) {
    result_.dt_s = static_cast<double>(stamp_ns - previous_stamp_ns_) * 1e-9;
    if (!(result_.dt_s > 0.0 && result_.dt_s <= params_.image.max_frame_interval_s)) {
      Restart();
      start_status = FlowStatus::kBadTiming;
    }
  }

  // 3. The pyramid.
  const cv::Mat frame(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.data),
                      static_cast<std::size_t>(image.step));
  if (!tracker_.AddFrame(frame)) {
    ++internal_errors_;
    Restart();
    Finish(FlowStatus::kBadImage);
    return result_;
  }
  previous_stamp_ns_ = stamp_ns;
  if (!sequence_) {
    sequence_ = true;
    corners_.clear();
    anchors_.clear();
    keyframes_.clear();
    MakeKeyframe(frame);
    Finish(start_status);
    return result_;
  }

  // 4. Track the previous frame's corners.
  result_.corners_found = static_cast<std::uint32_t>(corners_.size());
  if (corners_.size() < params_.flow.min_inliers) {
    corners_.clear();
    anchors_.clear();
    keyframes_.clear();
    MakeKeyframe(frame);
    Finish(FlowStatus::kLowTexture);
    return result_;
  }
  PredictPositions(intrinsics, motion);
  const FeatureTracker::Result tracking = tracker_.Track(anchors_, keyframes_, &tracked_, &inlier_);
  if (!tracking.ok) ++internal_errors_;
  result_.corners_tracked = tracking.tracked;
  result_.inliers = tracking.inliers;

  // 5. Derotate, divergence, lateral flow.
  if (params_.derotation.enabled && params_.derotation.require_rotation && !motion.rotation_known) {
    Finish(FlowStatus::kNoRotation);
  } else {
    ComputeFlow(intrinsics, motion);
  }

  result_.fast_threshold = detector_.threshold();
  carry_over_pending_ = true;
  return result_;
}

void VisionPipeline::PrepareNextFrame() noexcept {
  if (!carry_over_pending_) return;
  carry_over_pending_ = false;
  // 6. The inliers carry over, away from the border, with their keyframes; on a keyframe the
  // corners are topped up. The frame is the tracker's own copy (the pyramid's level 0), not the
  // caller's memory.
  const cv::Mat& frame = tracker_.current_image();
  const float border = static_cast<float>(params_.detection.border_px);
  const float right = static_cast<float>(frame.cols) - border;
  const float bottom = static_cast<float>(frame.rows) - border;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < corners_.size(); ++i) {
    const cv::Point2f& p = tracked_[i];
    if (!inlier_[i] || p.x < border || p.y < border || p.x >= right || p.y >= bottom) continue;
    corners_[kept] = p;
    anchors_[kept] = anchors_[i];
    keyframes_[kept] = keyframes_[i];
    ++kept;
  }
  corners_.resize(kept);
  anchors_.resize(kept);
  keyframes_.resize(kept);
  const double thin = params_.detection.redetect_fraction * params_.detection.target_corners;
  if (++frames_since_keyframe_ >= params_.tracking.keyframe_interval ||
      static_cast<double>(kept) < thin) {
    MakeKeyframe(frame);
  } else {
    tracker_.ReleaseUnused(keyframes_);
  }
  result_.fast_threshold = detector_.threshold();
}

}  // namespace flowindi::vision
