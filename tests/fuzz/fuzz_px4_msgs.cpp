// Fuzz target: PX4 telemetry as it arrives over the uXRCE-DDS bridge (hal/px4). The first byte
// picks the topic, the rest is the CDR payload (encapsulation header included) that Fast DDS
// hands to the generated type's deserialize() (wrapped as runtime/safe_type.h does for every
// subscription); a message that decodes goes to the link's
// telemetry handling. Checked: nothing crashes, and no NaN or infinity reaches the IMU samples
// or the autopilot state the hal acts on.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "flowindi/hal/px4_telemetry.h"
#include "flowindi/runtime/safe_type.h"
#include "px4_msgs/msg/SensorCombinedPubSubTypes.h"
#include "px4_msgs/msg/VehicleAttitudePubSubTypes.h"
#include "px4_msgs/msg/VehicleControlModePubSubTypes.h"
#include "px4_msgs/msg/VehicleLandDetectedPubSubTypes.h"
#include "px4_msgs/msg/VehicleOdometryPubSubTypes.h"

namespace px4 = px4_msgs::msg;

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

template <class PubSubType, class Message>
bool Decode(const std::uint8_t* data, std::size_t size, Message* m) {
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<std::uint32_t>(size);
  flowindi::runtime::SafeType<PubSubType> type;  // as the link's subscriptions register it
  return type.deserialize(&payload, m);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  flowindi::hal::Px4Telemetry telemetry;
  const std::uint8_t topic = data[0] % 5;
  ++data;
  --size;
  const std::int64_t now_ns = 1'000'000'000;
  switch (topic) {
    case 0: {
      px4::VehicleAttitude m;
      if (Decode<px4::VehicleAttitudePubSubType>(data, size, &m)) telemetry.OnAttitude(m, now_ns);
      break;
    }
    case 1: {
      px4::SensorCombined m;
      if (Decode<px4::SensorCombinedPubSubType>(data, size, &m)) {
        telemetry.OnSensors(m, now_ns);
        telemetry.OnSensors(m, now_ns + 1);  // the same sample again: refused
      }
      break;
    }
    case 2: {
      px4::VehicleOdometry m;
      if (Decode<px4::VehicleOdometryPubSubType>(data, size, &m)) telemetry.OnOdometry(m, now_ns);
      break;
    }
    case 3: {
      px4::VehicleLandDetected m;
      if (Decode<px4::VehicleLandDetectedPubSubType>(data, size, &m)) {
        telemetry.OnLandDetected(m, now_ns);
      }
      break;
    }
    default: {
      px4::VehicleControlMode m;
      if (Decode<px4::VehicleControlModePubSubType>(data, size, &m)) {
        telemetry.OnControlMode(m, now_ns);
      }
      break;
    }
  }
  flowindi::hal::ImuSample samples[4];
  const std::size_t n = telemetry.TakeImu(samples);
  Check(n <= 1);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      Check(std::isfinite(samples[i].gyro_radps[k]) && std::isfinite(samples[i].accel_mps2[k]));
    }
  }
  const flowindi::hal::AutopilotState state = telemetry.State(now_ns, 0.5);
  Check(!std::isinf(state.height_m) && !std::isinf(state.vertical_speed_mps));
  Check(std::isfinite(telemetry.heading_frd_rad()));
  return 0;
}
