// One command-line convention for every binary (DESIGN.md §11), on CLI11.
//
//   int main(int argc, char** argv) {
//     flowindi::runtime::NodeApp app("flowindi_controller", "INDI optical-flow controller");
//     app.RequireConfig();
//     return app.Run(argc, argv, [&] { ...; return flowindi::runtime::kExitOk; });
//   }
//
// Exit status: 0 success, 1 a run that failed, 2 bad usage or bad configuration.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "flowindi/config/node.pb.h"

namespace flowindi::runtime {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// A binary's command line. Nodes add the shared node options; tools use the plain form.
class CliApp {
 public:
  CliApp(std::string name, std::string description);
  virtual ~CliApp() = default;

  CLI::App& cli() { return app_; }
  const std::string& name() const { return name_; }

  // Parses the command line, then runs `body`. Maps ConfigError and std::invalid_argument to
  // exit 2 with the message on stderr, any other exception to exit 1. --help exits 0.
  int Run(int argc, char** argv, const std::function<int()>& body);

 protected:
  virtual void AfterParse() {}

 private:
  std::string name_;
  CLI::App app_;
};

// A node's command line: --config plus the NodeOptions overrides every node shares
// (--vehicle, --domain, --profile, --discovery-server, --log-level, --log-format, --sim-time,
// --security-dir, --security-role).
class NodeApp : public CliApp {
 public:
  NodeApp(std::string name, std::string description);

  // Makes --config mandatory (most nodes); otherwise built-in defaults are used without one.
  void RequireConfig();
  const std::string& config_path() const { return config_path_; }

  // Overlays the command-line overrides on options read from the config file, and validates
  // the result (throws ConfigError naming the option).
  flowindi::config::NodeOptions ResolveNodeOptions(
      const flowindi::config::NodeOptions& from_file) const;

 private:
  std::string config_path_;
  CLI::Option* config_option_ = nullptr;
  std::optional<std::string> vehicle_;
  std::optional<unsigned> domain_;
  std::optional<std::string> profile_;
  std::optional<std::string> discovery_server_;
  std::optional<std::string> log_level_;
  std::optional<std::string> log_format_;
  std::optional<std::string> security_dir_;
  std::optional<std::string> security_role_;
  bool sim_time_ = false;
};

// Validates NodeOptions (vehicle name, domain range, profile, log level) and applies the log
// settings. Throws std::invalid_argument with the field name first.
void ValidateNodeOptions(const flowindi::config::NodeOptions& options);

}  // namespace flowindi::runtime
