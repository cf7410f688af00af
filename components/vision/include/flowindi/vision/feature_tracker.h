// Pyramidal Lucas-Kanade tracking (OpenCV; Bouguet 2000) with a forward-backward consistency
// check (Kalal et al. 2010): a corner is an inlier only if tracking it back from the new frame
// lands within max_forward_backward_error_px of where it started. The way back runs on the
// full-resolution level alone, from where the corner started: a third of the forward pass's
// work with two pyramid levels, and the same verdict on a good track (a track that needs the
// pyramid to come back is off by more than the check allows).
//
// Each frame's pyramid (with its Scharr derivatives) is built once, when the frame arrives, into
// buffers that are reused: it serves as the target of the forward pass, the source of the
// backward pass, and the source of later frames' forward passes while it is held as a keyframe.
//
// Keyframes (issue 20): a corner may be tracked from the frame where it was anchored rather than
// from the previous frame. Lucas-Kanade's sub-pixel error depends on where the corner falls
// between pixels; tracked frame to frame, that error enters every frame's displacement anew and
// its mean shows as a bias of the flow (about 1.5 % over grass at 0.7 px a frame) and, corners
// at mixed offsets, as an oscillation of the divergence. Tracked from one keyframe, the
// positions carry that error but the displacements between frames telescope: their sum over
// the keyframe's life is off by one position error, not by one per frame. Up to max_keyframes
// frames are held at a time.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "flowindi/vision/vision_params.h"

namespace cv {
class SparsePyrLKOpticalFlow;
}  // namespace cv

namespace flowindi::vision {

class FeatureTracker {
 public:
  explicit FeatureTracker(const VisionParams::Tracking& params);
  ~FeatureTracker();

  // Sizes the buffers for frames of this size (allocates; not per frame).
  void Reserve(int width, int height);

  // Builds the pyramid of a new frame (copied: the frame may be a loaned DDS sample). The
  // previous "current" pyramid becomes the previous one. False if OpenCV failed.
  bool AddFrame(const cv::Mat& image) noexcept;
  // Forgets the previous frame (the next AddFrame starts a new sequence).
  void Restart() noexcept;
  bool has_previous() const noexcept { return have_previous_; }

  struct Result {
    std::uint32_t tracked = 0;  // forward pass succeeded
    std::uint32_t inliers = 0;  // and passed the forward-backward check
    bool ok = true;             // false if OpenCV failed
  };

  // Tracks `from` (previous frame) into the current frame. `to` holds initial guesses on
  // input (same size as `from`) and the tracked positions on output; inlier[i] says which to
  // use. All three vectors must have capacity for VisionParams::kMaxCorners.
  Result Track(const std::vector<cv::Point2f>& from, std::vector<cv::Point2f>* to,
               std::vector<std::uint8_t>* inlier) noexcept;
  // The same with each corner from its own keyframe: anchors[i] is where corner i is in the
  // frame keyframes[i] (an id from HoldCurrent()). A corner whose keyframe is not held is
  // no inlier.
  Result Track(const std::vector<cv::Point2f>& anchors, const std::vector<std::uint8_t>& keyframes,
               std::vector<cv::Point2f>* to, std::vector<std::uint8_t>* inlier) noexcept;

  // Holds the current frame as a keyframe and gives its id; at most max_keyframes are held
  // (the caller releases one first: ReleaseUnused()).
  std::uint8_t HoldCurrent() noexcept;
  // Releases the held keyframes that no entry of `keyframes` names.
  void ReleaseUnused(const std::vector<std::uint8_t>& keyframes) noexcept;
  // Frames added since keyframe `id` was the current frame (0: it is the current frame).
  std::uint64_t Age(std::uint8_t id) const noexcept { return frames_ - frame_of_[id]; }
  // While more than max_keyframes are held: the oldest held one other than the current frame
  // (its corners are to be anchored anew, then it is released); else -1.
  int KeyframeToRelease() const noexcept;

  // The level-0 image of the current frame, without the pyramid border.
  const cv::Mat& current_image() const noexcept { return current_image_; }

 private:
  VisionParams::Tracking params_;
  cv::Size window_;
  cv::Ptr<cv::SparsePyrLKOpticalFlow> lk_;
  cv::Ptr<cv::SparsePyrLKOpticalFlow> lk_back_;  // full resolution only
  Result TrackGroup(std::size_t source, const std::vector<cv::Point2f>& from,
                    std::vector<cv::Point2f>* to, std::vector<std::uint8_t>* inlier) noexcept;

  // The current frame, the previous one and max_keyframes held keyframes.
  std::vector<std::vector<cv::Mat>> pyramids_;
  std::vector<std::uint8_t> held_;       // per pyramid: a keyframe
  std::vector<std::uint64_t> frame_of_;  // per pyramid: the frame number it holds
  std::uint64_t frames_ = 0;             // frames added
  std::size_t current_ = 0;
  std::size_t previous_ = 0;
  bool have_current_ = false;
  bool have_previous_ = false;
  cv::Mat current_image_;
  // Scratch of the keyframe groups.
  std::vector<std::uint32_t> group_index_;
  std::vector<cv::Point2f> group_from_, group_to_;
  std::vector<std::uint8_t> group_inlier_;
  std::vector<cv::Point2f> back_;
  std::vector<std::uint8_t> status_forward_;
  std::vector<std::uint8_t> status_backward_;
};

}  // namespace flowindi::vision
