// A generated PubSubType whose deserialize() cannot throw. The code fastddsgen 2.x writes
// catches only NotEnoughMemoryException; a payload whose encapsulation header is not a CDR one
// (first byte not 0) makes Fast CDR throw BadParamException out of it, through Fast DDS's DataReader and out of the node's
// take: one malformed datagram on the domain would end the process. Found by
// tests/fuzz/fuzz_px4_msgs (regressions/px4_msgs). Here such a payload is refused (false), as a
// truncated one is, and Fast DDS drops the sample.
#pragma once

#include <fastcdr/exceptions/Exception.h>
#include <fastdds/rtps/common/SerializedPayload.h>

namespace flowindi::runtime {

template <class PubSubType>
class SafeType final : public PubSubType {
 public:
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    try {
      return PubSubType::deserialize(payload, data);
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;
    }
  }
};

}  // namespace flowindi::runtime
