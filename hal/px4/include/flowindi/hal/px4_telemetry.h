// What the PX4 link makes of the telemetry PX4's uXRCE-DDS bridge sends (px4_link.h has the
// topics): attitude, IMU samples, height and vertical speed, landed, armed and offboard flags.
// No DDS and no locking: the link feeds decoded messages in under its own mutex, and the fuzzer
// (tests/fuzz) feeds messages decoded from arbitrary bytes.
//
// A message is used only if every value it carries is usable: finite, inside the range a
// multicopter can physically report, a unit quaternion, and for the IMU stream a timestamp after
// the previous one (a repeated or reordered sample is dropped). Anything else is counted in
// rejected() and changes nothing. PX4 sends NaN for an odometry field it does not know: that is
// "unknown", not a fault, and leaves the value unknown.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "flowindi/hal/interfaces.h"

namespace px4_msgs::msg {
class VehicleAttitude;
class SensorCombined;
class VehicleOdometry;
class VehicleLandDetected;
class VehicleControlMode;
}  // namespace px4_msgs::msg

namespace flowindi::hal {

// Bounds of usable telemetry: beyond them a sensor or the link is broken.
inline constexpr double kPx4MaxRate_radps = 50.0;   // [rad/s] (PX4 gyros range to ~35 rad/s)
inline constexpr double kPx4MaxAccel_mps2 = 400.0;  // [m/s^2] (±16 g accelerometers + margin)
inline constexpr double kPx4QuaternionNormTolerance = 0.01;  // [-] | |q| - 1 |
inline constexpr double kPx4MaxPosition_m = 1.0e5;           // [m] from the EKF origin
inline constexpr double kPx4MaxSpeed_mps = 100.0;            // [m/s]

class Px4Telemetry {
 public:
  // Each takes one message received at now_ns (vehicle clock); false if it was rejected.
  bool OnAttitude(const px4_msgs::msg::VehicleAttitude& m, std::int64_t now_ns) noexcept;
  bool OnSensors(const px4_msgs::msg::SensorCombined& m, std::int64_t now_ns) noexcept;
  bool OnOdometry(const px4_msgs::msg::VehicleOdometry& m, std::int64_t now_ns) noexcept;
  bool OnLandDetected(const px4_msgs::msg::VehicleLandDetected& m, std::int64_t now_ns) noexcept;
  bool OnControlMode(const px4_msgs::msg::VehicleControlMode& m, std::int64_t now_ns) noexcept;

  // State as of now_ns; link_ok if telemetry is younger than link_timeout_s.
  AutopilotState State(std::int64_t now_ns, double link_timeout_s) const noexcept;
  // PX4's own heading [rad] (FRD yaw), held in the attitude setpoints.
  double heading_frd_rad() const noexcept { return attitude_frd_[2]; }
  bool armed() const noexcept { return state_.armed; }
  bool offboard_enabled() const noexcept { return offboard_enabled_; }

  // Moves queued IMU samples into out, oldest first (the queue keeps the newest kQueue).
  std::size_t TakeImu(std::span<ImuSample> out) noexcept;

  std::uint64_t received() const noexcept { return received_; }
  std::uint64_t rejected() const noexcept { return rejected_; }

 private:
  bool Accept(std::int64_t now_ns) noexcept;
  bool Reject() noexcept;

  AutopilotState state_;
  bool offboard_enabled_ = false;
  std::int64_t last_telemetry_ns_ = -1;
  std::uint64_t last_imu_timestamp_us_ = 0;
  bool have_imu_timestamp_ = false;
  std::array<double, 3> attitude_frd_{};  // phi, theta, psi of PX4
  std::array<double, 3> attitude_rad_{};  // FlowINDI roll, pitch, yaw
  static constexpr std::size_t kQueue = 64;
  std::array<ImuSample, kQueue> imu_queue_{};
  std::size_t imu_head_ = 0;
  std::size_t imu_count_ = 0;
  std::uint64_t received_ = 0;
  std::uint64_t rejected_ = 0;
};

}  // namespace flowindi::hal
