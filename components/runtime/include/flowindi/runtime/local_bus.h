// In-process delivery between the components of one process (composition, DESIGN.md §9).
//
// A sample published by one component reaches the subscriptions of the same topic in the same
// process as a const reference, on the publisher's thread, inside Publish(): no serialization,
// no copy, no hand-off to another thread. DDS still carries the sample to readers outside the
// process, so a recorder or another DDS implementation sees the same topics with the same QoS.
// The subscriptions of the process drop the DDS copies of their own process's samples: the
// components of a process share one participant, and its GUID prefix names the local writers
// (as ROS 2's rmw_fastrtps ignores local publications).
//
// Publisher and Subscription (pubsub.h) use it when their Node was made with a ProcessBus
// (component.h); nothing else needs to know. A subscription's callbacks still never run
// concurrently with each other. A chain of callbacks that publishes back to one of its own
// subscriptions would deadlock; the pipeline's topics flow one way (image, imu -> flow/raw ->
// flow/state -> control/command).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <typeindex>
#include <vector>

namespace flowindi::runtime {

struct SampleMeta;

class LocalBus {
 public:
  using Deliver = std::function<void(const void* sample, const SampleMeta& meta)>;

  // One subscription's end: delivered to until detached.
  class Target {
   public:
    Target(std::type_index type, Deliver deliver) : type_(type), deliver_(std::move(deliver)) {}

   private:
    friend class LocalBus;
    std::type_index type_;
    Deliver deliver_;
    std::mutex mutex_;  // held while delivering; Detach waits for a delivery under way
    bool attached_ = true;
  };

  // The subscriptions of one topic.
  class Channel {
   private:
    friend class LocalBus;
    std::mutex mutex_;
    std::shared_ptr<const std::vector<std::shared_ptr<Target>>> targets_ =
        std::make_shared<const std::vector<std::shared_ptr<Target>>>();
  };

  LocalBus() = default;
  LocalBus(const LocalBus&) = delete;
  LocalBus& operator=(const LocalBus&) = delete;

  // The channel of a DDS topic name, made on first use; valid as long as the bus.
  Channel* ChannelOf(const std::string& dds_topic);

  std::shared_ptr<Target> Attach(Channel* channel, std::type_index type, Deliver deliver);
  // After it returns the target is not called again and no call of it is under way.
  void Detach(Channel* channel, const std::shared_ptr<Target>& target);

  // Calls every attached target of the channel whose type is `type`; returns how many.
  std::size_t Publish(Channel* channel, std::type_index type, const void* sample,
                      const SampleMeta& meta) const;

  // The GUID prefix of the process's participant: writers with it are local.
  void SetLocalPrefix(const std::array<std::uint8_t, 12>& prefix);
  bool IsLocal(const std::uint8_t* guid_prefix) const;

 private:
  std::mutex mutex_;
  std::map<std::string, std::unique_ptr<Channel>> channels_;
  std::array<std::uint8_t, 12> local_prefix_{};
  bool has_prefix_ = false;
};

}  // namespace flowindi::runtime
