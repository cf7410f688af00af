#include <cmath>
#include <cstdio>
#include <iostream>
#include <stdexcept>

#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/logging.h"
#include "flowindi/runtime/participant.h"
#include "flowindi/runtime/topics.h"

// NodeApp and the node options' checks: the nodes' half of cli.h, which needs the topic names
// (and so DDS); CliApp, in cli.cpp, serves the tools that run without it.
namespace flowindi::runtime {

NodeApp::NodeApp(std::string name, std::string description)
    : CliApp(std::move(name), std::move(description)) {
  CLI::App& app = cli();
  config_option_ = app.add_option("-c,--config", config_path_,
                                  "Configuration file (protobuf text format, .pbtxt)")
                       ->check(CLI::ExistingFile);
  app.add_option("--vehicle", vehicle_, "Vehicle namespace; topics are rt/<vehicle>/<name>")
      ->group("Node options");
  app.add_option("--domain", domain_, "DDS domain id [0, 232]")->group("Node options");
  app.add_option("--profile", profile_,
                 "Fast DDS profile: shm (one host, real-time pipeline), shm_udp, udp, "
                 "discovery_client, secure (shm_udp with DDS Security), secure_udp, or an XML "
                 "file")
      ->group("Node options");
  app.add_option("--discovery-server", discovery_server_,
                 "Discovery server address:port (with --profile discovery_client)")
      ->group("Node options");
  app.add_option("--log-level", log_level_, "debug, info, warn or error")->group("Node options");
  app.add_option("--log-format", log_format_, "text or json")->group("Node options");
  app.add_flag("--sim-time", sim_time_, "Take time from sim/clock")->group("Node options");
  app.add_option("--security-dir", security_dir_,
                 "DDS Security folder (deploy/security/make-keys): authenticate, encrypt, and "
                 "keep to the role's topics")
      ->group("Node options");
  app.add_option("--security-role", security_role_,
                 "Role in the security folder (default: the node's name)")
      ->group("Node options");
}

void NodeApp::RequireConfig() {
  config_option_->required();
}

flowindi::config::NodeOptions NodeApp::ResolveNodeOptions(
    const flowindi::config::NodeOptions& from_file) const {
  flowindi::config::NodeOptions options = from_file;
  if (vehicle_) options.set_vehicle(*vehicle_);
  if (domain_) options.set_domain_id(*domain_);
  if (profile_) options.set_profile(*profile_);
  if (discovery_server_) options.set_discovery_server(*discovery_server_);
  if (log_level_) options.set_log_level(*log_level_);
  if (log_format_) options.set_log_format(*log_format_);
  if (sim_time_) options.set_use_sim_time(true);
  if (security_dir_) options.set_security_dir(*security_dir_);
  if (security_role_) options.set_security_role(*security_role_);
  try {
    ValidateNodeOptions(options);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("command line: ") + e.what());
  }
  return options;
}

void ValidateNodeOptions(const flowindi::config::NodeOptions& options) {
  try {
    ValidateVehicleNamespace(options.vehicle());
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("node.vehicle: ") + e.what());
  }
  if (options.domain_id() > 232) {
    throw std::invalid_argument("node.domain_id must be in [0, 232], got " +
                                std::to_string(options.domain_id()));
  }
  if (options.profile().empty()) {
    throw std::invalid_argument("node.profile must name a profile or an XML file");
  }
  if (options.profile() == "discovery_client" && options.discovery_server().empty()) {
    throw std::invalid_argument(
        "node.discovery_server must be set (address:port) with profile discovery_client");
  }
  if (IsSecureProfile(options.profile()) && options.security_dir().empty()) {
    throw std::invalid_argument("node.security_dir must be set (--security-dir DIR) with profile " +
                                options.profile() +
                                "; deploy/security/make-keys DIR makes the folder");
  }
  const double period = options.health_period_s();
  if (!(period >= 0.05 && period <= 60.0)) {
    throw std::invalid_argument("node.health_period_s must be in [0.05, 60], got " +
                                std::to_string(period));
  }
  try {
    SetLogLevel(ParseLogLevel(options.log_level()));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("node.log_level: ") + e.what());
  }
  try {
    SetLogFormat(ParseLogFormat(options.log_format()));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("node.log_format: ") + e.what());
  }
}

}  // namespace flowindi::runtime
