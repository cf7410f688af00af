// A malformed payload is refused, not thrown (runtime/safe_type.h): the regression test of the
// first crash the PX4 fuzzer found (tests/fuzz/regressions/px4_msgs/bad_encapsulation).
#include "flowindi/runtime/safe_type.h"

#include <cstring>
#include <vector>

#include <fastcdr/exceptions/Exception.h>
#include <gtest/gtest.h>

#include "flowindi_msgs/msg/ImuPubSubTypes.h"

namespace {

using ImuType = flowindi_msgs::msg::ImuPubSubType;

eprosima::fastrtps::rtps::SerializedPayload_t Payload(const std::vector<std::uint8_t>& bytes) {
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(bytes.size()));
  std::memcpy(payload.data, bytes.data(), bytes.size());
  payload.length = static_cast<std::uint32_t>(bytes.size());
  return payload;
}

TEST(SafeType, AnUnknownEncapsulationIsRefusedWhereTheGeneratedTypeThrows) {
  // GIVEN a payload whose encapsulation header starts with 03 (a DDS_CDR header's first byte is
  // 0), the bytes the fuzzer found
  std::vector<std::uint8_t> bytes = {0x03, 0x00, 0x00, 0x01};
  bytes.resize(4 + 200, 0x01);
  flowindi_msgs::msg::Imu imu;
  // WHEN the generated type decodes it, Fast CDR's BadParamException escapes
  auto generated = Payload(bytes);
  ImuType raw;
  EXPECT_THROW(raw.deserialize(&generated, &imu), eprosima::fastcdr::exception::Exception);
  // THEN the type every subscription registers refuses it instead
  auto wrapped = Payload(bytes);
  flowindi::runtime::SafeType<ImuType> safe;
  EXPECT_FALSE(safe.deserialize(&wrapped, &imu));
}

TEST(SafeType, AGoodPayloadStillDecodes) {
  // GIVEN an IMU sample serialised by the generated type
  flowindi_msgs::msg::Imu sent;
  sent.stamp_ns(123);
  sent.gyro_radps({0.5, -0.25, 0.125});
  ImuType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&sent)());
  ASSERT_TRUE(type.serialize(&sent, &payload));
  // WHEN the safe type decodes it THEN every field is back
  flowindi::runtime::SafeType<ImuType> safe;
  flowindi_msgs::msg::Imu received;
  ASSERT_TRUE(safe.deserialize(&payload, &received));
  EXPECT_EQ(received.stamp_ns(), 123);
  EXPECT_EQ(received.gyro_radps()[1], -0.25);
}

}  // namespace
