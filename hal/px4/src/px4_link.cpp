#include "flowindi/hal/px4_link.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "px4_msgs/msg/OffboardControlModePubSubTypes.h"
#include "px4_msgs/msg/SensorCombinedPubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudePubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudeSetpointPubSubTypes.h"
#include "px4_msgs/msg/VehicleCommandPubSubTypes.h"
#include "px4_msgs/msg/VehicleControlModePubSubTypes.h"
#include "px4_msgs/msg/VehicleLandDetectedPubSubTypes.h"
#include "px4_msgs/msg/VehicleOdometryPubSubTypes.h"

namespace flowindi::hal {
namespace {

namespace px4 = px4_msgs::msg;

// The bridge's QoS: best effort, volatile, keep last 1.
runtime::QosSettings BridgeQos() {
  runtime::QosSettings q;
  q.reliable = false;
  q.transient_local = false;
  q.history_depth = 1;
  return q;
}

std::uint64_t Micros(std::int64_t ns) {
  return static_cast<std::uint64_t>(std::max<std::int64_t>(0, ns) / 1000);
}

}  // namespace

std::string Px4DdsTopic(const std::string& ros_namespace, const std::string& px4_topic) {
  std::string name = "rt/";
  if (!ros_namespace.empty()) name += ros_namespace + "/";
  name += px4_topic.front() == '/' ? px4_topic.substr(1) : px4_topic;
  return name;
}

std::array<double, 4> QuaternionFromEuler(double phi, double theta, double psi) noexcept {
  const double cr = std::cos(phi / 2), sr = std::sin(phi / 2);
  const double cp = std::cos(theta / 2), sp = std::sin(theta / 2);
  const double cy = std::cos(psi / 2), sy = std::sin(psi / 2);
  return {cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
          cr * cp * sy - sr * sp * cy};
}

void EulerFromQuaternion(const std::array<double, 4>& q, double* phi, double* theta,
                         double* psi) noexcept {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  *phi = std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
  *theta = std::asin(std::clamp(2.0 * (w * y - z * x), -1.0, 1.0));
  *psi = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
}

Px4Link::Px4Link(runtime::Participant* participant, const Px4Options& options) : options_(options) {
  const runtime::QosSettings qos = BridgeQos();
  const std::string& ns = options_.ros_namespace;
  offboard_ = std::make_unique<runtime::Publisher<px4::OffboardControlModePubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/in/offboard_control_mode"), qos, &traffic_);
  setpoint_ = std::make_unique<runtime::Publisher<px4::VehicleAttitudeSetpointPubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/in/vehicle_attitude_setpoint"), qos, &traffic_);
  command_ = std::make_unique<runtime::Publisher<px4::VehicleCommandPubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/in/vehicle_command"), qos, &traffic_);

  // Telemetry is stamped on arrival (the vehicle clock), as PX4's own stamps are its boot time.
  attitude_sub_ = std::make_unique<Px4Subscription<px4::VehicleAttitudePubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/out/vehicle_attitude"), qos, &traffic_,
      [this](const px4::VehicleAttitude& m, const runtime::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        telemetry_.OnAttitude(m, MonotonicNowNs());
      });
  sensors_sub_ = std::make_unique<Px4Subscription<px4::SensorCombinedPubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/out/sensor_combined"), qos, &traffic_,
      [this](const px4::SensorCombined& m, const runtime::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        telemetry_.OnSensors(m, MonotonicNowNs());
      });
  odometry_sub_ = std::make_unique<Px4Subscription<px4::VehicleOdometryPubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/out/vehicle_odometry"), qos, &traffic_,
      [this](const px4::VehicleOdometry& m, const runtime::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        telemetry_.OnOdometry(m, MonotonicNowNs());
      });
  land_sub_ = std::make_unique<Px4Subscription<px4::VehicleLandDetectedPubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/out/vehicle_land_detected"), qos, &traffic_,
      [this](const px4::VehicleLandDetected& m, const runtime::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        telemetry_.OnLandDetected(m, MonotonicNowNs());
      });
  mode_sub_ = std::make_unique<Px4Subscription<px4::VehicleControlModePubSubType>>(
      participant, Px4DdsTopic(ns, "/fmu/out/vehicle_control_mode"), qos, &traffic_,
      [this](const px4::VehicleControlMode& m, const runtime::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex_);
        telemetry_.OnControlMode(m, MonotonicNowNs());
      });
}

Px4Link::~Px4Link() = default;

std::string Px4Link::Describe() const {
  return "px4 uxrce-dds " + Px4DdsTopic(options_.ros_namespace, "/fmu/") + "* sys " +
         std::to_string(options_.target_system);
}

void Px4Link::Poll(std::int64_t) {}  // telemetry arrives on DDS threads

AutopilotState Px4Link::State(std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return telemetry_.State(now_ns, options_.link_timeout_s);
}

void Px4Link::Count(bool ok) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (ok) {
    ++counters_.sent;
  } else {
    ++counters_.send_errors;
  }
}

bool Px4Link::SendHeartbeat(std::int64_t now_ns) {
  px4::OffboardControlMode m;
  m.timestamp(Micros(now_ns));
  m.attitude(true);
  const bool ok = offboard_->Publish(m);
  Count(ok);
  return ok;
}

