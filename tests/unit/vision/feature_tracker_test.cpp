// Pyramidal Lucas-Kanade with the forward-backward check, on exact sub-pixel motions.
#include "flowindi/vision/feature_tracker.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "flowindi/vision/corner_detector.h"
#include "test_images.h"

namespace flowindi::vision {
namespace {

struct Tracked {
  std::vector<cv::Point2f> from, to;
  std::vector<std::uint8_t> inlier;
  FeatureTracker::Result result;
};

Tracked TrackBetween(const cv::Mat& a, const cv::Mat& b, std::uint32_t corners = 50) {
  VisionParams params;
  params.detection.target_corners = corners;
  CornerDetector detector(params.detection);
  FeatureTracker tracker(params.tracking);
  detector.Reserve(a.cols, a.rows);
  tracker.Reserve(a.cols, a.rows);
  Tracked t;
  t.from.reserve(VisionParams::kMaxCorners);
  t.to.reserve(VisionParams::kMaxCorners);
  t.inlier.reserve(VisionParams::kMaxCorners);
  detector.Detect(a, &t.from);
  EXPECT_TRUE(tracker.AddFrame(a));
  EXPECT_TRUE(tracker.AddFrame(b));
  t.to = t.from;
  t.result = tracker.Track(t.from, &t.to, &t.inlier);
  return t;
}

TEST(FeatureTracker, TracksASubPixelShiftToAFewHundredthsOfAPixel) {
  // GIVEN a frame and the same scene shifted by (2.3, -1.6) px (90 fps at ~0.7 rad/s)
  const testing::RectangleScene scene(240, 240, 150, 11);
  const cv::Mat a = scene.Render(0.0, 0.0);
  const cv::Mat b = scene.Render(2.3, -1.6);
  const Tracked t = TrackBetween(a, b);
  // THEN nearly every corner is an inlier and moved by the shift
  EXPECT_GE(t.result.inliers, 45u);
  std::vector<double> errors;
  for (std::size_t i = 0; i < t.from.size(); ++i) {
    if (!t.inlier[i]) continue;
    errors.push_back(cv::norm(t.to[i] - t.from[i] - cv::Point2f(2.3f, -1.6f)));
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.03);
  EXPECT_LT(errors.back(), 0.5);
}

TEST(FeatureTracker, TracksAnExpansionAcrossPyramidLevels) {
  // GIVEN a 2 % expansion about the centre (theta_z = -1.8 rad/s at 90 fps): up to 2.4 px at
  // the image's edge, on top of a 3 px shift
  const testing::RectangleScene scene(240, 240, 150, 12);
  const cv::Mat a = scene.Render(0.0, 0.0);
  const cv::Mat b = scene.Render(3.0, 0.0, 1.02, 119.5, 119.5);
  const Tracked t = TrackBetween(a, b);
  EXPECT_GE(t.result.inliers, 40u);
  for (std::size_t i = 0; i < t.from.size(); ++i) {
    if (!t.inlier[i]) continue;
    const cv::Point2f expected =
        cv::Point2f(122.5f, 119.5f) + 1.02f * (t.from[i] - cv::Point2f(119.5f, 119.5f));
    EXPECT_LT(cv::norm(t.to[i] - expected), 0.1) << i;
  }
}

TEST(FeatureTracker, ForwardBackwardCheckRejectsAnUnrelatedFrame) {
  // GIVEN a second frame showing a different scene
  const cv::Mat a = testing::RectanglesTexture(240, 240, 150, 13);
  const cv::Mat b = testing::RectanglesTexture(240, 240, 150, 14);
  const Tracked t = TrackBetween(a, b);
  // THEN LK "converges" for many corners, but few survive the round trip
  EXPECT_LT(t.result.inliers, 10u);
  EXPECT_GT(t.result.tracked, t.result.inliers);
}

TEST(FeatureTracker, TracksEachCornerFromItsKeyframe) {
  // GIVEN a scene drifting by (0.7, -0.4) px a frame (0.2 rad/s at 90 fps), two halves of its
  // corners anchored in frames 0 and 3, each held as a keyframe
  const testing::RectangleScene scene(240, 240, 150, 16);
  VisionParams params;
  params.detection.target_corners = 40;
  params.tracking.max_keyframes = 2;
  CornerDetector detector(params.detection);
  FeatureTracker tracker(params.tracking);
  detector.Reserve(240, 240);
  tracker.Reserve(240, 240);
  const cv::Point2f step(0.7f, -0.4f);
  std::vector<cv::Point2f> anchors, to;
  std::vector<std::uint8_t> keyframes, inlier;
  for (auto* v : {&anchors, &to}) v->reserve(VisionParams::kMaxCorners);
  keyframes.reserve(VisionParams::kMaxCorners);
  inlier.reserve(VisionParams::kMaxCorners);
  ASSERT_TRUE(tracker.AddFrame(scene.Render(0.0, 0.0)));
  detector.Detect(tracker.current_image(), &anchors);
  const std::size_t first_half = anchors.size() / 2;
  anchors.resize(first_half);
  keyframes.assign(first_half, tracker.HoldCurrent());
  for (int k = 1; k <= 3; ++k) ASSERT_TRUE(tracker.AddFrame(scene.Render(0.7 * k, -0.4 * k)));
  for (std::size_t i = 0; i < first_half; ++i) anchors[i] += 3.0f * step;  // where they are now
  std::vector<cv::Point2f> in_frame_3 = anchors;
  detector.Detect(tracker.current_image(), &in_frame_3);  // new corners, away from the others
  for (std::size_t i = 0; i < first_half; ++i) anchors[i] -= 3.0f * step;  // back to frame 0
  anchors.insert(anchors.end(), in_frame_3.begin() + static_cast<std::ptrdiff_t>(first_half),
                 in_frame_3.end());
  keyframes.resize(anchors.size(), tracker.HoldCurrent());
  ASSERT_GT(anchors.size(), first_half + 10);
  EXPECT_EQ(tracker.KeyframeToRelease(), -1);  // two held, two allowed
  // WHEN frames 4 to 9 arrive (the pool never runs out) and the corners are tracked from their
  // keyframes into each
  for (int k = 4; k <= 9; ++k) {
    ASSERT_TRUE(tracker.AddFrame(scene.Render(0.7 * k, -0.4 * k)));
    to.clear();
    for (std::size_t i = 0; i < anchors.size(); ++i) {
      const float frames = static_cast<float>(k - (i < first_half ? 0 : 3));
      to.push_back(anchors[i] + frames * step + cv::Point2f(0.3f, 0.3f));  // a rough guess
    }
    const FeatureTracker::Result r = tracker.Track(anchors, keyframes, &to, &inlier);
    // THEN nearly all are inliers, each where its keyframe's position and the drift put it
    EXPECT_GE(r.inliers, anchors.size() - 3) << k;
    std::vector<double> errors;
    for (std::size_t i = 0; i < anchors.size(); ++i) {
      if (!inlier[i]) continue;
      const float frames = static_cast<float>(k - (i < first_half ? 0 : 3));
      errors.push_back(cv::norm(to[i] - anchors[i] - frames * step));
    }
    std::sort(errors.begin(), errors.end());
    EXPECT_LT(errors[errors.size() / 2], 0.03) << k;
  }
  // WHEN only the newer keyframe's corners are kept THEN the older keyframe is released, and
  // its corners (were any left) would be no inliers
  std::vector<std::uint8_t> newer(keyframes.begin() + static_cast<std::ptrdiff_t>(first_half),
                                  keyframes.end());
  tracker.ReleaseUnused(newer);
  to.assign(anchors.begin(), anchors.end());
  const FeatureTracker::Result r = tracker.Track(anchors, keyframes, &to, &inlier);
  EXPECT_LE(r.inliers, anchors.size() - first_half);
  for (std::size_t i = 0; i < first_half; ++i) EXPECT_EQ(inlier[i], 0) << i;
}

TEST(FeatureTracker, NothingToTrackWithoutAPreviousFrame) {
  const cv::Mat a = testing::RectanglesTexture(240, 240, 150, 15);
  FeatureTracker tracker{VisionParams::Tracking()};
  tracker.Reserve(240, 240);
  ASSERT_TRUE(tracker.AddFrame(a));
  EXPECT_FALSE(tracker.has_previous());
  std::vector<cv::Point2f> from{{100.0f, 100.0f}}, to = from;
  std::vector<std::uint8_t> inlier;
  inlier.reserve(VisionParams::kMaxCorners);
  EXPECT_EQ(tracker.Track(from, &to, &inlier).inliers, 0u);
  ASSERT_TRUE(tracker.AddFrame(a));
  EXPECT_TRUE(tracker.has_previous());
  tracker.Restart();
  EXPECT_FALSE(tracker.has_previous());
}

}  // namespace
}  // namespace flowindi::vision
