// flowindi_container: several components in one process (DESIGN.md §9, composition), e.g. the
// vision, the estimator and the controller as one vehicle process:
//
//   flowindi_container --component vision=vision.pbtxt --component estimator \
//       --component controller=controller_bebop.pbtxt --profile shm
//
// The components share one DDS participant; a sample one of them publishes reaches the others
// inside the process, as a reference on the publisher's thread (runtime/local_bus.h), and goes
// out on DDS for readers outside the process, with the topics and QoS of separate processes.
// Every configuration is read and checked before any component starts (exit 2 on an error);
// when one component ends or fails the others are stopped, and the first failure is the exit
// status.
#include <iostream>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "controller_component.h"
#include "estimator_component.h"
#include "flowindi/runtime/component.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/shutdown.h"
#include "vision_component.h"

namespace {

namespace rt = flowindi::runtime;

// The components this container can hold, by name.
const std::vector<const rt::ComponentSpec*>& KnownComponents() {
  static const std::vector<const rt::ComponentSpec*> known = {
      &flowindi::vision::VisionComponent(),
      &flowindi::estimator::EstimatorComponent(),
      &flowindi::controller::ControllerComponent(),
  };
  return known;
}

std::string KnownNames() {
  std::string names;
  for (const rt::ComponentSpec* spec : KnownComponents()) {
    names += (names.empty() ? "" : ", ") + spec->name;
  }
  return names;
}

struct Requested {
  const rt::ComponentSpec* spec = nullptr;
  std::string config_path;
};

// "name" or "name=config.pbtxt".
Requested ParseComponent(const std::string& text) {
  const std::size_t eq = text.find('=');
  const std::string name = text.substr(0, eq);
  Requested out;
  for (const rt::ComponentSpec* spec : KnownComponents()) {
    if (spec->name == name) out.spec = spec;
  }
  if (out.spec == nullptr) {
    throw std::invalid_argument("--component " + text + ": no component '" + name +
                                "' (known: " + KnownNames() + ")");
  }
  if (eq != std::string::npos) out.config_path = text.substr(eq + 1);
  if (out.spec->requires_config && out.config_path.empty()) {
    throw std::invalid_argument("--component " + text + ": the " + name +
                                " needs a config file (" + name + "=file.pbtxt)");
  }
  return out;
}

int RunAll(const rt::NodeApp& app, const std::string& name,
           const std::vector<std::string>& component_args) {
  std::vector<Requested> requested;
  std::map<std::string, bool> seen;
  for (const std::string& text : component_args) {
    requested.push_back(ParseComponent(text));
    if (seen[requested.back().spec->name]) {
      throw std::invalid_argument("--component " + requested.back().spec->name +
                                  " is given twice");
    }
    seen[requested.back().spec->name] = true;
  }
  rt::ProcessBus bus(name);
  // Every configuration is read and checked first: nothing starts on a bad one.
  std::vector<rt::ComponentRun> runs;
  for (const Requested& r : requested) {
    rt::ComponentContext context;
    context.app = &app;
    context.config_path = r.config_path;
    context.bus = &bus;
    runs.push_back(r.spec->load(context));
  }

  std::mutex mutex;
  int status = rt::kExitOk;
  const auto finish = [&](const std::string& component, int result, const std::string& error) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!error.empty()) std::cerr << app.name() << ": " << component << ": " << error << "\n";
    if (status == rt::kExitOk) status = result;
    // One component ended: the process ends, as separate processes with STOP_ALL would.
    rt::RequestShutdown();
  };
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    threads.emplace_back([&, i] {
      const std::string& component = requested[i].spec->name;
      try {
        finish(component, runs[i](), "");
      } catch (const rt::ConfigError& e) {
        finish(component, rt::kExitUsage, e.what());
      } catch (const std::invalid_argument& e) {
        finish(component, rt::kExitUsage, e.what());
      } catch (const std::exception& e) {
        finish(component, rt::kExitFailure, e.what());
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::NodeApp app("flowindi_container",
                  "Runs several components in one process (composition): one DDS participant, "
                  "samples passed between the components inside the process without "
                  "serialization, the same topics and QoS outside as separate processes. "
                  "Components: " +
                      KnownNames() +
                      ". The node options apply to every component, over each one's "
                      "config file.");
  std::vector<std::string> components;
  std::string name = "vehicle";
  app.cli()
      .add_option("--component", components,
                  "A component to run, as name=config.pbtxt (or name alone for its defaults); "
                  "repeat for each")
      ->required();
  app.cli().add_option("--name", name, "Participant name of the process")->capture_default_str();
  return app.Run(argc, argv, [&] {
    if (!app.config_path().empty()) {
      throw std::invalid_argument("--config: give each component its file with --component "
                                  "name=file.pbtxt");
    }
    return RunAll(app, name, components);
  });
}
