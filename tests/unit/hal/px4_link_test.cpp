// The PX4 link against a loopback PX4 endpoint: a second DDS participant that subscribes and
// publishes the uXRCE-DDS bridge's topics with the px4_msgs types, as the agent does for PX4.
#include "flowindi/hal/px4_link.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/node.h"
#include "px4_msgs/msg/OffboardControlModePubSubTypes.h"
#include "px4_msgs/msg/SensorCombinedPubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudePubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudeSetpointPubSubTypes.h"
#include "px4_msgs/msg/VehicleCommandPubSubTypes.h"
#include "px4_msgs/msg/VehicleControlModePubSubTypes.h"
#include "px4_msgs/msg/VehicleLandDetectedPubSubTypes.h"
#include "px4_msgs/msg/VehicleOdometryPubSubTypes.h"
#include "test_support.h"

namespace flowindi::hal {
namespace {

namespace px4 = px4_msgs::msg;
namespace rt = flowindi::runtime;

rt::QosSettings Bridge() {
  rt::QosSettings q;
  q.history_depth = 1;
  return q;
}

// What PX4 (through the agent) would receive and send.
class LoopbackPx4 {
 public:
  LoopbackPx4(rt::Participant* p, const std::string& ns)
      : offboard_(p, Px4DdsTopic(ns, "/fmu/in/offboard_control_mode"), Bridge(), &traffic_,
                  [this](const px4::OffboardControlMode& m, const rt::SampleMeta&) {
                    std::lock_guard<std::mutex> lock(mutex_);
                    heartbeats.push_back(m);
                  }),
        setpoints_(p, Px4DdsTopic(ns, "/fmu/in/vehicle_attitude_setpoint"), Bridge(), &traffic_,
                   [this](const px4::VehicleAttitudeSetpoint& m, const rt::SampleMeta&) {
                     std::lock_guard<std::mutex> lock(mutex_);
                     setpoints.push_back(m);
                   }),
        commands_(p, Px4DdsTopic(ns, "/fmu/in/vehicle_command"), Bridge(), &traffic_,
                  [this](const px4::VehicleCommand& m, const rt::SampleMeta&) {
                    std::lock_guard<std::mutex> lock(mutex_);
                    commands.push_back(m);
                  }),
        attitude_(p, Px4DdsTopic(ns, "/fmu/out/vehicle_attitude"), Bridge(), &traffic_),
        sensors_(p, Px4DdsTopic(ns, "/fmu/out/sensor_combined"), Bridge(), &traffic_),
        odometry_(p, Px4DdsTopic(ns, "/fmu/out/vehicle_odometry"), Bridge(), &traffic_),
        land_(p, Px4DdsTopic(ns, "/fmu/out/vehicle_land_detected"), Bridge(), &traffic_),
        mode_(p, Px4DdsTopic(ns, "/fmu/out/vehicle_control_mode"), Bridge(), &traffic_) {}

  void PublishTelemetry(bool armed, bool offboard, bool landed) {
    px4::VehicleAttitude a;
    const auto q = QuaternionFromEuler(0.1, 0.2, 0.3);  // FRD/NED attitude of the vehicle
    for (std::size_t k = 0; k < 4; ++k) a.q()[k] = static_cast<float>(q[k]);
    attitude_.Publish(a);
    px4::SensorCombined s;
    s.timestamp(sensor_timestamp_us_ += 4000);  // PX4 stamps every sample (250 Hz here)
    s.gyro_rad({0.5F, 0.25F, -0.125F});
    s.accelerometer_m_s2({0.0F, 0.0F, -9.81F});
    sensors_.Publish(s);
    px4::VehicleOdometry o;
    o.pose_frame(1);
    o.position({0.0F, 0.0F, -2.0F});
    o.velocity_frame(1);
    o.velocity({0.0F, 0.0F, 0.4F});
    odometry_.Publish(o);
    px4::VehicleLandDetected l;
    l.landed(landed);
    land_.Publish(l);
    px4::VehicleControlMode m;
    m.flag_armed(armed);
    m.flag_control_offboard_enabled(offboard);
    mode_.Publish(m);
  }

