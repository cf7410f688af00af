// The bottom camera's geometry (common.md, DESIGN.md §4): a pinhole looking along body -Z,
// image column u (x, to the right) along body -Y, image row v (y, down) along body -X, so the
// image top is forward. Camera axes in body coordinates:
//   x_c = -Y_b,  y_c = -X_b,  z_c = -Z_b  (right-handed: x_c × y_c = z_c).
// For pure translation over a flat surface at height h the mean image flow then satisfies
//   du/dt / fx = v_y / h = theta_y,   dv/dt / fy = v_x / h = theta_x,
// and size divergence gives theta_z = v_z / h (< 0 approaching).
#pragma once

#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

namespace flowindi::vision {

struct CameraIntrinsics {
  double fx_px = 0.0;  // [px] focal length along image x
  double fy_px = 0.0;  // [px] focal length along image y
  double cx_px = 0.0;  // [px] principal point, image x
  double cy_px = 0.0;  // [px] principal point, image y

  bool Plausible(int width, int height) const noexcept;
};

// A grayscale (mono8) frame that someone else owns, e.g. a loaned DDS sample.
struct GrayImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;   // [px]
  int height = 0;  // [px]
  int step = 0;    // [byte] row stride, >= width
};

// The view of a frame received in a buffer of capacity_bytes: a null view (data nullptr) if its
// header does not describe an image inside that buffer (a zero or out-of-bounds size, a row
// stride shorter than a row, more rows than the buffer holds).
GrayImageView ViewOfFrame(const std::uint8_t* data, std::size_t capacity_bytes, std::uint32_t width,
                          std::uint32_t height, std::uint32_t step, std::uint32_t max_width,
                          std::uint32_t max_height) noexcept;

// What the IMU says about the camera's motion between the previous frame and this one
// (imu_history.h computes it).
struct FrameMotion {
  bool rotation_known = false;
  Eigen::Matrix3d previous_from_current = Eigen::Matrix3d::Identity();  // body_prev <- body_now
  bool attitude_known = false;
  Eigen::Matrix3d level_from_previous = Eigen::Matrix3d::Identity();  // level <- body_prev
};

// Rotation taking body coordinates to camera coordinates (rows are the camera axes).
inline Eigen::Matrix3d BodyToCamera() {
  Eigen::Matrix3d c;
  c << 0.0, -1.0, 0.0,  //
      -1.0, 0.0, 0.0,   //
      0.0, 0.0, -1.0;
  return c;
}

}  // namespace flowindi::vision
