// The launcher: runs the processes a launch file describes (deploy/launch/*.pbtxt), prefixes
// their output, applies each process's exit policy, and tears down cleanly: every process
// group stopped (SIGTERM, then SIGKILL after the grace period), orphans reaped, shared-memory
// segments of processes that died hard removed.
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "flowindi/config/launch.pb.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/logging.h"
#include "flowindi/runtime/process.h"

namespace flowindi::runtime {

struct LaunchOptions {
  std::map<std::string, std::string> variables;  // --set name=value
  std::string output_dir;                        // ${output_dir}; created if missing
  std::set<std::string> roles;                   // host roles to start; empty: all
  std::map<std::string, std::string> netns;      // host role -> network namespace
  std::optional<std::string> vehicle;
  std::optional<unsigned> domain_id;
  std::optional<std::string> profile;
  std::optional<std::string> discovery_server;
  std::optional<std::string> security_dir;
};

struct PlannedProcess {
  std::string name;
  std::string role;
  ProcessSpec spec;
  flowindi::config::LaunchProcess::OnExit on_exit = flowindi::config::LaunchProcess::STOP_ALL;
  unsigned max_restarts = 0;
  double restart_delay_s = 0.0;
  double start_delay_s = 0.0;
  // A component of a container process (LaunchProcess.container): the container's name, and
  // what it is given in there.
  std::string container;
  std::string component;               // "vision" for flowindi_vision
  std::string component_config;        // its config file, resolved; empty: its defaults
  std::vector<std::string> own_args;   // the entry's args, substituted
  std::string own_profile;             // its profile, substituted
  std::vector<unsigned> own_cpus;
};

struct LaunchPlan {
  std::string description;
  std::string output_dir;
  std::vector<PlannedProcess> processes;
  std::vector<PlannedProcess> after;
  double shutdown_grace_s = 5.0;
};

// Replaces every ${name} in `text`. Throws std::invalid_argument for an unknown or unclosed
// variable ("unknown variable ${scenari}").
std::string SubstituteVariables(std::string_view text,
                                const std::map<std::string, std::string>& variables);

// Resolves a launch file into the exact commands to run, running its setup command first (the
// variables it prints are defaults under options.variables). Throws ConfigError (naming file,
// line and column) for unknown variables, duplicate names, missing executables or config files,
// and with the setup command's message when it exits 2; std::runtime_error when it fails
// otherwise.
LaunchPlan BuildLaunchPlan(const flowindi::config::LaunchFile& file,
                           const ConfigLocations& locations, const std::string& launch_file_path,
                           const LaunchOptions& options);

// Names of the Fast DDS shared-memory files in /dev/shm (transport segments, their locks and
// data-sharing pools).
std::set<std::string> FastDdsShmFiles();

// Removes the Fast DDS shared-memory files that no live process maps or locks, among those
// not in `keep` (files that existed before the run, which may belong to someone else).
// Returns the names removed.
std::vector<std::string> RemoveOrphanedShm(const std::set<std::string>& keep);

class Launcher {
 public:
  explicit Launcher(LaunchPlan plan);
  // Runs the plan to its end; returns the run's exit status (0 success, 1 failure).
  int Run();

 private:
  struct Running;
  void Print(const std::string& name, const std::string& line, bool is_stderr);
  std::unique_ptr<Subprocess> Start(const PlannedProcess& process);
  void StopAll(std::vector<Running>& running);

  LaunchPlan plan_;
  Logger log_{"launch"};
  std::size_t name_width_ = 8;
};

}  // namespace flowindi::runtime
