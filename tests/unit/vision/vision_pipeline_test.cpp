// The vision pipeline on image fixtures: the conversion to rad/s with the intrinsics and the
// frame interval from the stamps, signs, invalid frames of every kind, and the allocations of
// the per-frame path. (Rendered sequences with known truth: rendered_sequences_test.cpp.)
#include "flowindi/vision/vision_pipeline.h"

#include <cstdio>
#include <memory>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core/utility.hpp>

#include "heap_counter.h"
#include "pipeline_inputs.h"
#include "test_images.h"

namespace flowindi::vision {
namespace {

using testing::Intrinsics;
using testing::kFrameNs;
using testing::kSide;
using testing::Still;
using testing::View;

class Sequence {
 public:
  explicit Sequence(const VisionParams& params = VisionParams()) : pipeline_(params) {}
  const FlowFrameResult& Feed(const cv::Mat& image, std::int64_t stamp_ns,
                              const FrameMotion& motion = Still()) {
    return pipeline_.Process(View(image), stamp_ns, Intrinsics(), motion);
  }
  VisionPipeline& pipeline() { return pipeline_; }

 private:
  VisionPipeline pipeline_;
};

TEST(VisionPipeline, ConvertsAnImageShiftToRadiansPerSecondWithTheStampInterval) {
  // GIVEN a scene moving by (+1.5, -0.9) px per frame at a true interval of 1/90 s, then at
  // 1/45 s (a dropped frame)
  const testing::RectangleScene scene(kSide, kSide, 150, 21);
  Sequence sequence;
  std::int64_t stamp = 5'000'000'000;
  int k = 0;
  const FlowFrameResult* r = &sequence.Feed(scene.Render(0.0, 0.0), stamp);
  EXPECT_EQ(r->status, FlowStatus::kFirstFrame);
  EXPECT_FALSE(r->valid);
  for (int frame = 1; frame <= 20; ++frame) {
    const int step = frame == 10 ? 2 : 1;
    k += step;
    stamp += step * kFrameNs;
    r = &sequence.Feed(scene.Render(1.5 * k, -0.9 * k), stamp);
    ASSERT_TRUE(r->valid) << frame << " " << estimator::FlowStatusName(r->status);
    // THEN theta_y = du/dt / fx and theta_x = dv/dt / fy with dt from the stamps
    const double dt = step * kFrameNs * 1e-9;
    EXPECT_NEAR(r->dt_s, dt, 1e-12);
    EXPECT_NEAR(r->flow_radps(1), 1.5 * step / dt / 307.0, 0.01) << frame;
    EXPECT_NEAR(r->flow_radps(0), -0.9 * step / dt / 307.0, 0.01) << frame;
    EXPECT_NEAR(r->flow_radps(2), 0.0, 0.02) << frame;
    EXPECT_GE(r->inliers, 15u);
  }
}

TEST(VisionPipeline, MeasureThenPrepareGivesWhatProcessGives) {
  // GIVEN three pipelines on the same frames: one calls Process(); one Measure(), then
  // PrepareNextFrame() with the frame already overwritten (a released DDS loan); one only
  // Measure(). The scene drifts out of view, so corners leave and FAST tops them up.
  const testing::RectangleScene scene(kSide, kSide, 150, 22);
  VisionPipeline whole{VisionParams()}, halves{VisionParams()}, measure_only{VisionParams()};
  int detections = 0;
  for (int frame = 0; frame < 60; ++frame) {
    const std::int64_t stamp = 5'000'000'000 + frame * kFrameNs;
    const cv::Mat image = scene.Render(2.5 * frame, 1.5 * frame);
    const FlowFrameResult a = whole.Process(View(image), stamp, Intrinsics(), Still());
    cv::Mat borrowed = image.clone();
    const FlowFrameResult b = halves.Measure(View(borrowed), stamp, Intrinsics(), Still());
    borrowed.setTo(0);
    halves.PrepareNextFrame();
    const FlowFrameResult c = measure_only.Measure(View(image), stamp, Intrinsics(), Still());
    // THEN the flow of every frame is the same, and so are the corners the next frame tracks
    ASSERT_EQ(a.status, b.status) << frame;
    ASSERT_EQ(a.status, c.status) << frame;
    EXPECT_EQ(a.flow_radps, b.flow_radps) << frame;
    EXPECT_EQ(a.flow_radps, c.flow_radps) << frame;
    EXPECT_EQ(a.inliers, b.inliers) << frame;
    EXPECT_EQ(whole.corners(), halves.corners()) << frame;
    // AND the detection shows in the result once the next frame is prepared
    EXPECT_EQ(a.detected, halves.result().detected) << frame;
    detections += a.detected ? 1 : 0;
  }
  EXPECT_GE(detections, 3);
}

TEST(VisionPipeline, TakesFramesOfAnySizeAndRestartsWhenTheSizeChanges) {
  // GIVEN sequences of 320x240 (the Bebop's sensor uncropped), 160x120 and 640x480 frames
  Sequence sequence;
  std::int64_t stamp = 0;
  for (const cv::Size size : {cv::Size(320, 240), cv::Size(160, 120), cv::Size(640, 480)}) {
    const testing::RectangleScene scene(size.width, size.height, 150, 30);
    const CameraIntrinsics k{300.0, 300.0, size.width / 2.0 - 0.5, size.height / 2.0 - 0.5};
    for (int frame = 0; frame < 6; ++frame) {
      const cv::Mat image = scene.Render(1.2 * frame, 0.6 * frame);
      stamp += kFrameNs;
      const FlowFrameResult& r = sequence.pipeline().Process(View(image), stamp, k, Still());
      // THEN the first frame of each size starts afresh and the others measure the motion
      if (frame == 0) {
        EXPECT_EQ(r.status, FlowStatus::kFirstFrame) << size;
        continue;
      }
      ASSERT_TRUE(r.valid) << size << " " << estimator::FlowStatusName(r.status);
      EXPECT_NEAR(r.flow_radps(1), 1.2 / 300.0 / (kFrameNs * 1e-9), 0.01) << size;
      EXPECT_NEAR(r.flow_radps(0), 0.6 / 300.0 / (kFrameNs * 1e-9), 0.01) << size;
    }
  }
}

TEST(VisionPipeline, AnExpandingImageGivesNegativeDivergence) {
  // GIVEN the scene growing by 0.3 % per frame about the principal point (an approach at
  // theta_z = (1 - s) / dt = -0.27 rad/s)
  const testing::RectangleScene scene(kSide, kSide, 150, 22);
  VisionParams params;
  params.detection.target_corners = 60;
  Sequence sequence(params);
  const double s = 1.003;
  double scale = 1.0;
  for (int frame = 0; frame <= 30; ++frame) {
    const FlowFrameResult& r =
        sequence.Feed(scene.Render(0.0, 0.0, scale, 119.5, 119.5), frame * kFrameNs);
    scale *= s;
    if (frame == 0) continue;
    ASSERT_TRUE(r.valid) << frame << " " << estimator::FlowStatusName(r.status);
    EXPECT_NEAR(r.flow_radps(2), -(s - 1.0) / (kFrameNs * 1e-9), 0.03) << frame;
    // and no lateral flow: the divergence part of each corner's motion is taken out
    EXPECT_NEAR(r.flow_radps(0), 0.0, 0.02) << frame;
    EXPECT_NEAR(r.flow_radps(1), 0.0, 0.02) << frame;
  }
}

TEST(VisionPipeline, BlackSaturatedAndTexturelessFramesAreInvalid) {
  Sequence sequence;
  const cv::Mat texture = testing::RectanglesTexture(kSide, kSide, 150, 23);
  const cv::Mat black(kSide, kSide, CV_8UC1, cv::Scalar(2));
  const cv::Mat white(kSide, kSide, CV_8UC1, cv::Scalar(254));
  cv::Mat grey(kSide, kSide, CV_8UC1, cv::Scalar(128));
  cv::Mat noise(kSide, kSide, CV_8UC1);
  cv::RNG(1).fill(noise, cv::RNG::NORMAL, 0.0, 1.5);  // sensor noise only
  cv::Mat noisy_grey = grey + noise;
  cv::Mat ramp(kSide, kSide, CV_8UC1);  // contrast, but not a single corner
  for (int y = 0; y < kSide; ++y) {
    for (int x = 0; x < kSide; ++x) ramp.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x);
  }
  struct Case {
    const char* name;
    const cv::Mat* image;
    FlowStatus expected;
  };
  const Case cases[] = {{"black", &black, FlowStatus::kBadImage},
                        {"saturated", &white, FlowStatus::kBadImage},
                        {"uniform", &grey, FlowStatus::kLowTexture},
                        {"noise only", &noisy_grey, FlowStatus::kLowTexture},
                        {"corner-free ramp", &ramp, FlowStatus::kLowTexture}};
  std::int64_t stamp = 0;
  for (const Case& c : cases) {
    // GIVEN good frames, then several of the bad kind
    sequence.Feed(texture, stamp += kFrameNs);
    ASSERT_TRUE(sequence.Feed(texture, stamp += kFrameNs).valid) << c.name;
    for (int k = 0; k < 3; ++k) {
      const FlowFrameResult& r = sequence.Feed(*c.image, stamp += kFrameNs);
      // THEN every one is invalid with its reason, and says nothing but zeros
      EXPECT_FALSE(r.valid) << c.name;
      if (k > 0 || c.expected != FlowStatus::kLowTexture || c.image != &ramp) {
        EXPECT_EQ(r.status, c.expected)
            << c.name << " frame " << k << " got " << estimator::FlowStatusName(r.status);
      }
      EXPECT_EQ(r.flow_radps, Eigen::Vector3d::Zero()) << c.name;
    }
    // AND the next good frame starts afresh
    EXPECT_EQ(sequence.Feed(texture, stamp += kFrameNs).status,
              c.image == &ramp ? FlowStatus::kLowTexture : FlowStatus::kFirstFrame)
        << c.name;
  }
}

TEST(VisionPipeline, BadTimingAndMalformedFramesAreInvalid) {
  Sequence sequence;
  const cv::Mat texture = testing::RectanglesTexture(kSide, kSide, 150, 24);
  sequence.Feed(texture, 1 * kFrameNs);
  ASSERT_TRUE(sequence.Feed(texture, 2 * kFrameNs).valid);
  // A repeated stamp and a stamp going back are refused, the sequence carries on; a gap beyond
  // image.max_frame_interval_s restarts it.
  EXPECT_EQ(sequence.Feed(texture, 2 * kFrameNs).status, FlowStatus::kBadTiming);
  EXPECT_TRUE(sequence.Feed(texture, 3 * kFrameNs).valid);
  EXPECT_EQ(sequence.Feed(texture, 1 * kFrameNs).status, FlowStatus::kBadTiming);
  EXPECT_TRUE(sequence.pipeline().result().refused);
  EXPECT_TRUE(sequence.Feed(texture, 4 * kFrameNs).valid);
  EXPECT_EQ(sequence.pipeline().out_of_order_frames(), 2u);
  EXPECT_EQ(sequence.Feed(texture, 4 * kFrameNs + 300'000'000).status, FlowStatus::kBadTiming);
  EXPECT_FALSE(sequence.pipeline().result().refused);
  EXPECT_TRUE(sequence.Feed(texture, 5 * kFrameNs + 300'000'000).valid);

  VisionPipeline& p = sequence.pipeline();
  GrayImageView view = View(texture);
  const FrameMotion still = Still();
  GrayImageView null_data = view;
  null_data.data = nullptr;
  GrayImageView short_step = view;
  short_step.step = view.width - 1;
  GrayImageView too_big = view;
  too_big.width = 700;
  CameraIntrinsics nan_focal = Intrinsics();
  nan_focal.fx_px = std::nan("");
  CameraIntrinsics centre_outside = Intrinsics();
  centre_outside.cx_px = 300.0;
  std::int64_t stamp = 10'000'000'000;
  EXPECT_EQ(p.Process(null_data, stamp += kFrameNs, Intrinsics(), still).status,
            FlowStatus::kBadImage);
  EXPECT_EQ(p.Process(short_step, stamp += kFrameNs, Intrinsics(), still).status,
            FlowStatus::kBadImage);
  EXPECT_EQ(p.Process(too_big, stamp += kFrameNs, Intrinsics(), still).status,
            FlowStatus::kBadImage);
  EXPECT_EQ(p.Process(view, stamp += kFrameNs, nan_focal, still).status, FlowStatus::kBadImage);
  EXPECT_EQ(p.Process(view, stamp += kFrameNs, centre_outside, still).status,
            FlowStatus::kBadImage);
  EXPECT_EQ(p.malformed_frames(), 5u);
  EXPECT_EQ(p.internal_errors(), 0u);
}

TEST(VisionPipeline, TooFewTrackedCornersIsTrackingLost) {
  // GIVEN a good frame followed by an unrelated scene (a cut): LK finds no consistent motion
  Sequence sequence;
  sequence.Feed(testing::RectanglesTexture(kSide, kSide, 150, 25), kFrameNs);
  const FlowFrameResult& r =
      sequence.Feed(testing::RectanglesTexture(kSide, kSide, 150, 26), 2 * kFrameNs);
  EXPECT_EQ(r.status, FlowStatus::kTrackingLost);
  EXPECT_LT(r.inliers, VisionParams().flow.min_inliers);
  EXPECT_EQ(r.corners_found, 25u);
}

TEST(VisionPipeline, DerotationRemovesTheFlowOfAPureRotation) {
  // GIVEN a camera rolling at p = 0.6 rad/s and pitching at q = -0.4 rad/s over a static
  // scene (the image moves by about +p fx dt along u and -q fy dt along v, camera.h), and the
  // IMU reporting that rotation
  const cv::Mat texture = testing::RectanglesTexture(kSide, kSide, 150, 27);
  const double dt = kFrameNs * 1e-9;
  const Eigen::Vector3d rates(0.6, -0.4, 0.0);
  FrameMotion motion;
  motion.rotation_known = true;
  motion.previous_from_current =
      Eigen::AngleAxisd(rates.norm() * dt, rates.normalized()).toRotationMatrix();
  for (bool derotate : {true, false}) {
    VisionParams params;
    params.derotation.enabled = derotate;
    Sequence sequence(params);
    Eigen::Matrix3d attitude = Eigen::Matrix3d::Identity();
    for (int frame = 0; frame <= 10; ++frame) {
      const FlowFrameResult& r = sequence.Feed(testing::Rotated(texture, attitude, 307.0, 119.5),
                                               frame * kFrameNs, motion);
      attitude = attitude * motion.previous_from_current;
      if (frame == 0) continue;
      ASSERT_TRUE(r.valid);
      // THEN with derotation no flow is left; without, the flow is the rotation's
      if (derotate) {
        EXPECT_NEAR(r.flow_radps(0), 0.0, 0.02) << frame;
        EXPECT_NEAR(r.flow_radps(1), 0.0, 0.02) << frame;
        EXPECT_NEAR(r.flow_radps(2), 0.0, 0.03) << frame;
        EXPECT_NEAR(r.derotation_radps(0), -rates.y(), 0.05) << frame;
        EXPECT_NEAR(r.derotation_radps(1), rates.x(), 0.05) << frame;
        EXPECT_TRUE(r.derotated);
      } else {
        EXPECT_NEAR(r.flow_radps(0), -rates.y(), 0.05) << frame;
        EXPECT_NEAR(r.flow_radps(1), rates.x(), 0.05) << frame;
        EXPECT_FALSE(r.derotated);
      }
    }
  }
}

TEST(VisionPipeline, WithoutTheRotationAFrameIsInvalidUnlessAllowed) {
  // GIVEN a moving scene and an IMU that does not cover the frames (FrameMotion unknown)
  const testing::RectangleScene scene(kSide, kSide, 150, 29);
  for (bool required : {true, false}) {
    VisionParams params;
    params.derotation.require_rotation = required;
    Sequence sequence(params);
    sequence.Feed(scene.Render(0.0, 0.0), 0, FrameMotion());
    const FlowFrameResult& r = sequence.Feed(scene.Render(1.0, 0.0), kFrameNs, FrameMotion());
    // THEN it is invalid for want of derotation, or, if allowed, used underotated
    if (required) {
      EXPECT_EQ(r.status, FlowStatus::kNoRotation);
      EXPECT_FALSE(r.valid);
      EXPECT_EQ(r.flow_radps, Eigen::Vector3d::Zero());
      // the corners are still tracked, so the next frame with its rotation is valid again
      EXPECT_TRUE(sequence.Feed(scene.Render(2.0, 0.0), 2 * kFrameNs).valid);
    } else {
      EXPECT_TRUE(r.valid);
      EXPECT_FALSE(r.derotated);
      EXPECT_NEAR(r.flow_radps(1), 1.0 / 307.0 / (kFrameNs * 1e-9), 0.01);
    }
  }
}

// OpenCV on the calling thread for the guard's lifetime, as the vision node runs it
// (cv::setNumThreads(0) in vision_main.cpp): then every allocation of a frame, OpenCV's too, is
// made on the thread the heap counter counts, and the counts do not depend on how OpenCV's pool
// happened to split the work.
class OpenCvOnThisThread {
 public:
  OpenCvOnThisThread() : threads_(cv::getNumThreads()) { cv::setNumThreads(0); }
  ~OpenCvOnThisThread() { cv::setNumThreads(threads_); }
  OpenCvOnThisThread(const OpenCvOnThisThread&) = delete;
  OpenCvOnThisThread& operator=(const OpenCvOnThisThread&) = delete;

