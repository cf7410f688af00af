// Fuzz target: the protobuf-text configuration loaders (runtime/config.h) and the conversions
// and range checks the nodes run on what they load. The first byte picks the file's message
// type, the rest is the file. Checked: nothing crashes, and a bad file is reported only as a
// ConfigError (syntax, unknown field) or std::invalid_argument (a range check), the two errors
// the nodes turn into exit code 2 with file:line:col.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "controller_config.h"
#include "estimator_config.h"
#include "flowindi/config/campaign.pb.h"
#include "flowindi/config/controller.pb.h"
#include "flowindi/config/estimator.pb.h"
#include "flowindi/config/ground_station.pb.h"
#include "flowindi/config/hal.pb.h"
#include "flowindi/config/launch.pb.h"
#include "flowindi/config/simulation.pb.h"
#include "flowindi/config/tools.pb.h"
#include "flowindi/config/vision.pb.h"
#include "flowindi/controller/params.h"
#include "flowindi/runtime/config.h"
#include "vision_config.h"

namespace cfg = flowindi::config;
namespace rt = flowindi::runtime;

namespace {

std::unique_ptr<google::protobuf::Message> MessageFor(std::uint8_t selector) {
  switch (selector % 11) {
    case 0: return std::make_unique<cfg::ControllerConfig>();
    case 1: return std::make_unique<cfg::EstimatorConfig>();
    case 2: return std::make_unique<cfg::VisionConfig>();
    case 3: return std::make_unique<cfg::HalConfig>();
    case 4: return std::make_unique<cfg::GroundStationConfig>();
    case 5: return std::make_unique<cfg::LaunchFile>();
    case 6: return std::make_unique<cfg::SimulationConfig>();
    case 7: return std::make_unique<cfg::CampaignConfig>();
    case 8: return std::make_unique<cfg::ControllerSimConfig>();
    case 9: return std::make_unique<cfg::SuccessCriteria>();
    default: return std::make_unique<cfg::HealthMonitorConfig>();
  }
}

// What the node does with a loaded file before it starts (each throws std::invalid_argument).
void Validate(const google::protobuf::Message& message) {
  if (const auto* c = dynamic_cast<const cfg::ControllerConfig*>(&message)) {
    flowindi::controller::ParamsFromConfig(*c).Validate();
  } else if (const auto* e = dynamic_cast<const cfg::EstimatorConfig*>(&message)) {
    flowindi::estimator::ToParams(*e).Validate();
  } else if (const auto* v = dynamic_cast<const cfg::VisionConfig*>(&message)) {
    flowindi::vision::ToParams(*v).Validate();
    flowindi::vision::ToNodeSettings(*v).Validate();
  } else if (const auto* s = dynamic_cast<const cfg::ControllerSimConfig*>(&message)) {
    flowindi::controller::ClosedLoopFromConfig(*s).Validate();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::unique_ptr<google::protobuf::Message> message = MessageFor(data[0]);
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  rt::ConfigLocations locations;
  try {
    rt::ParseTextConfig(text, "fuzz.pbtxt", message.get(), &locations);
  } catch (const rt::ConfigError&) {
    return 0;
  }
  try {
    Validate(*message);
  } catch (const std::invalid_argument& error) {
    // The node's path from a range check to a message that names the line.
    rt::LocateValidationError(*message, locations, "fuzz", error);
  }
  rt::ToTextFormat(*message);
  return 0;
}
