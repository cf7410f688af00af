// The vision core: from bottom-camera frames (and the IMU's rotation between them) to the
// optical-flow observables of the paper, theta = [theta_x, theta_y, theta_z] in rad/s, per
// frame pair (paper §V-A: FAST corners, Lucas-Kanade tracking, lateral flow from the flow
// vectors, divergence by eq. size_divergence).
//
// Per frame:
//  1. checks: a malformed frame (no pixels, a size out of bounds, implausible intrinsics) and
//     one not stamped after the previous frame are refused (bad image, bad timing), counted and
//     not used: the pipeline stays as it was. A black or saturated frame is invalid (bad image);
//     one without contrast is invalid (low texture); a frame interval longer than
//     image.max_frame_interval_s is invalid (bad timing). Each of these starts the tracking
//     afresh from the next good frame;
//  2. the frame's pyramid is built; the previous frame's corners are tracked into it,
//     forward and backward (feature_tracker.h), starting from where the IMU rotation and the
//     previous flow predict them;
//  3. the inliers are derotated into one reference orientation (flow_geometry.h): the level
//     frame at the previous frame's heading by default. Without the rotation (the IMU does not
//     cover the interval) the frame is invalid (no rotation), unless
//     derotation.require_rotation is off;
//  4. theta_z by size divergence (size_divergence.h), then the lateral flow per corner less its
//     divergence part, median or mean (flow_geometry.h): theta_y from image x, theta_x from
//     image y (camera.h);
//  5. inliers are carried over as the next frame's corners; FAST tops them up on the new frame
//     where they thinned out (corner_detector.h: a grid cell short of its share, or the whole
//     image when fewer than detection.redetect_fraction x target remain).
//
// One result per frame, valid or not, never a made-up number. Process() is noexcept and, after
// the first frame of a size, allocates nothing of its own (OpenCV's FAST and LK keep scratch
// buffers of their own inside each call; tests/unit/vision measures both).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/types.hpp>

#include "flowindi/estimator/flow_status.h"
#include "flowindi/vision/camera.h"
#include "flowindi/vision/corner_detector.h"
#include "flowindi/vision/feature_tracker.h"
#include "flowindi/vision/flow_geometry.h"
#include "flowindi/vision/size_divergence.h"
#include "flowindi/vision/vision_params.h"

namespace flowindi::vision {

using estimator::FlowStatus;

struct FlowFrameResult {
  std::int64_t stamp_ns = 0;  // [ns] of this frame
  FlowStatus status = FlowStatus::kFirstFrame;
  bool valid = false;
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();        // [rad/s] theta_x, theta_y, theta_z
  Eigen::Vector2d derotation_radps = Eigen::Vector2d::Zero();  // [rad/s] removed from x, y
  double dt_s = 0.0;                                           // [s] from the stamps
  double spread_px = 0.0;              // [px] RMS distance of inliers from centroid
  std::uint32_t corners_found = 0;     // [-] corners tracked from the previous frame
  std::uint32_t corners_tracked = 0;   // [-] forward pass succeeded
  std::uint32_t inliers = 0;           // [-] passed the forward-backward check
  std::uint32_t divergence_pairs = 0;  // [-] pairs used for theta_z
  std::uint32_t fast_count = 0;        // [-] raw FAST corners, if detection ran
  std::uint32_t fast_threshold = 0;    // [grey level] threshold for the next detection
  bool detected = false;               // FAST ran on this frame
  bool derotated = false;              // the rotation between the frames was removed
  bool levelled = false;               // expressed in the level frame
  double image_mean = 0.0;             // [grey level]
  double image_contrast = 0.0;         // [grey level] standard deviation
  // The frame was not used, the pipeline is as it was: malformed (status kBadImage) or not
  // stamped after the previous frame (kBadTiming).
  bool refused = false;
};

class VisionPipeline {
 public:
  // Validates params (throws std::invalid_argument).
  explicit VisionPipeline(const VisionParams& params);

