// A generated PubSubType whose deserialize() cannot throw. The code fastddsgen 2.x writes
// catches only NotEnoughMemoryException; a payload whose encapsulation header is not a CDR one
// (first byte not 0) makes Fast CDR throw BadParamException out of it, into Fast DDS's reader
// (found by tests/fuzz/fuzz_px4_msgs, input in tests/fuzz/regressions/px4_msgs). Here such a
// payload is refused (false), as a truncated one is, and Fast DDS drops the sample. The PX4
// link's subscriptions use it (PX4 is another system on the network); runtime/pubsub.h
// registering every type this way would cover FlowINDI's own topics too.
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
