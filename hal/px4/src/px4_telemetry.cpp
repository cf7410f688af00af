#include "flowindi/hal/px4_telemetry.h"

#include <cmath>
#include <limits>

#include "flowindi/hal/px4_link.h"
#include "px4_msgs/msg/SensorCombined.h"
#include "px4_msgs/msg/VehicleAttitude.h"
#include "px4_msgs/msg/VehicleControlMode.h"
#include "px4_msgs/msg/VehicleLandDetected.h"
#include "px4_msgs/msg/VehicleOdometry.h"

namespace flowindi::hal {
namespace {

bool Within(float value, double bound) {
  return std::isfinite(value) && std::fabs(static_cast<double>(value)) <= bound;
}

template <std::size_t N>
bool AllWithin(const std::array<float, N>& values, double bound) {
  for (const float v : values) {
    if (!Within(v, bound)) return false;
  }
  return true;
}

// PX4 frames: 1 NED, 2 FRD world; both have "down" at index 2.
bool IsWorldFrame(std::uint8_t frame) {
  return frame == 1 || frame == 2;
}

}  // namespace

bool Px4Telemetry::Accept(std::int64_t now_ns) noexcept {
  ++received_;
  last_telemetry_ns_ = now_ns;
  return true;
}

bool Px4Telemetry::Reject() noexcept {
  ++rejected_;
  return false;
}

bool Px4Telemetry::OnAttitude(const px4_msgs::msg::VehicleAttitude& m,
                              std::int64_t now_ns) noexcept {
  const std::array<double, 4> q = {m.q()[0], m.q()[1], m.q()[2], m.q()[3]};
  if (!AllWithin(m.q(), 1.0 + kPx4QuaternionNormTolerance)) return Reject();
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::fabs(norm - 1.0) > kPx4QuaternionNormTolerance) return Reject();
  EulerFromQuaternion(q, &attitude_frd_[0], &attitude_frd_[1], &attitude_frd_[2]);
  attitude_rad_[0] = attitude_frd_[0];
  attitude_rad_[1] = -attitude_frd_[1];
  attitude_rad_[2] = -attitude_frd_[2];
  return Accept(now_ns);
}

bool Px4Telemetry::OnSensors(const px4_msgs::msg::SensorCombined& m, std::int64_t now_ns) noexcept {
  if (!AllWithin(m.gyro_rad(), kPx4MaxRate_radps) ||
      !AllWithin(m.accelerometer_m_s2(), kPx4MaxAccel_mps2)) {
    return Reject();
  }
  // A repeated or reordered sample would feed the estimator's derivatives a zero or negative dt.
  if (have_imu_timestamp_ && m.timestamp() <= last_imu_timestamp_us_) return Reject();
  have_imu_timestamp_ = true;
  last_imu_timestamp_us_ = m.timestamp();
  ImuSample s;
  s.stamp_ns = now_ns;
  s.gyro_radps[0] = m.gyro_rad()[0];
  s.gyro_radps[1] = -m.gyro_rad()[1];
  s.gyro_radps[2] = -m.gyro_rad()[2];
  s.accel_mps2[0] = m.accelerometer_m_s2()[0];
  s.accel_mps2[1] = -m.accelerometer_m_s2()[1];
  s.accel_mps2[2] = -m.accelerometer_m_s2()[2];
  for (std::size_t k = 0; k < 3; ++k) s.attitude_rad[k] = attitude_rad_[k];
  if (imu_count_ == kQueue) {
    imu_head_ = (imu_head_ + 1) % kQueue;
    --imu_count_;
  }
  imu_queue_[(imu_head_ + imu_count_) % kQueue] = s;
  ++imu_count_;
  return Accept(now_ns);
}

bool Px4Telemetry::OnOdometry(const px4_msgs::msg::VehicleOdometry& m,
                              std::int64_t now_ns) noexcept {
  const float vz = m.velocity()[2];
  const float z = m.position()[2];
  const bool use_velocity = IsWorldFrame(m.velocity_frame()) && !std::isnan(vz);
  const bool use_position = IsWorldFrame(m.pose_frame()) && !std::isnan(z);
  if ((use_velocity && !Within(vz, kPx4MaxSpeed_mps)) ||
      (use_position && !Within(z, kPx4MaxPosition_m))) {
    return Reject();
  }
  if (use_velocity) state_.vertical_speed_mps = -static_cast<double>(vz);
  if (use_position) state_.height_m = -static_cast<double>(z);
  return Accept(now_ns);
}

bool Px4Telemetry::OnLandDetected(const px4_msgs::msg::VehicleLandDetected& m,
                                  std::int64_t now_ns) noexcept {
  state_.landed = m.landed();
  return Accept(now_ns);
}

bool Px4Telemetry::OnControlMode(const px4_msgs::msg::VehicleControlMode& m,
                                 std::int64_t now_ns) noexcept {
  state_.armed = m.flag_armed();
  offboard_enabled_ = m.flag_control_offboard_enabled();
  return Accept(now_ns);
}

AutopilotState Px4Telemetry::State(std::int64_t now_ns, double link_timeout_s) const noexcept {
  AutopilotState s = state_;
  s.link_age_s = last_telemetry_ns_ < 0 ? std::numeric_limits<double>::infinity()
                                        : static_cast<double>(now_ns - last_telemetry_ns_) * 1e-9;
  s.link_ok = s.link_age_s <= link_timeout_s;
  return s;
}

std::size_t Px4Telemetry::TakeImu(std::span<ImuSample> out) noexcept {
  std::size_t n = 0;
  while (n < out.size() && imu_count_ > 0) {
    out[n++] = imu_queue_[imu_head_];
    imu_head_ = (imu_head_ + 1) % kQueue;
    --imu_count_;
  }
  return n;
}

}  // namespace flowindi::hal