  std::mutex mutex_;
  std::vector<px4::OffboardControlMode> heartbeats;
  std::vector<px4::VehicleAttitudeSetpoint> setpoints;
  std::vector<px4::VehicleCommand> commands;

 private:
  rt::TrafficCounters traffic_;
  rt::Subscription<px4::OffboardControlModePubSubType> offboard_;
  rt::Subscription<px4::VehicleAttitudeSetpointPubSubType> setpoints_;
  rt::Subscription<px4::VehicleCommandPubSubType> commands_;
  std::uint64_t sensor_timestamp_us_ = 0;
  rt::Publisher<px4::VehicleAttitudePubSubType> attitude_;
  rt::Publisher<px4::SensorCombinedPubSubType> sensors_;
  rt::Publisher<px4::VehicleOdometryPubSubType> odometry_;
  rt::Publisher<px4::VehicleLandDetectedPubSubType> land_;
  rt::Publisher<px4::VehicleControlModePubSubType> mode_;
};

template <class Pred>
bool WaitFor(Pred done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return done();
}

TEST(Px4Link, OffboardAttitudeControlAgainstALoopbackPx4) {
  rt::Node link_node("px4_link_test", flowindi::testing::TestNodeOptions("px4link", "udp"));
  rt::Node px4_node("px4_endpoint", flowindi::testing::TestNodeOptions("px4link", "udp"));
  const std::string ns = flowindi::testing::UniqueVehicle("px4");
  LoopbackPx4 px4(&px4_node.participant(), ns);
  Px4Options options;
  options.ros_namespace = ns;
  options.offboard_warmup_s = 0.3;
  options.command_repeat_s = 0.2;
  options.arm_on_engage = true;
  Px4Link link(&link_node.participant(), options);

  // GIVEN PX4 reporting attitude (0.1, 0.2, 0.3) FRD/NED, disarmed, not in offboard
  ASSERT_TRUE(WaitFor(
      [&] {
        px4.PublishTelemetry(false, false, false);
        ImuSample s[8];
        const std::size_t n = link.TakeImu(s);
        return n > 0 && std::abs(s[n - 1].attitude_rad[0] - 0.1) < 1e-6 &&
               link.State(MonotonicNowNs()).link_ok;
      },
      10.0));
  // THEN telemetry arrives in FlowINDI's frame: pitch and yaw change sign, rates q, r too
  ImuSample s;
  px4.PublishTelemetry(false, false, false);
  ASSERT_TRUE(WaitFor([&] { return link.TakeImu({&s, 1}) == 1; }, 2.0));
  EXPECT_NEAR(s.attitude_rad[0], 0.1, 1e-6);
  EXPECT_NEAR(s.attitude_rad[1], -0.2, 1e-6);
  EXPECT_NEAR(s.attitude_rad[2], -0.3, 1e-6);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro_radps[0]), 0.5F);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro_radps[1]), -0.25F);
  EXPECT_FLOAT_EQ(static_cast<float>(s.gyro_radps[2]), 0.125F);
  EXPECT_FLOAT_EQ(static_cast<float>(s.accel_mps2[2]), 9.81F);
  const AutopilotState st = link.State(MonotonicNowNs());
  EXPECT_NEAR(st.vertical_speed_mps, -0.4, 1e-6);
  EXPECT_NEAR(st.height_m, 2.0, 1e-6);
  EXPECT_FALSE(st.armed);

  // WHEN the controller flies: pitch 0.1 (nose down, thrust to +X), roll -0.05, thrust 0.6
  const auto fly_until = std::chrono::steady_clock::now() + std::chrono::milliseconds(900);
  while (std::chrono::steady_clock::now() < fly_until) {
    link.SendAttitudeThrust({0.1, -0.05, 0.6}, MonotonicNowNs());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  {
    std::lock_guard<std::mutex> lock(px4.mutex_);
    // THEN a heartbeat with attitude control accompanies every setpoint
    ASSERT_GT(px4.heartbeats.size(), 20U);
    for (const auto& h : px4.heartbeats) {
      EXPECT_TRUE(h.attitude());
      EXPECT_FALSE(h.position() || h.velocity() || h.acceleration() || h.body_rate() ||
                   h.thrust_and_torque() || h.direct_actuator());
    }
    // AND the setpoint is the FRD attitude (roll -0.05, pitch -0.1, yaw held at 0.3) with
    // thrust_body = [0, 0, -0.6]
    ASSERT_GT(px4.setpoints.size(), 20U);
    const auto& sp = px4.setpoints.back();
    double phi = 0, theta = 0, psi = 0;
    EulerFromQuaternion({sp.q_d()[0], sp.q_d()[1], sp.q_d()[2], sp.q_d()[3]}, &phi, &theta, &psi);
    EXPECT_NEAR(phi, -0.05, 1e-6);
    EXPECT_NEAR(theta, -0.1, 1e-6);
    EXPECT_NEAR(psi, 0.3, 1e-6);
    EXPECT_FLOAT_EQ(sp.roll_body(), -0.05F);
    EXPECT_FLOAT_EQ(sp.pitch_body(), -0.1F);
    EXPECT_EQ(sp.thrust_body()[0], 0.0F);
    EXPECT_EQ(sp.thrust_body()[2], -0.6F);
    // AND after the warm-up, offboard mode and arming are requested, and repeated while PX4
    // has not confirmed them
    int set_mode = 0;
    int arm = 0;
    for (const auto& c : px4.commands) {
      EXPECT_EQ(c.target_system(), 1);
      EXPECT_TRUE(c.from_external());
      if (c.command() == kPx4CmdDoSetMode) {
        ++set_mode;
        EXPECT_EQ(c.param1(), 1.0F);
        EXPECT_EQ(c.param2(), 6.0F);  // offboard
      }
      if (c.command() == kPx4CmdComponentArmDisarm && c.param1() == 1.0F) ++arm;
    }
    EXPECT_GE(set_mode, 2);
    EXPECT_GE(arm, 2);
    px4.commands.clear();
  }
  // WHEN PX4 confirms offboard and armed
  ASSERT_TRUE(WaitFor(
      [&] {
        px4.PublishTelemetry(true, true, false);
        return link.State(MonotonicNowNs()).armed;
      },
      5.0));
  {
    std::lock_guard<std::mutex> lock(px4.mutex_);
    px4.commands.clear();
  }
  for (int k = 0; k < 50; ++k) {
    link.SendAttitudeThrust({0.1, -0.05, 0.6}, MonotonicNowNs());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  {
    // THEN no more mode or arming commands
    std::lock_guard<std::mutex> lock(px4.mutex_);
    EXPECT_TRUE(px4.commands.empty());
  }
  // WHEN the motors must stop THEN a disarm, with zero-thrust setpoints kept streaming
  for (int k = 0; k < 30; ++k) {
    link.SendMotorsOff(MonotonicNowNs());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  {
    std::lock_guard<std::mutex> lock(px4.mutex_);
    ASSERT_FALSE(px4.commands.empty());
    EXPECT_EQ(px4.commands.front().command(), kPx4CmdComponentArmDisarm);
    EXPECT_EQ(px4.commands.front().param1(), 0.0F);
    EXPECT_EQ(px4.setpoints.back().thrust_body()[2], 0.0F);
    px4.commands.clear();
  }
  // WHEN released THEN PX4 is given position mode back, once
  link.Release(MonotonicNowNs());
  link.Release(MonotonicNowNs());
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(px4.mutex_);
        return !px4.commands.empty();
      },
      2.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::lock_guard<std::mutex> lock(px4.mutex_);
  ASSERT_EQ(px4.commands.size(), 1U);
  EXPECT_EQ(px4.commands[0].command(), kPx4CmdDoSetMode);
  EXPECT_EQ(px4.commands[0].param2(), kPx4MainModePosctl);
}

}  // namespace
}  // namespace flowindi::hal