  // Sizes every buffer for frames of this size (allocates). Process() calls it when the size
  // changes; call it up front to keep even the first frame free of allocation.
  void Reserve(int width, int height);

  // One frame: Measure() then PrepareNextFrame().
  const FlowFrameResult& Process(const GrayImageView& image, std::int64_t stamp_ns,
                                 const CameraIntrinsics& intrinsics,
                                 const FrameMotion& motion) noexcept;

  // The same in two halves, for a caller with a deadline: Measure() gives the frame's flow;
  // PrepareNextFrame(), once the flow is sent, carries the inliers over and tops the corners
  // up with FAST for the next frame (the costly part on the frames that need it). The image
  // may be released after Measure(). Measure() prepares the previous frame first if the
  // caller did not; until then, result() lacks only that detection (detected, fast_count,
  // fast_threshold).
  const FlowFrameResult& Measure(const GrayImageView& image, std::int64_t stamp_ns,
                                 const CameraIntrinsics& intrinsics,
                                 const FrameMotion& motion) noexcept;
  void PrepareNextFrame() noexcept;

  // Forgets the previous frame and the corners: the next frame starts a new sequence.
  void Restart() noexcept;

  const FlowFrameResult& result() const noexcept { return result_; }
  const VisionParams& params() const noexcept { return params_; }
  // Failures inside OpenCV (should be none; counted, the frame reported as a bad image).
  std::uint64_t internal_errors() const noexcept { return internal_errors_; }
  // Frames refused (FlowFrameResult::refused): malformed, and stamped at or before the previous.
  std::uint64_t malformed_frames() const noexcept { return malformed_frames_; }
  std::uint64_t out_of_order_frames() const noexcept { return out_of_order_frames_; }
  // The corners that the next frame will track from (image pixels of the last frame).
  const std::vector<cv::Point2f>& corners() const noexcept { return corners_; }

 private:
  void Finish(FlowStatus status) noexcept;
  void TopUpCorners(const cv::Mat& image) noexcept;
  void MakeKeyframe(const cv::Mat& image) noexcept;
  void PredictPositions(const CameraIntrinsics& k, const FrameMotion& motion) noexcept;
  void ComputeFlow(const CameraIntrinsics& k, const FrameMotion& motion) noexcept;

  VisionParams params_;
  CornerDetector detector_;
  FeatureTracker tracker_;
  FlowGeometry geometry_;
  SizeDivergence divergence_;
  FlowFrameResult result_;

  int width_ = 0, height_ = 0;
  bool sequence_ = false;            // the tracker holds a previous frame of this sequence
  bool carry_over_pending_ = false;  // Measure() left step 6 to PrepareNextFrame()
  std::int64_t previous_stamp_ns_ = 0;
  std::uint64_t frame_index_ = 0;
  std::uint64_t internal_errors_ = 0;
  std::uint64_t malformed_frames_ = 0;
  std::uint64_t out_of_order_frames_ = 0;
  bool last_valid_ = false;
  Eigen::Vector3d last_flow_radps_ = Eigen::Vector3d::Zero();

  std::vector<cv::Point2f> corners_;  // in the previous frame
  std::vector<cv::Point2f> anchors_;     // the same corners in their keyframes
  std::vector<std::uint8_t> keyframes_;  // tracker_'s keyframe id of each corner
  std::uint32_t frames_since_keyframe_ = 0;
  std::vector<cv::Point2f> tracked_;  // the same corners in the current frame
  std::vector<std::uint8_t> inlier_;
  std::vector<Eigen::Vector2d> previous_n_;  // inliers, normalised and derotated
  std::vector<Eigen::Vector2d> current_n_;
  std::vector<cv::Point2f> current_px_;  // inliers, image pixels of the current frame
  std::vector<double> flow_x_, flow_y_;  // per-inlier lateral flow [rad/s]
};

}  // namespace flowindi::vision
