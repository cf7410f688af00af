#include "flowindi/runtime/local_bus.h"

#include <algorithm>
#include <cstring>

namespace flowindi::runtime {

LocalBus::Channel* LocalBus::ChannelOf(const std::string& dds_topic) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::unique_ptr<Channel>& channel = channels_[dds_topic];
  if (!channel) channel = std::make_unique<Channel>();
  return channel.get();
}

std::shared_ptr<LocalBus::Target> LocalBus::Attach(Channel* channel, std::type_index type,
                                                   Deliver deliver) {
  auto target = std::make_shared<Target>(type, std::move(deliver));
  std::lock_guard<std::mutex> lock(channel->mutex_);
  auto targets = std::make_shared<std::vector<std::shared_ptr<Target>>>(*channel->targets_);
  targets->push_back(target);
  channel->targets_ = std::move(targets);
  return target;
}

void LocalBus::Detach(Channel* channel, const std::shared_ptr<Target>& target) {
  {
    std::lock_guard<std::mutex> lock(channel->mutex_);
    auto targets = std::make_shared<std::vector<std::shared_ptr<Target>>>(*channel->targets_);
    targets->erase(std::remove(targets->begin(), targets->end(), target), targets->end());
    channel->targets_ = std::move(targets);
  }
  // A publisher may hold the old list: it finds the target detached.
  std::lock_guard<std::mutex> lock(target->mutex_);
  target->attached_ = false;
}

std::size_t LocalBus::Publish(Channel* channel, std::type_index type, const void* sample,
                              const SampleMeta& meta) const {
  std::shared_ptr<const std::vector<std::shared_ptr<Target>>> targets;
  {
    std::lock_guard<std::mutex> lock(channel->mutex_);
    targets = channel->targets_;
  }
  std::size_t delivered = 0;
  for (const std::shared_ptr<Target>& target : *targets) {
    if (target->type_ != type) continue;
    std::lock_guard<std::mutex> lock(target->mutex_);
    if (!target->attached_) continue;
    target->deliver_(sample, meta);
    ++delivered;
  }
  return delivered;
}

void LocalBus::SetLocalPrefix(const std::array<std::uint8_t, 12>& prefix) {
  std::lock_guard<std::mutex> lock(mutex_);
  local_prefix_ = prefix;
  has_prefix_ = true;
}

bool LocalBus::IsLocal(const std::uint8_t* guid_prefix) const {
  // Set once, before any endpoint exists.
  return has_prefix_ && std::memcmp(guid_prefix, local_prefix_.data(), local_prefix_.size()) == 0;
}

}  // namespace flowindi::runtime
