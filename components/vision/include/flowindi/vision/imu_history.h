// The recent IMU samples of the vehicle, for derotating the optical flow by the rotation
// between two frames' timestamps (frames and IMU share the source clock), and for the tilt of
// the camera at a frame. A fixed-capacity ring: Add() and the queries allocate nothing.
//
// Rotation between two instants, either by integrating the body rates (default: precise over
// one frame interval, immune to the attitude estimate's noise) or from the difference of the
// attitudes interpolated at the two instants (Paparazzi's way). Attitude convention of Imu.idl:
// R = Rz(yaw) Ry(pitch) Rx(roll) from body to the inertial frame; body rates about body axes,
// so dR/dt = R [omega]x.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "flowindi/vision/camera.h"
#include "flowindi/vision/vision_params.h"

namespace flowindi::vision {

struct ImuSample {
  std::int64_t stamp_ns = 0;                               // [ns] source clock
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();    // [rad/s] p, q, r
  Eigen::Vector3d attitude_rad = Eigen::Vector3d::Zero();  // [rad] roll, pitch, yaw
};

enum class ImuCoverage : std::uint8_t {
  kCovered = 0,       // samples bracket the interval
  kExtrapolated = 1,  // the newest sample is older than the end, by no more than allowed
  kUnavailable = 2,   // no samples, the interval starts before them, or ends too far after
};

// Body-to-inertial rotation of an attitude (roll, pitch, yaw): Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d AttitudeToRotation(const Eigen::Vector3d& attitude_rad) noexcept;

// The rotation that levels the body at this attitude: Ry(pitch) Rx(roll), taking body
// coordinates to the gravity-aligned frame that keeps the body's heading.
Eigen::Matrix3d LevelFromBody(const Eigen::Vector3d& attitude_rad) noexcept;

class ImuHistory {
 public:
  explicit ImuHistory(std::size_t capacity = 1024);

  // Bounds of a usable sample, as the hal's links take them (hal/pprzlink): beyond them a
  // sensor or the link is broken.
  static constexpr double kMaxRate_radps = 50.0;                         // [rad/s] |p|, |q|, |r|
  static constexpr double kMaxAngle_rad = 2.0 * 3.14159265358979323846;  // [rad] Euler angles

  // Appends a sample. A sample not newer than the newest (repeated, reordered, or the source's
  // clock gone back), or with non-finite values or values beyond the bounds above, is dropped
  // and counted.
  bool Add(const ImuSample& sample) noexcept;
  void Clear() noexcept { size_ = 0; }

  std::size_t size() const noexcept { return size_; }
  bool empty() const noexcept { return size_ == 0; }
  std::int64_t newest_stamp_ns() const noexcept;
  std::uint64_t dropped_count() const noexcept { return dropped_; }
  // Mean interval between the samples held [ns], 0 with fewer than two.
  std::int64_t mean_period_ns() const noexcept;

  // body_t0 <- body_t1: v_t0 = R v_t1 for a vector fixed in body t1 coordinates.
  ImuCoverage RelativeRotation(std::int64_t t0_ns, std::int64_t t1_ns, RotationSource source,
                               double max_extrapolation_s,
                               Eigen::Matrix3d* t0_from_t1) const noexcept;

  // Attitude at an instant, interpolated (the newest held up to max_extrapolation_s).
  ImuCoverage AttitudeAt(std::int64_t t_ns, double max_extrapolation_s,
                         Eigen::Vector3d* attitude_rad) const noexcept;

 private:
  const ImuSample& At(std::size_t i) const noexcept {  // 0 = oldest
    return ring_[(head_ + i) % ring_.size()];
  }
  // Index of the last sample with stamp <= t (size_ if none).
  std::size_t LastAtOrBefore(std::int64_t t_ns) const noexcept;
  Eigen::Vector3d GyroAt(std::int64_t t_ns) const noexcept;
  ImuCoverage Coverage(std::int64_t t0_ns, std::int64_t t1_ns,
                       double max_extrapolation_s) const noexcept;

  std::vector<ImuSample> ring_;
  std::size_t head_ = 0;  // oldest
  std::size_t size_ = 0;
  std::uint64_t dropped_ = 0;
};

// The motion between the frames stamped t0_ns and t1_ns for the pipeline: the rotation
// between them by params.source, and the tilt at t0 for the level frame; each flagged unknown
// where the history does not cover it (params.max_extrapolation_s allowed past its end).
FrameMotion MotionBetween(const ImuHistory& history, std::int64_t t0_ns, std::int64_t t1_ns,
                          const VisionParams::Derotation& params) noexcept;

}  // namespace flowindi::vision
