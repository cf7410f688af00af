// Bad values at run time in what the vision accepts (issue 19): frames whose header does not fit
// their pixels, implausible intrinsics, frames repeated, reordered or stamped after the source's
// clock went back; IMU samples with NaN, infinities, out-of-range values, repeated or reordered.
// Each is refused and counted (the node adds every one to health's faults) and changes nothing:
// the frames after it give, to the last bit, the flow of a run without it. (The Image type has no
// encoding field: it is mono8 by type, so there is no unknown encoding to receive.)
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/vision/camera.h"
#include "flowindi/vision/imu_history.h"
#include "flowindi/vision/vision_pipeline.h"
#include "test_images.h"

namespace flowindi::vision {
namespace {

constexpr std::int64_t kFrameNs = 11'111'111;  // 90 fps
constexpr int kSide = 240;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

CameraIntrinsics Intrinsics() {
  return CameraIntrinsics{307.0, 307.0, 119.5, 119.5};
}

FrameMotion Still() {
  FrameMotion motion;
  motion.rotation_known = true;
  return motion;
}

GrayImageView View(const cv::Mat& image) {
  return GrayImageView{image.data, image.cols, image.rows, static_cast<int>(image.step)};
}

// A scene drifting by (1.2, -0.7) px a frame: frame k at stamp (k + 1) frame periods.
struct Drift {
  testing::RectangleScene scene{kSide, kSide, 150, 7};
  std::vector<cv::Mat> frames;
  explicit Drift(int count) {
    for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k)
      frames.push_back(scene.Render(1.2 * static_cast<double>(k), -0.7 * static_cast<double>(k)));
  }
  static std::int64_t Stamp(std::size_t k) { return static_cast<std::int64_t>(k + 1) * kFrameNs; }
};

struct Outcome {
  std::vector<Eigen::Vector3d> flow;  // of the good frames, in order
  std::vector<bool> valid;
};

TEST(VisionBadFrames, RefusedFramesChangeNoFlowOfTheGoodOnes) {
  // GIVEN 30 frames of a drifting scene, measured once as they are
  const Drift drift(30);
  Outcome clean;
  {
    VisionPipeline pipeline{VisionParams()};
    for (std::size_t k = 0; k < 30; ++k) {
      const FlowFrameResult& r =
          pipeline.Process(View(drift.frames[k]), Drift::Stamp(k), Intrinsics(), Still());
      clean.flow.push_back(r.flow_radps);
      clean.valid.push_back(r.valid);
    }
  }
  ASSERT_TRUE(clean.valid[29]);

  // WHEN the same frames are measured with bad ones among them after frame 10: a header whose
  // rows are shorter than its width, one wider than the largest frame, one with no pixels, NaN
  // and infinite focal lengths, a principal point outside the image, a repeat of frame 10's
  // stamp with other pixels, a frame stamped before frame 10 (reordered), and one stamped 5 s
  // back (the source's clock gone back)
  VisionPipeline pipeline{VisionParams()};
  Outcome dirty;
  std::vector<FlowFrameResult> refused;
  const GrayImageView good = View(drift.frames[0]);
  for (std::size_t k = 0; k < 30; ++k) {
    const FlowFrameResult& r =
        pipeline.Process(View(drift.frames[k]), Drift::Stamp(k), Intrinsics(), Still());
    dirty.flow.push_back(r.flow_radps);
    dirty.valid.push_back(r.valid);
    if (k != 10) continue;
    const std::int64_t between = Drift::Stamp(10) + kFrameNs / 2;
    GrayImageView short_rows = good;
    short_rows.step = good.width - 1;
    GrayImageView too_wide = good;
    too_wide.width = VisionParams::kMaxWidth + 1;
    GrayImageView no_pixels = good;
    no_pixels.data = nullptr;
    CameraIntrinsics nan_focal = Intrinsics();
    nan_focal.fx_px = kNaN;
    CameraIntrinsics infinite_focal = Intrinsics();
    infinite_focal.fy_px = kInf;
    CameraIntrinsics centre_outside = Intrinsics();
    centre_outside.cx_px = 2.0 * kSide;
    refused.push_back(pipeline.Process(short_rows, between, Intrinsics(), Still()));
    refused.push_back(pipeline.Process(too_wide, between, Intrinsics(), Still()));
    refused.push_back(pipeline.Process(no_pixels, between, Intrinsics(), Still()));
    refused.push_back(pipeline.Process(good, between, nan_focal, Still()));
    refused.push_back(pipeline.Process(good, between, infinite_focal, Still()));
    refused.push_back(pipeline.Process(good, between, centre_outside, Still()));
    refused.push_back(
        pipeline.Process(View(drift.frames[25]), Drift::Stamp(10), Intrinsics(), Still()));
    refused.push_back(
        pipeline.Process(View(drift.frames[9]), Drift::Stamp(9), Intrinsics(), Still()));
    refused.push_back(pipeline.Process(View(drift.frames[3]), Drift::Stamp(10) - 5'000'000'000,
                                       Intrinsics(), Still()));
  }

  // THEN every bad one is refused, invalid, with zero flow and its reason
  ASSERT_EQ(refused.size(), 9u);
  for (std::size_t i = 0; i < refused.size(); ++i) {
    EXPECT_TRUE(refused[i].refused) << i;
    EXPECT_FALSE(refused[i].valid) << i;
    EXPECT_EQ(refused[i].flow_radps, Eigen::Vector3d::Zero()) << i;
    EXPECT_EQ(refused[i].status, i < 6 ? FlowStatus::kBadImage : FlowStatus::kBadTiming) << i;
  }
  // AND counted by kind
  EXPECT_EQ(pipeline.malformed_frames(), 6u);
  EXPECT_EQ(pipeline.out_of_order_frames(), 3u);
  EXPECT_EQ(pipeline.internal_errors(), 0u);
  // AND the good frames' flow is that of the clean run to the last bit: none of the bad ones
  // was tracked from, nor restarted the tracking
  for (std::size_t k = 0; k < 30; ++k) {
    EXPECT_EQ(dirty.valid[k], clean.valid[k]) << k;
    EXPECT_EQ(dirty.flow[k], clean.flow[k]) << k;
    EXPECT_TRUE(dirty.flow[k].allFinite()) << k;
  }
}

TEST(VisionBadFrames, AHeaderThatDoesNotFitItsBufferHasNoView) {
  // GIVEN a buffer the size of the largest frame (Image.idl: 640 x 480 bytes)
  std::vector<std::uint8_t> buffer(640 * 480, 128);
  const std::uint8_t* data = buffer.data();
  const auto view = [&](std::uint32_t width, std::uint32_t height, std::uint32_t step) {
    return ViewOfFrame(data, buffer.size(), width, height, step, 640, 480);
  };
  // WHEN the header is consistent THEN the view is the header's
  const GrayImageView ok = view(240, 240, 256);
  EXPECT_EQ(ok.data, data);
  EXPECT_EQ(ok.width, 240);
  EXPECT_EQ(ok.height, 240);
  EXPECT_EQ(ok.step, 256);
  EXPECT_NE(view(640, 480, 640).data, nullptr);  // the whole buffer
  // WHEN it is not THEN there is no view (the pipeline refuses the frame as malformed)
  EXPECT_EQ(view(0, 240, 240).data, nullptr);            // no columns
  EXPECT_EQ(view(240, 0, 240).data, nullptr);            // no rows
  EXPECT_EQ(view(240, 240, 239).data, nullptr);          // rows shorter than the width
  EXPECT_EQ(view(641, 240, 641).data, nullptr);          // wider than the type allows
  EXPECT_EQ(view(240, 481, 240).data, nullptr);          // taller than the type allows
  EXPECT_EQ(view(640, 480, 641).data, nullptr);          // 480 rows of 641 bytes: past the end
  EXPECT_EQ(view(240, 480, 0xFFFFFFFFu).data, nullptr);  // a stride that would wrap 32 bits
  EXPECT_EQ(ViewOfFrame(nullptr, 0, 240, 240, 240, 640, 480).data, nullptr);
}

ImuSample Sample(std::int64_t stamp_ns, double rate_radps) {
  ImuSample s;
  s.stamp_ns = stamp_ns;
  s.gyro_radps = Eigen::Vector3d(rate_radps, -0.5 * rate_radps, 0.1);
  s.attitude_rad = Eigen::Vector3d(0.05, -0.02, 1.0);
  return s;
}

TEST(VisionBadImu, BadSamplesAreDroppedAndTheRotationIsThatOfTheGoodOnes) {
  constexpr std::int64_t kImuNs = 2'000'000;  // 500 Hz
  // GIVEN two histories fed the same good samples over 100 ms, one also given bad samples
  // between them: NaN and infinite rates and angles, a rate of 1000 rad/s, an angle of 7 rad,
  // a repeat of the last stamp, one stamped before it (reordered) and one a second back
  ImuHistory clean(256), dirty(256);
  std::uint64_t offered_bad = 0;
  for (int k = 0; k <= 50; ++k) {
    const ImuSample good = Sample(k * kImuNs, 0.8 * std::sin(0.1 * k));
    ASSERT_TRUE(clean.Add(good));
    ASSERT_TRUE(dirty.Add(good));
    if (k % 10 != 5) continue;
    std::vector<ImuSample> bad(9, Sample(k * kImuNs + kImuNs / 2, 0.3));
    bad[0].gyro_radps.x() = kNaN;
    bad[1].gyro_radps.y() = kInf;
    bad[2].attitude_rad.x() = kNaN;
    bad[3].attitude_rad.z() = -kInf;
    bad[4].gyro_radps.z() = 1000.0;
    bad[5].attitude_rad.y() = 7.0;
    bad[6].stamp_ns = k * kImuNs;                  // repeated
    bad[7].stamp_ns = k * kImuNs - kImuNs / 2;     // reordered
    bad[8].stamp_ns = k * kImuNs - 1'000'000'000;  // the clock gone back
    for (const ImuSample& s : bad) {
      EXPECT_FALSE(dirty.Add(s));
      ++offered_bad;
    }
  }
  // THEN every bad sample is dropped and counted
  EXPECT_EQ(dirty.dropped_count(), offered_bad);
  EXPECT_EQ(clean.dropped_count(), 0u);
  EXPECT_EQ(dirty.size(), clean.size());
  // AND the motion between two frames is the clean history's, to the last bit
  VisionParams::Derotation params;
  for (RotationSource source : {RotationSource::kGyro, RotationSource::kAttitude}) {
    params.source = source;
    const FrameMotion a = MotionBetween(clean, 9 * kImuNs, 81 * kImuNs / 2, params);
    const FrameMotion b = MotionBetween(dirty, 9 * kImuNs, 81 * kImuNs / 2, params);
    ASSERT_TRUE(a.rotation_known);
    EXPECT_TRUE(b.rotation_known);
    EXPECT_TRUE(b.previous_from_current.allFinite());
    EXPECT_EQ(a.previous_from_current, b.previous_from_current);
    EXPECT_EQ(a.level_from_previous, b.level_from_previous);
  }
}

TEST(VisionBadImu, TheBoundsAreThoseOfTheHalsLinks) {
  // GIVEN a history WHEN samples at the bounds and just beyond arrive THEN the bounds pass
  ImuHistory history(16);
  ImuSample s = Sample(1, 0.0);
  s.gyro_radps = Eigen::Vector3d(ImuHistory::kMaxRate_radps, -ImuHistory::kMaxRate_radps, 0.0);
  s.attitude_rad = Eigen::Vector3d(0.0, 0.0, -ImuHistory::kMaxAngle_rad);
  EXPECT_TRUE(history.Add(s));
  s.stamp_ns = 2;
  s.gyro_radps.x() = std::nextafter(ImuHistory::kMaxRate_radps, 1e9);
  EXPECT_FALSE(history.Add(s));
  EXPECT_EQ(history.size(), 1u);
  EXPECT_EQ(history.dropped_count(), 1u);
}

}  // namespace
}  // namespace flowindi::vision
