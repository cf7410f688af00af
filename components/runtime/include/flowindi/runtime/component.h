// Components: loadable units behind one interface, so that a launch file, not the component's
// code, decides the process boundaries (DESIGN.md §9; ROS 2 composable nodes, Cyber RT's
// components in one mainboard).
//
// A component is named ("vision") and loaded from its config file and the process's bus.
// `load` reads and checks the config (a ConfigError or std::invalid_argument: exit 2, before
// anything runs) and returns the component's run: it makes its Node on the bus, serves until
// shutdown is requested (shutdown.h), stops, and returns its exit status. A node binary runs
// one component in a process of its own (RunComponentMain). flowindi_container runs several in
// one process, each run on a thread of its own, on one DDS participant, with samples passed
// between them inside the process (local_bus.h); readers and writers outside the process see
// the same topics with the same QoS.
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "flowindi/config/node.pb.h"
#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/local_bus.h"

namespace flowindi::runtime {

class Participant;

// What the components of one process share: one participant and the in-process delivery.
class ProcessBus {
 public:
  explicit ProcessBus(std::string participant_name);
  ~ProcessBus();
  ProcessBus(const ProcessBus&) = delete;
  ProcessBus& operator=(const ProcessBus&) = delete;

  // The process's participant, made for the first node options asked with. A later node's
  // options must agree on domain, profile and discovery server: std::invalid_argument naming
  // the node and the field otherwise.
  std::shared_ptr<Participant> ParticipantFor(const flowindi::config::NodeOptions& options,
                                              const std::string& node_name);
  LocalBus& local() { return local_; }

 private:
  std::string participant_name_;
  std::mutex mutex_;
  flowindi::config::NodeOptions options_;  // of the first node
  std::string first_node_;
  std::shared_ptr<Participant> participant_;
  LocalBus local_;
};

struct ComponentContext {
  const NodeApp* app = nullptr;  // the command line: node-option overrides
  std::string config_path;       // the component's config file; empty: built-in defaults
  ProcessBus* bus = nullptr;     // the process's bus; nullptr: a process of its own
};

using ComponentRun = std::function<int()>;

struct ComponentSpec {
  std::string name;         // "vision": the name a container and a launch file use
  std::string binary;       // "flowindi_vision": the binary that runs it alone
  std::string description;  // its --help
  bool requires_config = false;
  std::function<ComponentRun(const ComponentContext&)> load;
};

// A node binary's main: installs the shutdown handling, parses the command line (NodeApp), and
// runs the one component in a process of its own.
int RunComponentMain(int argc, char** argv, const ComponentSpec& spec);

}  // namespace flowindi::runtime
