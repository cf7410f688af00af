#include "flowindi/vision/imu_history.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace flowindi::vision {
namespace {

double Seconds(std::int64_t ns) {
  return static_cast<double>(ns) * 1e-9;
}

Eigen::Quaterniond AttitudeQuaternion(const Eigen::Vector3d& a) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(a(2), Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(a(1), Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(a(0), Eigen::Vector3d::UnitX()));
}

// Rotation exp([w]x) of a rotation vector w [rad].
Eigen::Matrix3d Exp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

}  // namespace

Eigen::Matrix3d AttitudeToRotation(const Eigen::Vector3d& attitude_rad) noexcept {
  return AttitudeQuaternion(attitude_rad).toRotationMatrix();
}

Eigen::Matrix3d LevelFromBody(const Eigen::Vector3d& attitude_rad) noexcept {
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(attitude_rad(1), Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(attitude_rad(0), Eigen::Vector3d::UnitX()))
                                   .toRotationMatrix();
  return tilt;
}

ImuHistory::ImuHistory(std::size_t capacity) : ring_(capacity < 2 ? 2 : capacity) {}

bool ImuHistory::Add(const ImuSample& sample) noexcept {
  // Written so that NaN fails every comparison and is dropped.
  const bool usable = sample.gyro_radps.cwiseAbs().maxCoeff() <= kMaxRate_radps &&
                      sample.attitude_rad.cwiseAbs().maxCoeff() <= kMaxAngle_rad &&
                      sample.gyro_radps.allFinite() && sample.attitude_rad.allFinite();
  if (!usable || (size_ > 0 && sample.stamp_ns <= newest_stamp_ns())) {
    ++dropped_;
    return false;
  }
  if (size_ < ring_.size()) {
    ring_[(head_ + size_) % ring_.size()] = sample;
    ++size_;
  } else {
    ring_[head_] = sample;
    head_ = (head_ + 1) % ring_.size();
  }
  return true;
}

std::int64_t ImuHistory::newest_stamp_ns() const noexcept {
  return size_ == 0 ? 0 : At(size_ - 1).stamp_ns;
}

std::int64_t ImuHistory::mean_period_ns() const noexcept {
  if (size_ < 2) return 0;
  return (newest_stamp_ns() - At(0).stamp_ns) / static_cast<std::int64_t>(size_ - 1);
}

std::size_t ImuHistory::LastAtOrBefore(std::int64_t t_ns) const noexcept {
  // Binary search over the ring in time order.
  std::size_t low = 0, high = size_;  // answer in [low - 1, high)
  if (size_ == 0 || At(0).stamp_ns > t_ns) return size_;
  while (high - low > 1) {
    const std::size_t mid = (low + high) / 2;
    if (At(mid).stamp_ns <= t_ns) {
      low = mid;
    } else {
      high = mid;
    }
  }
  return low;
}

Eigen::Vector3d ImuHistory::GyroAt(std::int64_t t_ns) const noexcept {
  const std::size_t i = LastAtOrBefore(t_ns);
  if (i == size_) return At(0).gyro_radps;
  if (i + 1 >= size_) return At(size_ - 1).gyro_radps;
  const ImuSample& a = At(i);
  const ImuSample& b = At(i + 1);
  const double w = Seconds(t_ns - a.stamp_ns) / Seconds(b.stamp_ns - a.stamp_ns);
  return (1.0 - w) * a.gyro_radps + w * b.gyro_radps;
}

ImuCoverage ImuHistory::Coverage(std::int64_t t0_ns, std::int64_t t1_ns,
                                 double max_extrapolation_s) const noexcept {
  if (size_ == 0 || t0_ns < At(0).stamp_ns) return ImuCoverage::kUnavailable;
  const std::int64_t newest = newest_stamp_ns();
  if (t1_ns <= newest) return ImuCoverage::kCovered;
  return Seconds(t1_ns - newest) <= max_extrapolation_s ? ImuCoverage::kExtrapolated
                                                        : ImuCoverage::kUnavailable;
}

ImuCoverage ImuHistory::AttitudeAt(std::int64_t t_ns, double max_extrapolation_s,
                                   Eigen::Vector3d* attitude_rad) const noexcept {
  const ImuCoverage coverage = Coverage(t_ns, t_ns, max_extrapolation_s);
  if (coverage == ImuCoverage::kUnavailable) return coverage;
  const std::size_t i = LastAtOrBefore(t_ns);
  if (i + 1 >= size_) {
    *attitude_rad = At(size_ - 1).attitude_rad;
    return coverage;
  }
  const ImuSample& a = At(i);
  const ImuSample& b = At(i + 1);
  const double w = Seconds(t_ns - a.stamp_ns) / Seconds(b.stamp_ns - a.stamp_ns);
  const Eigen::Matrix3d r = AttitudeQuaternion(a.attitude_rad)
                                .slerp(w, AttitudeQuaternion(b.attitude_rad))
                                .toRotationMatrix();
  // Back to roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll).
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  *attitude_rad = Eigen::Vector3d(roll, pitch, yaw);
  return coverage;
}

ImuCoverage ImuHistory::RelativeRotation(std::int64_t t0_ns, std::int64_t t1_ns,
                                         RotationSource source, double max_extrapolation_s,
                                         Eigen::Matrix3d* t0_from_t1) const noexcept {
  if (t1_ns < t0_ns) return ImuCoverage::kUnavailable;
  const ImuCoverage coverage = Coverage(t0_ns, t1_ns, max_extrapolation_s);
  if (coverage == ImuCoverage::kUnavailable) return coverage;

  if (source == RotationSource::kAttitude) {
    Eigen::Vector3d a0, a1;
    AttitudeAt(t0_ns, max_extrapolation_s, &a0);
    AttitudeAt(t1_ns, max_extrapolation_s, &a1);
    *t0_from_t1 = AttitudeToRotation(a0).transpose() * AttitudeToRotation(a1);
    return coverage;
  }

  // Integrate the body rates, piecewise linear between samples, midpoint rule per piece.
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  std::int64_t a = t0_ns;
  std::size_t next = LastAtOrBefore(t0_ns) + 1;
  while (a < t1_ns) {
    const std::int64_t b = next < size_ ? std::min(At(next).stamp_ns, t1_ns) : t1_ns;
    if (b > a) {
      const Eigen::Vector3d w = GyroAt(a + (b - a) / 2);
      r = r * Exp(w * Seconds(b - a));
    }
    a = b;
    ++next;
  }
  *t0_from_t1 = r;
  return coverage;
}

FrameMotion MotionBetween(const ImuHistory& history, std::int64_t t0_ns, std::int64_t t1_ns,
                          const VisionParams::Derotation& params) noexcept {
  FrameMotion motion;
  motion.rotation_known =
      history.RelativeRotation(t0_ns, t1_ns, params.source, params.max_extrapolation_s,
                               &motion.previous_from_current) != ImuCoverage::kUnavailable;
  if (!motion.rotation_known) motion.previous_from_current.setIdentity();
  Eigen::Vector3d attitude;
  motion.attitude_known =
      history.AttitudeAt(t0_ns, params.max_extrapolation_s, &attitude) != ImuCoverage::kUnavailable;
  if (motion.attitude_known) motion.level_from_previous = LevelFromBody(attitude);
  return motion;
}

}  // namespace flowindi::vision
