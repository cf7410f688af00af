// Writes the binary seeds of the fuzz corpora (tests/fuzz/corpus): valid PPRZLINK frames, CDR
// payloads of the PX4 and FlowINDI topic types as Fast DDS serialises them, and a small .flog.
// The text corpora (configs, IDL, console scripts) are copies of the repository's own files.
//   fuzz_make_seeds <corpus directory>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "flowindi/ground_station/log_file.h"
#include "flowindi/hal/pprzlink.h"
#include "flowindi/hal/px4_link.h"
#include "flowindi_msgs/idl_text.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "px4_msgs/msg/SensorCombinedPubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudePubSubTypes.h"
#include "px4_msgs/msg/VehicleControlModePubSubTypes.h"
#include "px4_msgs/msg/VehicleLandDetectedPubSubTypes.h"
#include "px4_msgs/msg/VehicleOdometryPubSubTypes.h"

namespace fs = std::filesystem;
namespace pprz = flowindi::hal::pprz;

namespace {

void Write(const fs::path& file, const std::vector<std::uint8_t>& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

// The CDR payload (encapsulation header included) of a message, after a selector byte.
template <class PubSubType, class Message>
std::vector<std::uint8_t> Cdr(std::uint8_t selector, Message m) {
  PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&m)());
  type.serialize(&m, &payload);
  std::vector<std::uint8_t> bytes{selector};
  bytes.insert(bytes.end(), payload.data, payload.data + payload.length);
  return bytes;
}

template <class Message>
std::vector<std::uint8_t> Frame(std::uint8_t class_id, std::uint8_t id, const Message& m) {
  std::uint8_t payload[pprz::kMaxPayload];
  const std::size_t n = pprz::Serialize(m, payload);
  pprz::Header h;
  h.source = 1;
  h.class_id = class_id;
  h.message_id = id;
  std::vector<std::uint8_t> frame(pprz::kMaxFrame);
  frame.resize(pprz::EncodeFrame(h, {payload, n}, frame));
  return frame;
}

std::uint8_t IndexOfType(std::string_view type_name) {
  const auto& sources = flowindi_msgs::AllIdlSources();
  for (std::size_t i = 0; i < sources.size(); ++i) {
    if (sources[i].type_name == type_name) return static_cast<std::uint8_t>(i);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "Usage: %s <corpus directory>\n", argv[0]);
    return 2;
  }
  const fs::path dir(argv[1]);

  pprz::Attitude attitude{0.1F, 0.2F, 0.3F};
  pprz::BodyRatesAccel rates{0.5F, -0.25F, 0.125F, 10, -20, -10045};
  pprz::RotorcraftFp fp{256, 512, 768, 5000, -5000, 100};
  pprz::Energy energy{50, 12.1F, 3.0F, 36.3F, 0.5F, 6.0F};
  const auto a = Frame(pprz::kClassTelemetry, pprz::kMsgAttitude, attitude);
  const auto b = Frame(pprz::kClassTelemetry, pprz::kMsgBodyRatesAccel, rates);
  Write(dir / "pprzlink/attitude", a);
  Write(dir / "pprzlink/body_rates_accel", b);
  Write(dir / "pprzlink/rotorcraft_fp", Frame(pprz::kClassTelemetry, pprz::kMsgRotorcraftFp, fp));
  Write(dir / "pprzlink/energy", Frame(pprz::kClassTelemetry, pprz::kMsgEnergy, energy));
  Write(dir / "pprzlink/desired_setpoint",
        Frame(pprz::kClassDatalink, pprz::kMsgDesiredSetpoint,
              pprz::DesiredSetpoint{1, pprz::kSetpointAttitudeThrust, 0.05F, -0.02F, 0.6F}));
  Write(dir / "pprzlink/emergency_cmd", Frame(pprz::kClassDatalink, pprz::kMsgEmergencyCmd,
                                              pprz::EmergencyCmd{1, pprz::kEmergencyLand}));
  std::vector<std::uint8_t> two = a;
  two.insert(two.end(), b.begin(), b.end());
  Write(dir / "pprzlink/two_frames", two);

  namespace px4 = px4_msgs::msg;
  px4::VehicleAttitude att;
  const auto q = flowindi::hal::QuaternionFromEuler(0.1, 0.2, 0.3);
  for (std::size_t k = 0; k < 4; ++k) att.q()[k] = static_cast<float>(q[k]);
  Write(dir / "px4_msgs/vehicle_attitude", Cdr<px4::VehicleAttitudePubSubType>(0, att));
  px4::SensorCombined s;
  s.timestamp(123456);
  s.gyro_rad({0.5F, 0.25F, -0.125F});
  s.accelerometer_m_s2({0.0F, 0.0F, -9.81F});
  Write(dir / "px4_msgs/sensor_combined", Cdr<px4::SensorCombinedPubSubType>(1, s));
  px4::VehicleOdometry o;
  o.pose_frame(1);
  o.position({0.0F, 0.0F, -2.0F});
  o.velocity_frame(1);
  o.velocity({0.0F, 0.0F, 0.4F});
  Write(dir / "px4_msgs/vehicle_odometry", Cdr<px4::VehicleOdometryPubSubType>(2, o));
  px4::VehicleLandDetected l;
  l.landed(true);
  Write(dir / "px4_msgs/vehicle_land_detected", Cdr<px4::VehicleLandDetectedPubSubType>(3, l));
  px4::VehicleControlMode m;
  m.flag_armed(true);
  m.flag_control_offboard_enabled(true);
  Write(dir / "px4_msgs/vehicle_control_mode", Cdr<px4::VehicleControlModePubSubType>(4, m));

  namespace msg = flowindi_msgs::msg;
  msg::Imu imu;
  imu.stamp_ns(1000);
  imu.gyro_radps({0.1, 0.2, 0.3});
  const auto imu_seed = Cdr<msg::ImuPubSubType>(IndexOfType("flowindi_msgs::msg::dds_::Imu_"), imu);
  Write(dir / "cdr/imu", imu_seed);
  msg::Health health;
  health.state(1);
  Write(dir / "cdr/health",
        Cdr<msg::HealthPubSubType>(IndexOfType("flowindi_msgs::msg::dds_::Health_"), health));
  msg::Setpoint setpoint;
  Write(dir / "cdr/setpoint",
        Cdr<msg::SetpointPubSubType>(IndexOfType("flowindi_msgs::msg::dds_::Setpoint_"), setpoint));
  const fs::path flog = dir / "flog/two_records.flog";
  fs::create_directories(flog.parent_path());
  fs::remove(flog);
  flowindi::log::LogHeader header;
  header.set_vehicle("mav1");
  auto* topic = header.add_topics();
  topic->set_name("imu");
  topic->set_index(0);
  topic->set_type_name("flowindi_msgs::msg::dds_::Imu_");
  auto* type = header.add_types();
  type->set_type_name("flowindi_msgs::msg::dds_::Imu_");
  type->set_idl(std::string(flowindi_msgs::IdlTextOf("flowindi_msgs::msg::dds_::Imu_")));
  flowindi::ground_station::LogWriter writer(flog.string(), header);
  for (int i = 0; i < 2; ++i) {
    flowindi::log::LogRecord record;
    record.set_topic_index(0);
    record.set_receive_time_ns(1000 + i);
    record.set_payload(std::string(imu_seed.begin() + 1, imu_seed.end()));
    writer.Write(record);
  }
  writer.Close();
  return 0;
}
