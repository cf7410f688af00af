// The inputs the vision pipeline's unit tests give it besides the frames: the 240x240 test
// camera at 90 fps, an IMU that saw no rotation, and a view of an OpenCV image.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "flowindi/vision/camera.h"

namespace flowindi::vision::testing {

inline constexpr std::int64_t kFrameNs = 11'111'111;  // 90 fps
inline constexpr int kSide = 240;                     // [px] the frames' width and height

inline CameraIntrinsics Intrinsics() { return CameraIntrinsics{307.0, 307.0, 119.5, 119.5}; }

// The IMU saw no rotation between the frames.
inline FrameMotion Still() {
  FrameMotion motion;
  motion.rotation_known = true;
  return motion;
}

inline GrayImageView View(const cv::Mat& image) {
  return GrayImageView{image.data, image.cols, image.rows, static_cast<int>(image.step)};
}

}  // namespace flowindi::vision::testing