 private:
  int threads_;
};

TEST(VisionPipeline, TheHeapCounterTellsOurAllocationsFromOpenCvs) {
  if (!flowindi::testing::HeapCounter::kAvailable) {
    GTEST_SKIP() << flowindi::testing::HeapCounter::kWhyUnavailable;
  }
  // GIVEN the classifying heap counter, after OpenCV's allocator has been set up
  cv::Mat(8, 8, CV_8UC1).release();
  flowindi::testing::HeapCounter::Start(true);
  // WHEN this test allocates through the standard library (the vector object and its storage),
  // and OpenCV allocates a matrix (in cv::Mat::create, inside libopencv_core)
  auto ours = std::make_unique<std::vector<float>>(64, 1.0f);
  asm volatile("" : : "g"(ours->data()) : "memory");  // keep the allocations
  cv::Mat theirs(64, 64, CV_8UC1);
  theirs.release();
  ours.reset();
  const flowindi::testing::HeapCounts counts = flowindi::testing::HeapCounter::Stop();
  // THEN exactly our two are outside OpenCV, OpenCV's are inside, and all were freed (a stack
  // walk that stops in malloc, as it did on ARM without unwind tables, puts OpenCV's outside)
  EXPECT_EQ(counts.outside_opencv, 2u);
  EXPECT_GE(counts.inside_opencv, 1u);
  EXPECT_EQ(counts.inside_opencv + counts.outside_opencv, counts.allocations);
  EXPECT_EQ(counts.frees, counts.allocations);
}

TEST(VisionPipeline, PerFrameAllocationsAreOnlyOpenCvsOwnScratch) {
  if (!flowindi::testing::HeapCounter::kAvailable) {
    GTEST_SKIP() << flowindi::testing::HeapCounter::kWhyUnavailable;
  }
  // GIVEN a pipeline sized up front and a moving, expanding scene with re-detections, and OpenCV
  // on this thread as in the node
  const OpenCvOnThisThread single_threaded;
  const testing::RectangleScene scene(kSide, kSide, 150, 28);
  for (std::uint32_t corners : {25u, 100u}) {
    VisionParams params;
    params.detection.target_corners = corners;
    params.detection.min_distance_px = corners > 50 ? 7.0 : 10.0;
    Sequence sequence(params);
    sequence.pipeline().Reserve(kSide, kSide);
    std::vector<cv::Mat> frames;
    for (int k = 0; k < 60; ++k) {
      frames.push_back(scene.Render(2.0 * k, 1.2 * k, 1.0 + 0.003 * k, 119.5, 119.5));
    }
    for (int k = 0; k < 5; ++k) sequence.Feed(frames[static_cast<std::size_t>(k)], k * kFrameNs);
    // WHEN the remaining frames are processed, counting every heap allocation by its caller
    flowindi::testing::HeapCounter::Start(true);
    int valid = 0, detections = 0;
    for (int k = 5; k < 60; ++k) {
      const FlowFrameResult& r = sequence.Feed(frames[static_cast<std::size_t>(k)], k * kFrameNs);
      valid += r.valid ? 1 : 0;
      detections += r.detected ? 1 : 0;
    }
    const flowindi::testing::HeapCounts counts = flowindi::testing::HeapCounter::Stop();
    // THEN nothing outside OpenCV allocated, and OpenCV's scratch is returned within the frame
    EXPECT_EQ(valid, 55) << corners;
    EXPECT_GT(detections, 0) << corners;
    EXPECT_EQ(counts.outside_opencv, 0u) << corners;
    EXPECT_EQ(counts.allocations, counts.frees) << corners;
    std::printf(
        "[ allocations ] %u corners: %.1f per frame inside OpenCV (%.0f bytes), "
        "%llu outside, %lld not freed, %d detections in 55 frames\n",
        corners, static_cast<double>(counts.inside_opencv) / 55.0,
        static_cast<double>(counts.bytes) / 55.0,
        static_cast<unsigned long long>(counts.outside_opencv),
        static_cast<long long>(counts.allocations) - static_cast<long long>(counts.frees),
        detections);
  }
}

}  // namespace
}  // namespace flowindi::vision
