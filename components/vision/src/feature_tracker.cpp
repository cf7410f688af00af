#include "flowindi/vision/feature_tracker.h"

#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/video/tracking.hpp>

namespace flowindi::vision {

FeatureTracker::FeatureTracker(const VisionParams::Tracking& params)
    : params_(params),
      window_(static_cast<int>(params.window_px), static_cast<int>(params.window_px)),
      pyramids_(params.max_keyframes + 2),
      held_(params.max_keyframes + 2, 0),
      frame_of_(params.max_keyframes + 2, 0) {
  lk_ = cv::SparsePyrLKOpticalFlow::create(
      window_, static_cast<int>(params.pyramid_levels),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                       static_cast<int>(params.max_iterations), params.epsilon_px),
      cv::OPTFLOW_USE_INITIAL_FLOW, params.min_eigenvalue);
  // The way back starts where the corner was: a good track needs no pyramid to return, and one
  // that does not return is rejected either way.
  lk_back_ = cv::SparsePyrLKOpticalFlow::create(
      window_, 0,
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                       static_cast<int>(params.max_iterations), params.epsilon_px),
      cv::OPTFLOW_USE_INITIAL_FLOW, params.min_eigenvalue);
  for (auto* v : {&group_from_, &group_to_, &back_}) v->reserve(VisionParams::kMaxCorners);
  group_index_.reserve(VisionParams::kMaxCorners);
  group_inlier_.reserve(VisionParams::kMaxCorners);
  status_forward_.reserve(VisionParams::kMaxCorners);
  status_backward_.reserve(VisionParams::kMaxCorners);
}

FeatureTracker::~FeatureTracker() = default;

void FeatureTracker::Reserve(int width, int height) {
  // Building a pyramid once sizes every level and its derivative; later builds of frames of
  // the same size reuse them.
  const cv::Mat blank(height, width, CV_8UC1, cv::Scalar(0));
  for (auto& pyramid : pyramids_) {
    cv::buildOpticalFlowPyramid(blank, pyramid, window_, static_cast<int>(params_.pyramid_levels),
                                true, cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
  }
  Restart();
}

void FeatureTracker::Restart() noexcept {
  have_current_ = false;
  have_previous_ = false;
  std::fill(held_.begin(), held_.end(), 0);
}

bool FeatureTracker::AddFrame(const cv::Mat& image) noexcept {
  // A buffer that is neither the current frame (about to become the previous one) nor held.
  std::size_t next = 0;
  while (next < pyramids_.size() && ((have_current_ && next == current_) || held_[next] != 0)) {
    ++next;
  }
  if (next == pyramids_.size()) return false;  // cannot happen: at most max_keyframes held
  try {
    // Never reuse the input as level 0: it may be memory we only borrow.
    cv::buildOpticalFlowPyramid(image, pyramids_[next], window_,
                                static_cast<int>(params_.pyramid_levels), true,
                                cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
  } catch (...) {
    Restart();
    return false;
  }
  have_previous_ = have_current_;
  previous_ = current_;
  have_current_ = true;
  current_ = next;
  frame_of_[current_] = ++frames_;
  current_image_ = pyramids_[current_][0];
  return true;
}

std::uint8_t FeatureTracker::HoldCurrent() noexcept {
  held_[current_] = 1;
  return static_cast<std::uint8_t>(current_);
}

void FeatureTracker::ReleaseUnused(const std::vector<std::uint8_t>& keyframes) noexcept {
  std::uint8_t used[VisionParams::kMaxKeyframes + 2] = {};
  for (std::uint8_t id : keyframes) {
    if (id < held_.size()) used[id] = 1;
  }
  for (std::size_t id = 0; id < held_.size(); ++id) held_[id] = held_[id] != 0 && used[id] != 0;
}

int FeatureTracker::KeyframeToRelease() const noexcept {
  std::size_t count = 0;
  int oldest = -1;
  for (std::size_t id = 0; id < held_.size(); ++id) {
    if (held_[id] == 0) continue;
    ++count;
    if (id != current_ && (oldest < 0 || frame_of_[id] < frame_of_[static_cast<std::size_t>(oldest)])) {
      oldest = static_cast<int>(id);
    }
  }
  return count > params_.max_keyframes ? oldest : -1;
}

FeatureTracker::Result FeatureTracker::TrackGroup(std::size_t source,
                                                  const std::vector<cv::Point2f>& from,
                                                  std::vector<cv::Point2f>* to,
                                                  std::vector<std::uint8_t>* inlier) noexcept {
  Result result;
  const std::size_t n = from.size();
  inlier->assign(n, 0);
  if (n == 0) return result;
  const std::vector<cv::Mat>& previous = pyramids_[source];
  const std::vector<cv::Mat>& current = pyramids_[current_];
  try {
    lk_->calc(previous, current, from, *to, status_forward_, cv::noArray());
    back_.assign(from.begin(), from.end());
    lk_back_->calc(current, previous, *to, back_, status_backward_, cv::noArray());
  } catch (...) {
    result.ok = false;
    return result;
  }
  const double max_error2 =
      params_.max_forward_backward_error_px * params_.max_forward_backward_error_px;
  const float width = static_cast<float>(current_image_.cols);
  const float height = static_cast<float>(current_image_.rows);
  for (std::size_t i = 0; i < n; ++i) {
    if (status_forward_[i] == 0) continue;
    const cv::Point2f& p = (*to)[i];
    if (!(p.x >= 0.0f && p.y >= 0.0f && p.x <= width - 1.0f && p.y <= height - 1.0f)) continue;
    ++result.tracked;
    if (status_backward_[i] == 0) continue;
    const double dx = static_cast<double>(back_[i].x - from[i].x);
    const double dy = static_cast<double>(back_[i].y - from[i].y);
    if (dx * dx + dy * dy > max_error2) continue;
    (*inlier)[i] = 1;
    ++result.inliers;
  }
  return result;
}

FeatureTracker::Result FeatureTracker::Track(const std::vector<cv::Point2f>& from,
                                             std::vector<cv::Point2f>* to,
                                             std::vector<std::uint8_t>* inlier) noexcept {
  if (!have_previous_) {
    inlier->assign(from.size(), 0);
    return Result();
  }
  return TrackGroup(previous_, from, to, inlier);
}

FeatureTracker::Result FeatureTracker::Track(const std::vector<cv::Point2f>& anchors,
                                             const std::vector<std::uint8_t>& keyframes,
                                             std::vector<cv::Point2f>* to,
                                             std::vector<std::uint8_t>* inlier) noexcept {
  Result result;
  const std::size_t n = anchors.size();
  inlier->assign(n, 0);
  if (!have_current_) return result;
  // One forward and one backward pass per keyframe, over its corners alone.
  for (std::size_t id = 0; id < pyramids_.size(); ++id) {
    if (held_[id] == 0 || id == current_) continue;
    group_index_.clear();
    group_from_.clear();
    group_to_.clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (keyframes[i] != id) continue;
      group_index_.push_back(static_cast<std::uint32_t>(i));
      group_from_.push_back(anchors[i]);
      group_to_.push_back((*to)[i]);
    }
    if (group_index_.empty()) continue;
    const Result group = TrackGroup(id, group_from_, &group_to_, &group_inlier_);
    result.tracked += group.tracked;
    result.inliers += group.inliers;
    result.ok = result.ok && group.ok;
    for (std::size_t k = 0; k < group_index_.size(); ++k) {
      (*to)[group_index_[k]] = group_to_[k];
      (*inlier)[group_index_[k]] = group_inlier_[k];
    }
  }
  return result;
}

}  // namespace flowindi::vision
