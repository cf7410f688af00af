// Bad telemetry at run time (issue 19): NaN, infinities, out-of-range values, a repeated or
// reordered IMU sample. Each is counted as rejected (the hal node adds it to health's faults)
// and changes nothing the hal acts on; the next good sample is used again.
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/hal/paparazzi_link.h"
#include "flowindi/hal/pprzlink.h"
#include "flowindi/hal/px4_link.h"
#include "flowindi/hal/px4_telemetry.h"
#include "px4_msgs/msg/SensorCombined.h"
#include "px4_msgs/msg/VehicleAttitude.h"
#include "px4_msgs/msg/VehicleOdometry.h"

namespace flowindi::hal {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr std::int64_t kNow_ns = 5'000'000'000;

px4_msgs::msg::SensorCombined Sensors(std::uint64_t timestamp_us, float gyro_x) {
  px4_msgs::msg::SensorCombined m;
  m.timestamp(timestamp_us);
  m.gyro_rad({gyro_x, 0.0F, 0.0F});
  m.accelerometer_m_s2({0.0F, 0.0F, -9.81F});
  return m;
}

TEST(Px4TelemetryBadValues, NonFiniteOrOutOfRangeImuIsRejectedAndTheNextGoodOneUsed) {
  Px4Telemetry t;
  // GIVEN one good sample
  ASSERT_TRUE(t.OnSensors(Sensors(1000, 0.1F), kNow_ns));
  // WHEN NaN, +inf and a 1000 rad/s rate arrive, then a good sample
  EXPECT_FALSE(t.OnSensors(Sensors(2000, kNaN), kNow_ns));
  EXPECT_FALSE(t.OnSensors(Sensors(3000, kInf), kNow_ns));
  EXPECT_FALSE(t.OnSensors(Sensors(4000, 1000.0F), kNow_ns));
  EXPECT_TRUE(t.OnSensors(Sensors(5000, 0.2F), kNow_ns));
  // THEN three are rejected, and only the two good samples reach the queue
  EXPECT_EQ(t.rejected(), 3u);
  EXPECT_EQ(t.received(), 2u);
  ImuSample s[8];
  ASSERT_EQ(t.TakeImu(s), 2u);
  EXPECT_DOUBLE_EQ(s[0].gyro_radps[0], static_cast<double>(0.1F));
  EXPECT_DOUBLE_EQ(s[1].gyro_radps[0], static_cast<double>(0.2F));
}

TEST(Px4TelemetryBadValues, RepeatedAndReorderedImuSamplesAreDropped) {
  Px4Telemetry t;
  // GIVEN samples stamped 1000 and 2000 us
  ASSERT_TRUE(t.OnSensors(Sensors(1000, 0.1F), kNow_ns));
  ASSERT_TRUE(t.OnSensors(Sensors(2000, 0.2F), kNow_ns));
  // WHEN 2000 comes again (a duplicate) and then 1500 (late: the clock went backwards)
  EXPECT_FALSE(t.OnSensors(Sensors(2000, 0.3F), kNow_ns));
  EXPECT_FALSE(t.OnSensors(Sensors(1500, 0.4F), kNow_ns));
  EXPECT_TRUE(t.OnSensors(Sensors(3000, 0.5F), kNow_ns));
  // THEN both are counted and neither is queued
  EXPECT_EQ(t.rejected(), 2u);
  ImuSample s[8];
  ASSERT_EQ(t.TakeImu(s), 3u);
  EXPECT_DOUBLE_EQ(s[2].gyro_radps[0], static_cast<double>(0.5F));
}

TEST(Px4TelemetryBadValues, AttitudeMustBeAFiniteUnitQuaternion) {
  Px4Telemetry t;
  px4_msgs::msg::VehicleAttitude good;
  const auto q = QuaternionFromEuler(0.0, 0.0, 0.5);
  for (std::size_t k = 0; k < 4; ++k) good.q()[k] = static_cast<float>(q[k]);
  ASSERT_TRUE(t.OnAttitude(good, kNow_ns));
  // WHEN a NaN quaternion, a zero quaternion and one of norm 2 arrive
  px4_msgs::msg::VehicleAttitude nan = good;
  nan.q()[1] = kNaN;
  px4_msgs::msg::VehicleAttitude zero;
  px4_msgs::msg::VehicleAttitude scaled = good;
  for (float& v : scaled.q()) v *= 2.0F;
  EXPECT_FALSE(t.OnAttitude(nan, kNow_ns));
  EXPECT_FALSE(t.OnAttitude(zero, kNow_ns));
  EXPECT_FALSE(t.OnAttitude(scaled, kNow_ns));
  // THEN the heading is still the good one's
  EXPECT_EQ(t.rejected(), 3u);
  EXPECT_NEAR(t.heading_frd_rad(), 0.5, 1e-6);
}

TEST(Px4TelemetryBadValues, OdometryNaNIsUnknownButInfinityIsAFault) {
  Px4Telemetry t;
  px4_msgs::msg::VehicleOdometry o;
  o.pose_frame(1);
  o.velocity_frame(1);
  o.position({0.0F, 0.0F, -2.0F});
  o.velocity({0.0F, 0.0F, 0.5F});
  ASSERT_TRUE(t.OnOdometry(o, kNow_ns));
  // WHEN PX4 sends NaN (its "not known") for the velocity
  o.velocity({kNaN, kNaN, kNaN});
  EXPECT_TRUE(t.OnOdometry(o, kNow_ns));
  // THEN nothing is counted and the height is still used, the last speed kept
  EXPECT_EQ(t.rejected(), 0u);
  EXPECT_NEAR(t.State(kNow_ns, 0.5).vertical_speed_mps, -0.5, 1e-6);
  // WHEN an infinite height arrives
  o.position({0.0F, 0.0F, -kInf});
  EXPECT_FALSE(t.OnOdometry(o, kNow_ns));
  // THEN it is a fault and the height stays 2 m
  EXPECT_EQ(t.rejected(), 1u);
  EXPECT_NEAR(t.State(kNow_ns, 0.5).height_m, 2.0, 1e-6);
}

std::vector<std::uint8_t> TelemetryFrame(std::uint8_t id, std::span<const std::uint8_t> payload) {
  pprz::Header h;
  h.source = 1;  // the aircraft
  h.class_id = pprz::kClassTelemetry;
  h.message_id = id;
  std::vector<std::uint8_t> frame(pprz::kMaxFrame);
  frame.resize(pprz::EncodeFrame(h, payload, frame));
  return frame;
}

template <class Message>
std::vector<std::uint8_t> Frame(std::uint8_t id, const Message& m) {
  std::uint8_t payload[pprz::kMaxPayload];
  return TelemetryFrame(id, {payload, pprz::Serialize(m, payload)});
}

PaparazziOptions LoopbackOptions() {
  PaparazziOptions o;
  o.listen_address = "127.0.0.1";
  o.listen_port = 0;
  o.aircraft_id = 1;
  return o;
}

TEST(PaparazziLinkBadValues, NonFiniteTelemetryIsCountedAndNotUsed) {
  PaparazziLink link(LoopbackOptions());
  // GIVEN a good attitude, rates and battery voltage
  link.Receive(Frame(pprz::kMsgAttitude, pprz::Attitude{0.1F, 0.0F, 0.0F}), kNow_ns);
  link.Receive(Frame(pprz::kMsgBodyRatesAccel, pprz::BodyRatesAccel{0.5F, 0, 0, 0, 0, 0}), kNow_ns);
  link.Receive(Frame(pprz::kMsgEnergy, pprz::Energy{50, 12.0F, 0, 0, 0, 0}), kNow_ns);
  // WHEN a NaN attitude, infinite rates and a NaN voltage follow, then good rates
  link.Receive(Frame(pprz::kMsgAttitude, pprz::Attitude{kNaN, 0.0F, 0.0F}), kNow_ns);
  link.Receive(Frame(pprz::kMsgBodyRatesAccel, pprz::BodyRatesAccel{kInf, 0, 0, 0, 0, 0}), kNow_ns);
  link.Receive(Frame(pprz::kMsgEnergy, pprz::Energy{50, kNaN, 0, 0, 0, 0}), kNow_ns);
  link.Receive(Frame(pprz::kMsgBodyRatesAccel, pprz::BodyRatesAccel{0.25F, 0, 0, 0, 0, 0}),
               kNow_ns);
  // THEN three are rejected, and the state and IMU carry the good values only
  EXPECT_EQ(link.counters().rejected, 3u);
  EXPECT_EQ(link.counters().received, 4u);
  EXPECT_DOUBLE_EQ(link.State(kNow_ns).battery_V, static_cast<double>(12.0F));
  ImuSample s[8];
  ASSERT_EQ(link.TakeImu(s), 2u);
  EXPECT_DOUBLE_EQ(s[1].gyro_radps[0], 0.25);
  EXPECT_NEAR(s[1].attitude_rad[0], 0.1, 1e-6);
}

TEST(PaparazziLinkBadValues, BrokenFramesAreReceiveErrorsAndTheStreamRecovers) {
  PaparazziLink link(LoopbackOptions());
  // GIVEN a frame with a corrupted checksum followed by a good one in one datagram
  std::vector<std::uint8_t> bad = Frame(pprz::kMsgAttitude, pprz::Attitude{0.1F, 0.2F, 0.3F});
  bad.back() ^= 0xFF;
  const std::vector<std::uint8_t> good =
      Frame(pprz::kMsgAttitude, pprz::Attitude{0.1F, 0.2F, 0.3F});
  bad.insert(bad.end(), good.begin(), good.end());
  link.Receive(bad, kNow_ns);
  // THEN one receive error, one frame used
  EXPECT_EQ(link.counters().receive_errors, 1u);
  EXPECT_EQ(link.counters().received, 1u);
  EXPECT_TRUE(link.State(kNow_ns).link_ok);
}

}  // namespace
}  // namespace flowindi::hal