bool Px4Link::SendCommand(std::uint32_t command, float param1, float param2, std::int64_t now_ns) {
  px4::VehicleCommand m;
  m.timestamp(Micros(now_ns));
  m.param1(param1);
  m.param2(param2);
  m.command(command);
  m.target_system(options_.target_system);
  m.target_component(options_.target_component);
  m.source_system(options_.source_system);
  m.source_component(options_.source_component);
  m.from_external(true);
  const bool ok = command_->Publish(m);
  Count(ok);
  return ok;
}

bool Px4Link::StreamSetpoint(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns) {
  double psi = 0.0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // hold the current heading: yaw is not controlled (paper §II-A)
    psi = telemetry_.heading_frd_rad();
  }
  const bool heartbeat = SendHeartbeat(now_ns);
  px4::VehicleAttitudeSetpoint m;
  m.timestamp(Micros(now_ns));
  const double phi = setpoint.roll_rad;      // + roll tilts thrust to the right in both frames
  const double theta = -setpoint.pitch_rad;  // FlowINDI + pitch (nose down) is FRD - pitch
  m.roll_body(static_cast<float>(phi));
  m.pitch_body(static_cast<float>(theta));
  m.yaw_body(static_cast<float>(psi));
  m.yaw_sp_move_rate(0.0F);
  const std::array<double, 4> q = QuaternionFromEuler(phi, theta, psi);
  for (std::size_t k = 0; k < 4; ++k) m.q_d()[k] = static_cast<float>(q[k]);
  m.thrust_body()[0] = 0.0F;
  m.thrust_body()[1] = 0.0F;
  m.thrust_body()[2] = -static_cast<float>(std::clamp(setpoint.thrust_normalized, 0.0, 1.0));
  const bool sent = setpoint_->Publish(m);
  Count(sent);
  return heartbeat && sent;
}

bool Px4Link::SendAttitudeThrust(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns) {
  bool mode_due = false;
  bool arm_due = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (engagement_ != Engagement::kFlying) {
      engagement_ = Engagement::kFlying;
      engaged_since_ns_ = now_ns;
      last_mode_command_ns_ = 0;
      last_arm_command_ns_ = 0;
    }
    // PX4 accepts offboard only after it has seen the setpoint stream for a while; then ask
    // for the mode (and arming) and repeat until vehicle_control_mode says it is done.
    const double streamed_s = static_cast<double>(now_ns - engaged_since_ns_) * 1e-9;
    const auto repeat_ns = static_cast<std::int64_t>(options_.command_repeat_s * 1e9);
    const bool warm = streamed_s >= options_.offboard_warmup_s;
    mode_due = warm && !telemetry_.offboard_enabled() &&
               (last_mode_command_ns_ == 0 || now_ns - last_mode_command_ns_ >= repeat_ns);
    arm_due = warm && options_.arm_on_engage && !telemetry_.armed() &&
              (last_arm_command_ns_ == 0 || now_ns - last_arm_command_ns_ >= repeat_ns);
    if (mode_due) last_mode_command_ns_ = now_ns;
    if (arm_due) last_arm_command_ns_ = now_ns;
  }
  bool ok = StreamSetpoint(setpoint, now_ns);
  if (mode_due) {
    ok = SendCommand(kPx4CmdDoSetMode, kPx4ModeFlagCustomModeEnabled, kPx4MainModeOffboard,
                     now_ns) &&
         ok;
  }
  if (arm_due) ok = SendCommand(kPx4CmdComponentArmDisarm, 1.0F, 0.0F, now_ns) && ok;
  return ok;
}

bool Px4Link::SendMotorsOff(std::int64_t now_ns) {
  bool disarm_due = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (engagement_ != Engagement::kMotorsOff) {
      engagement_ = Engagement::kMotorsOff;
      last_arm_command_ns_ = 0;
    }
    const auto repeat_ns = static_cast<std::int64_t>(options_.command_repeat_s * 1e9);
    disarm_due = last_arm_command_ns_ == 0 ||
                 (telemetry_.armed() && now_ns - last_arm_command_ns_ >= repeat_ns);
    if (disarm_due) last_arm_command_ns_ = now_ns;
  }
  // Keep offboard alive with zero thrust until PX4 has disarmed, so it does not fall back to a
  // mode that spins the motors up again.
  bool ok = StreamSetpoint({0.0, 0.0, 0.0}, now_ns);
  if (disarm_due) ok = SendCommand(kPx4CmdComponentArmDisarm, 0.0F, 0.0F, now_ns) && ok;
  return ok;
}

void Px4Link::Release(std::int64_t now_ns) {
  bool was_engaged = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    was_engaged = engagement_ != Engagement::kReleased;
    engagement_ = Engagement::kReleased;
  }
  // Hand PX4 its own mode back explicitly instead of waiting for its offboard-loss failsafe.
  if (was_engaged) {
    SendCommand(kPx4CmdDoSetMode, kPx4ModeFlagCustomModeEnabled, options_.release_main_mode,
                now_ns);
  }
}

LinkCounters Px4Link::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  LinkCounters c = counters_;
  c.received = telemetry_.received();
  c.rejected = telemetry_.rejected();
  return c;
}

std::size_t Px4Link::TakeImu(std::span<ImuSample> out) {
  std::lock_guard<std::mutex> lock(mutex_);
  return telemetry_.TakeImu(out);
}

std::int32_t Px4Link::matched_autopilot_readers() const {
  return std::min(
      {offboard_->matched_readers(), setpoint_->matched_readers(), command_->matched_readers()});
}

}  // namespace flowindi::hal
