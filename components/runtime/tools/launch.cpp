// flowindi_launch: runs the processes of a launch file (deploy/launch/*.pbtxt) and supervises
// them until the run ends, then tears everything down cleanly.
#include "flowindi/runtime/launch.h"

#include <filesystem>
#include <iostream>

#include "flowindi/config/launch.pb.h"
#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/paths.h"
#include "flowindi/runtime/shutdown.h"

namespace {

namespace rt = flowindi::runtime;
namespace fs = std::filesystem;

// A launch file is a path, or a name in share/flowindi/launch ("landing" -> landing.pbtxt).
std::string ResolveLaunchFile(const std::string& name) {
  if (fs::is_regular_file(name)) return name;
  for (const std::string& candidate :
       {rt::ShareFile("launch/" + name), rt::ShareFile("launch/" + name + ".pbtxt")}) {
    if (fs::is_regular_file(candidate)) return candidate;
  }
  throw rt::ConfigError(name, 0, 0,
                        name + ": no such launch file (nor in " + rt::ShareFile("launch") + ")");
}

std::pair<std::string, std::string> SplitAssignment(const std::string& text,
                                                    const std::string& option) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw std::invalid_argument(option + " expects name=value, got '" + text + "'");
  }
  return {text.substr(0, eq), text.substr(eq + 1)};
}

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::CliApp app("flowindi_launch",
                 "Run the processes a launch file describes, prefix their output, apply each "
                 "one's exit policy (stop all, restart, ignore, complete), then tear down: "
                 "SIGTERM, SIGKILL after the grace period, no orphan processes, no leftover "
                 "shared memory.");
  std::string launch_name;
  std::vector<std::string> sets;
  std::vector<std::string> netns;
  std::vector<std::string> roles;
  rt::LaunchOptions options;
  bool dry_run = false;
  bool describe = false;
  std::string vehicle;
  std::string profile;
  std::string discovery_server;
  std::string security_dir;
  unsigned domain = 0;
  CLI::App& cli = app.cli();
  cli.add_option("launch_file", launch_name,
                 "Launch file: a path, or a name in share/flowindi/launch (e.g. landing)")
      ->required();
  cli.add_option("--set", sets, "Set a variable the launch file declares: name=value");
  cli.add_option("-o,--output", options.output_dir,
                 "Output folder (${output_dir}); default ./flowindi_out/<launch file name>");
  cli.add_option("--role", roles, "Start only the processes of these host roles")
      ->check(CLI::IsMember({"simulation", "vehicle", "ground_station"}));
  cli.add_option("--netns", netns, "Run a role's processes in a network namespace: role=netns");
  auto* vehicle_opt = cli.add_option("--vehicle", vehicle, "Override the vehicle namespace");
  auto* domain_opt =
      cli.add_option("--domain", domain, "Override the DDS domain id")->check(CLI::Range(0u, 232u));
  auto* profile_opt = cli.add_option("--profile", profile, "Override the Fast DDS profile");
  auto* ds_opt = cli.add_option("--discovery-server", discovery_server,
                                "Discovery server address:port for every node");
  auto* security_opt = cli.add_option(
      "--security-dir", security_dir,
      "DDS Security folder for the nodes on a secure profile (instead of the launch file's)");
  cli.add_flag("--dry-run", dry_run, "Print the commands and exit");
  cli.add_flag("--describe", describe, "Print the launch file's description and variables");

  return app.Run(argc, argv, [&] {
    for (const std::string& s : sets) options.variables.insert(SplitAssignment(s, "--set"));
    for (const std::string& n : netns) options.netns.insert(SplitAssignment(n, "--netns"));
    options.roles.insert(roles.begin(), roles.end());
    if (vehicle_opt->count() > 0) options.vehicle = vehicle;
    if (domain_opt->count() > 0) options.domain_id = domain;
    if (profile_opt->count() > 0) options.profile = profile;
    if (ds_opt->count() > 0) options.discovery_server = discovery_server;
    if (security_opt->count() > 0) options.security_dir = security_dir;

    const std::string path = ResolveLaunchFile(launch_name);
    auto file = rt::LoadConfigFile<flowindi::config::LaunchFile>(path);
    if (describe) {
      std::cout << path << "\n  " << file.message.description() << "\n";
      for (const auto& v : file.message.variable()) {
        std::cout << "  --set " << v.name() << "=<value>  (default '" << v.value() << "') "
                  << v.description() << "\n";
      }
      return rt::kExitOk;
    }
    const rt::LaunchPlan plan = rt::BuildLaunchPlan(file.message, file.locations, path, options);
    if (dry_run) {
      for (const auto* group : {&plan.processes, &plan.after}) {
        for (const rt::PlannedProcess& p : *group) {
          std::cout << p.name << " [" << p.role << "]:";
          for (const std::string& w : p.spec.wrapper) std::cout << ' ' << w;
          std::cout << ' ' << p.spec.executable;
          for (const std::string& a : p.spec.args) std::cout << ' ' << a;
          std::cout << '\n';
        }
      }
      return rt::kExitOk;
    }
    rt::Launcher launcher(plan);
    return launcher.Run();
  });
}
