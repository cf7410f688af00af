// Parameters of the vision core. Field names follow VisionConfig
// (idl/flowindi/config/vision.proto), so a validation message names the field of the file:
// "tracking.window_px must be odd and in [5, 41], got 4". Defaults are Paparazzi's
// cv_opticflow figures (DESIGN.md §10) where it has one.
#pragma once

#include <cstdint>

namespace flowindi::vision {

enum class FlowStatistic : std::uint8_t { kMedian = 0, kMean = 1 };
// How the pairs of the size divergence's mean are weighted (size_divergence.h).
enum class PairWeighting : std::uint8_t {
  kUniform = 0,        // the paper's plain mean over pairs
  kLengthSquared = 1,  // each pair by its squared length in the earlier frame
};
// How theta_z is taken from the tracked corners (size_divergence.h).
enum class DivergenceFit : std::uint8_t {
  kPairs = 0,              // the paper's mean (or median) over pairs of corners
  kRobustSimilarity = 1,   // least-squares scale of the corners' displacements, Huber-weighted
  kRobustAffine = 2,       // the same with an affine map: room for the slope correction
};
enum class RotationSource : std::uint8_t { kGyro = 0, kAttitude = 1 };
// The orientation the flow is expressed in after derotation.
enum class DerotationFrame : std::uint8_t {
  kLevel = 0,           // gravity-aligned at the previous frame's heading (needs the attitude)
  kPreviousCamera = 1,  // the previous frame's camera (rotation between frames only)
};

struct VisionParams {
  struct Detection {
    std::uint32_t target_corners = 25;      // [-] corners to hold
    std::uint32_t fast_threshold = 20;      // [grey level] initial FAST threshold
    std::uint32_t fast_threshold_min = 5;   // [grey level] adaptive range
    std::uint32_t fast_threshold_max = 60;  // [grey level]
    std::uint32_t fast_threshold_step = 2;  // [grey level] adaptation per detection
    double min_distance_px = 10.0;          // [px] between accepted corners
    std::uint32_t border_px = 10;           // [px] no corners this close to the edge
    double redetect_fraction = 0.7;         // top up (a cell, or all) below this x its share
    // [-] cells per image side, each kept at its share of the target (corner_detector.h);
    // 0: about four corners a cell (3 for 25 corners, 5 for 100); 1: the whole image only.
    std::uint32_t grid_cells = 0;
    bool operator==(const Detection&) const = default;
  } detection;
  struct Tracking {
    std::uint32_t window_px = 11;                // [px] Lucas-Kanade window side (odd)
    // [-] levels above the full image. Paparazzi uses 2; with each track started where the IMU
    // rotation and the last flow predict it, one is enough at 3.4 px a frame (1 m/s at 1 m)
    // and takes a third off the tracking.
    std::uint32_t pyramid_levels = 1;
    std::uint32_t max_iterations = 10;           // [-] per level
    double epsilon_px = 0.03;                    // [px] stop when the update is smaller
    double min_eigenvalue = 1e-4;                // [-] OpenCV's minEigThreshold (per window pixel)
    double max_forward_backward_error_px = 0.5;  // [px] forward-backward consistency
    bool predict_motion = true;                  // start LK from the IMU rotation + previous flow
    // Keyframes (feature_tracker.h): every keyframe_interval-th frame (or sooner, when the
    // corners thin out below detection.redetect_fraction) becomes a keyframe; the corners are
    // topped up there and tracked from the keyframe they were found or last anchored in. When
    // more than max_keyframes are held, the oldest one's corners are anchored anew in the
    // newest. 1 and 1: every frame a keyframe, tracking frame to frame. The default tops up
    // every frame and tracks each corner from a keyframe up to 4 frames old: the grass bias
    // of issue 20 falls from 1.45 % to 0.8 % (longer intervals take it lower, but top up less
    // often and the 25-corner divergence grows noisier).
    std::uint32_t keyframe_interval = 1;  // [frames]
    std::uint32_t max_keyframes = 4;      // [-]
    // [-] a corner is anchored anew once the scale change since its keyframe, from the last
    // divergence, would exceed this: in a steep descent the keyframe's window no longer
    // matches the frame (-0.3 1/s: 0.33 % a frame), and the divergence grows noisier.
    double keyframe_max_scale_change = 0.005;
    bool operator==(const Tracking&) const = default;
  } tracking;
  struct Flow {
    FlowStatistic lateral_statistic = FlowStatistic::kMedian;
    std::uint32_t min_inliers = 8;  // [-] fewer tracked corners: invalid (tracking lost)
    bool operator==(const Flow&) const = default;
  } flow;
  struct Derotation {
    bool enabled = true;
    RotationSource source = RotationSource::kGyro;  // of the rotation between the frames
    DerotationFrame frame = DerotationFrame::kLevel;
    double max_extrapolation_s = 0.02;  // [s] IMU may end this long before a frame
    // A frame whose rotation is unknown is invalid (no rotation) rather than underotated.
    bool require_rotation = true;
    bool operator==(const Derotation&) const = default;
  } derotation;
  struct Divergence {
    std::uint32_t max_pairs = 0;         // [-] 0: all pairs; else a deterministic sample
    double min_pair_distance_px = 20.0;  // [px] closer pairs are too noisy to use
    FlowStatistic statistic = FlowStatistic::kMean;  // eq. size_divergence uses the mean
    // Of the mean (the median is unweighted). A corner's position error e changes a pair's
    // ratio by about e / kappa: weighting by kappa^2 is the least-squares scale of the
    // corners' displacements, which short pairs no longer swamp.
    PairWeighting weighting = PairWeighting::kLengthSquared;
    // kRobustSimilarity (the default): one corner tracked wrong no longer moves the whole
    // frame's divergence, and it costs O(corners), not O(corners^2). kPairs for the paper's
    // estimator; kRobustAffine (or kPairs) for slope_compensation.
    DivergenceFit fit = DivergenceFit::kRobustSimilarity;
    double robust_threshold = 2.0;  // [-] Huber's threshold, times the median residual
    std::uint32_t min_pairs = 10;                    // [-] fewer: invalid (divergence)
    std::uint64_t sample_seed = 1;                   // [-] seed of the pair sample
    // [-] in [0, 1]: 0 the paper's size divergence; 1 corrected for a sloped surface under
    // lateral motion (size_divergence.h). Needs fit kRobustAffine, or kPairs with the mean.
    double slope_compensation = 0.0;
    // [rad/s] lateral flow from which the correction is whole; proportionally less below,
    // where the direction of motion is uncertain and the slope term small.
    double slope_full_flow_radps = 0.3;
    bool operator==(const Divergence&) const = default;
  } divergence;
  struct Image {
    double black_level = 10.0;           // [grey level] mean below: black frame
    double saturated_level = 245.0;      // [grey level] mean above: saturated frame
    double min_contrast = 4.0;           // [grey level] standard deviation below: no texture
    double max_frame_interval_s = 0.25;  // [s] longer gaps restart the tracking
    bool operator==(const Image&) const = default;
  } image;

  // Largest frame the core is sized for (Image.idl's bound); buffers are allocated for it on
  // the first frame of each size, never per frame.
  static constexpr int kMaxWidth = 640;
  static constexpr int kMaxHeight = 480;
  static constexpr std::uint32_t kMaxCorners = 500;
  static constexpr std::uint32_t kMaxKeyframes = 8;

  // Throws std::invalid_argument naming the field and the accepted range.
  void Validate() const;
  bool operator==(const VisionParams&) const = default;
};

}  // namespace flowindi::vision
