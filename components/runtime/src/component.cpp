#include "flowindi/runtime/component.h"

#include <algorithm>
#include <array>
#include <stdexcept>

#include "flowindi/runtime/participant.h"
#include "flowindi/runtime/shutdown.h"

namespace flowindi::runtime {

ProcessBus::ProcessBus(std::string participant_name)
    : participant_name_(std::move(participant_name)) {}

ProcessBus::~ProcessBus() = default;

std::shared_ptr<Participant> ProcessBus::ParticipantFor(
    const flowindi::config::NodeOptions& options, const std::string& node_name) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!participant_) {
    participant_ = std::make_shared<Participant>(participant_name_, options);
    options_ = options;
    first_node_ = node_name;
    std::array<std::uint8_t, 12> prefix{};
    const auto& guid = participant_->get()->guid();
    std::copy(std::begin(guid.guidPrefix.value), std::end(guid.guidPrefix.value), prefix.begin());
    local_.SetLocalPrefix(prefix);
    return participant_;
  }
  const auto differs = [&](const std::string& field, const std::string& mine,
                           const std::string& first) {
    if (mine == first) return;
    throw std::invalid_argument("node." + field + " of " + node_name + " is '" + mine +
                                "', of " + first_node_ + " '" + first +
                                "': the components of one process share one participant");
  };
  differs("domain_id", std::to_string(options.domain_id()), std::to_string(options_.domain_id()));
  differs("profile", options.profile(), options_.profile());
  differs("discovery_server", options.discovery_server(), options_.discovery_server());
  return participant_;
}

int RunComponentMain(int argc, char** argv, const ComponentSpec& spec) {
  InstallShutdownHandling();
  NodeApp app(spec.binary, spec.description);
  if (spec.requires_config) app.RequireConfig();
  return app.Run(argc, argv, [&] {
    ComponentContext context;
    context.app = &app;
    context.config_path = app.config_path();
    return spec.load(context)();
  });
}

}  // namespace flowindi::runtime
