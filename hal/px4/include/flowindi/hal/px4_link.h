// PX4 offboard attitude control over DDS, as PX4's uXRCE-DDS bridge exposes it (PX4 v1.14; the
// topic list is src/modules/uxrce_dds_client/dds_topics.yaml, the types px4_msgs of that release):
//   out to PX4  /fmu/in/offboard_control_mode     px4_msgs::msg::OffboardControlMode  (heartbeat,
//                                                 attitude = true, sent with every setpoint)
//               /fmu/in/vehicle_attitude_setpoint px4_msgs::msg::VehicleAttitudeSetpoint
//                                                 (q_d + thrust_body = [0, 0, -T], T in [0, 1])
//               /fmu/in/vehicle_command           px4_msgs::msg::VehicleCommand (DO_SET_MODE
//                                                 offboard / release mode, COMPONENT_ARM_DISARM)
//   in from PX4 /fmu/out/vehicle_attitude, /fmu/out/sensor_combined, /fmu/out/vehicle_odometry,
//               /fmu/out/vehicle_land_detected, /fmu/out/vehicle_control_mode
// ROS 2 naming: DDS topic "rt/[<namespace>/]fmu/in/...", type "px4_msgs::msg::dds_::<Type>_".
// QoS as the bridge's: best effort, volatile, keep last 1 (readers accept its transient-local
// writers); their types refuse a malformed payload instead of throwing (runtime/safe_type.h:
// PX4's bridge is another system on the network). PX4 works in NED / FRD; the link converts to
// FlowINDI's frames (DESIGN.md §4).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "flowindi/hal/interfaces.h"
#include "flowindi/hal/px4_telemetry.h"
#include "flowindi/runtime/participant.h"
#include "flowindi/runtime/pubsub.h"
#include "flowindi/runtime/safe_type.h"

namespace px4_msgs::msg {
class OffboardControlModePubSubType;
class VehicleAttitudeSetpointPubSubType;
class VehicleCommandPubSubType;
class VehicleAttitudePubSubType;
class SensorCombinedPubSubType;
class VehicleOdometryPubSubType;
class VehicleLandDetectedPubSubType;
class VehicleControlModePubSubType;
}  // namespace px4_msgs::msg

namespace flowindi::hal {

// VehicleCommand ids and PX4 custom modes used here (VehicleCommand.msg, PX4 commander).
inline constexpr std::uint32_t kPx4CmdNavLand = 21;
inline constexpr std::uint32_t kPx4CmdDoSetMode = 176;
inline constexpr std::uint32_t kPx4CmdComponentArmDisarm = 400;
inline constexpr float kPx4ModeFlagCustomModeEnabled = 1.0F;  // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
inline constexpr float kPx4MainModePosctl = 3.0F;             // PX4_CUSTOM_MAIN_MODE_POSCTL
inline constexpr float kPx4MainModeOffboard = 6.0F;           // PX4_CUSTOM_MAIN_MODE_OFFBOARD

struct Px4Options {
  std::string ros_namespace;       // e.g. "px4_1" for a multi-vehicle setup; empty: none
  std::uint8_t target_system = 1;  // MAV_SYS_ID of the vehicle
  std::uint8_t target_component = 1;
  std::uint8_t source_system = 1;
  std::uint8_t source_component = 1;
  double offboard_warmup_s = 1.0;  // [s] setpoints streamed before asking for offboard mode
  double command_repeat_s = 1.0;   // [s] mode/arm commands repeat until PX4 reports them done
  bool arm_on_engage = true;       // arm if the controller flies while PX4 is disarmed
  float release_main_mode = kPx4MainModePosctl;  // mode PX4 gets back when the controller stops
  double link_timeout_s = 0.5;                   // [s] no telemetry for this long: link lost
};

// The DDS topic name of a PX4 bridge topic ("/fmu/in/vehicle_command") for a namespace.
std::string Px4DdsTopic(const std::string& ros_namespace, const std::string& px4_topic);

// Quaternion (w, x, y, z) of the aerospace Z-Y-X Euler angles, and back.
std::array<double, 4> QuaternionFromEuler(double phi, double theta, double psi) noexcept;
void EulerFromQuaternion(const std::array<double, 4>& q, double* phi, double* theta,
                         double* psi) noexcept;

// A subscription to a PX4 topic (its type refuses malformed payloads).
template <class PubSubType>
using Px4Subscription = runtime::Subscription<runtime::SafeType<PubSubType>>;

class Px4Link final : public AutopilotLink, public ImuSource {
 public:
  // Creates the endpoints on `participant` (which must outlive the link).
  Px4Link(runtime::Participant* participant, const Px4Options& options);
  ~Px4Link() override;

  std::string Describe() const override;
  std::uint8_t status_source() const override { return kStatusSourcePx4; }
  void Poll(std::int64_t now_ns) override;
  AutopilotState State(std::int64_t now_ns) const override;
  bool SendAttitudeThrust(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns) override;
  bool SendMotorsOff(std::int64_t now_ns) override;
  void Release(std::int64_t now_ns) override;
  LinkCounters counters() const override;
  std::size_t TakeImu(std::span<ImuSample> out) override;

  // For tests: how many PX4 peers the link's writers matched.
  std::int32_t matched_autopilot_readers() const;

 private:
  enum class Engagement { kReleased, kFlying, kMotorsOff };
  bool SendHeartbeat(std::int64_t now_ns);
  bool StreamSetpoint(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns);
  bool SendCommand(std::uint32_t command, float param1, float param2, std::int64_t now_ns);
  void Count(bool ok);

  Px4Options options_;
  runtime::TrafficCounters traffic_;
  std::unique_ptr<runtime::Publisher<px4_msgs::msg::OffboardControlModePubSubType>> offboard_;
  std::unique_ptr<runtime::Publisher<px4_msgs::msg::VehicleAttitudeSetpointPubSubType>> setpoint_;
  std::unique_ptr<runtime::Publisher<px4_msgs::msg::VehicleCommandPubSubType>> command_;
  std::unique_ptr<Px4Subscription<px4_msgs::msg::VehicleAttitudePubSubType>> attitude_sub_;
  std::unique_ptr<Px4Subscription<px4_msgs::msg::SensorCombinedPubSubType>> sensors_sub_;
  std::unique_ptr<Px4Subscription<px4_msgs::msg::VehicleOdometryPubSubType>> odometry_sub_;
  std::unique_ptr<Px4Subscription<px4_msgs::msg::VehicleLandDetectedPubSubType>> land_sub_;
  std::unique_ptr<Px4Subscription<px4_msgs::msg::VehicleControlModePubSubType>> mode_sub_;

  mutable std::mutex mutex_;
  LinkCounters counters_;  // sent and send_errors; the rest comes from telemetry_
  Px4Telemetry telemetry_;
  Engagement engagement_ = Engagement::kReleased;
  std::int64_t engaged_since_ns_ = 0;
  std::int64_t last_mode_command_ns_ = 0;
  std::int64_t last_arm_command_ns_ = 0;
};

}  // namespace flowindi::hal
