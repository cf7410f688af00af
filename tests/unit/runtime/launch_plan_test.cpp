#include <filesystem>
#include <stdexcept>

#include <gtest/gtest.h>

#include "flowindi/runtime/launch.h"
#include "test_support.h"

namespace flowindi::runtime {
namespace {

using flowindi::config::LaunchFile;

TEST(LaunchVariables, AreSubstitutedAndUnknownOnesAreErrors) {
  const std::map<std::string, std::string> vars = {{"vehicle", "mav1"}, {"out", "/tmp/x"}};
  EXPECT_EQ(SubstituteVariables("rt/${vehicle}/log to ${out}/a.log", vars),
            "rt/mav1/log to /tmp/x/a.log");
  EXPECT_EQ(SubstituteVariables("no variables $ here", vars), "no variables $ here");
  EXPECT_THROW(SubstituteVariables("${vehicel}", vars), std::invalid_argument);
  EXPECT_THROW(SubstituteVariables("${vehicle", vars), std::invalid_argument);
}

struct Parsed {
  LaunchFile file;
  ConfigLocations locations;
};

Parsed Parse(const std::string& text) {
  Parsed p;
  ParseTextConfig(text, "test.pbtxt", &p.file, &p.locations);
  return p;
}

TEST(LaunchPlan, PassesNodeOptionsConfigAndVariablesToEachProcess) {
  flowindi::testing::TempDir dir;
  dir.WriteFile("ctl.pbtxt", "node {}\n");
  const std::string launch_path = dir.WriteFile("run.pbtxt", "");
  const Parsed p = Parse(R"(
vehicle: "bebop" domain_id: 4 profile: "udp"
variable { name: "gamma" value: "0.8" }
process { name: "ctl" executable: "/bin/echo" config: "ctl.pbtxt" args: "--gamma=${gamma}"
          host_role: "vehicle" cpus: 0 }
process { name: "tool" executable: "/bin/echo" plain: true args: "${output_dir}/x"
          host_role: "ground_station" }
)");
  LaunchOptions options;
  options.variables["gamma"] = "0.95";
  options.output_dir = dir.path() + "/out";
  options.netns["ground_station"] = "gs";
  const LaunchPlan plan = BuildLaunchPlan(p.file, p.locations, launch_path, options);
  ASSERT_EQ(plan.processes.size(), 2u);
  const PlannedProcess& ctl = plan.processes[0];
  EXPECT_EQ(ctl.spec.executable, "/bin/echo");
  EXPECT_EQ(ctl.spec.args,
            (std::vector<std::string>{"--config", dir.path() + "/ctl.pbtxt", "--vehicle", "bebop",
                                      "--domain", "4", "--profile", "udp", "--gamma=0.95"}));
  EXPECT_TRUE(ctl.spec.wrapper.empty());
  EXPECT_EQ(ctl.spec.cpus, (std::vector<unsigned>{0}));
  const PlannedProcess& tool = plan.processes[1];
  EXPECT_EQ(tool.spec.args, (std::vector<std::string>{dir.path() + "/out/x"}));
  EXPECT_EQ(tool.spec.wrapper, (std::vector<std::string>{"ip", "netns", "exec", "gs"}));
  EXPECT_TRUE(tool.spec.cpus.empty());  // any CPU

  // Selecting a role starts only its processes.
  options.roles = {"ground_station"};
  const LaunchPlan gs = BuildLaunchPlan(p.file, p.locations, launch_path, options);
  ASSERT_EQ(gs.processes.size(), 1u);
  EXPECT_EQ(gs.processes[0].name, "tool");
}

TEST(LaunchPlan, RefusesWhatCannotRunWithThePositionInTheFile) {
  const auto error_of = [](const std::string& text) -> std::string {
    const Parsed p = Parse(text);
    try {
      BuildLaunchPlan(p.file, p.locations, "/tmp/test.pbtxt", {});
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(error_of("process { name: \"a\" executable: \"no_such_binary_anywhere\" }")
                .find("launch.process[0].executable: no executable 'no_such_binary_anywhere'"),
            std::string::npos);
  EXPECT_NE(error_of("process { name: \"a\" executable: \"/bin/true\" }\n"
                     "process { name: \"a\" executable: \"/bin/true\" }")
                .find("launch.process[1].name: 'a' is used twice at test.pbtxt:2:11"),
            std::string::npos);
  EXPECT_NE(error_of("process { name: \"a\" executable: \"/bin/true\" config: \"nope.pbtxt\" }")
                .find("launch.process[0].config: no config file 'nope.pbtxt'"),
            std::string::npos);
  EXPECT_NE(error_of("process { name: \"a\" executable: \"/bin/true\" host_role: \"moon\" }")
                .find("host_role: must be simulation, vehicle or ground_station"),
            std::string::npos);
  EXPECT_NE(error_of("process { name: \"a\" executable: \"/bin/true\" cpus: 4096 }")
                .find("launch.process[0].cpus: CPU 4096 does not exist: this host has CPUs 0.."),
            std::string::npos);
  EXPECT_NE(error_of("").find("no process to start"), std::string::npos);
}

TEST(LaunchPlan, PutsTheProcessesOfAContainerIntoItAsComponents) {
  // GIVEN a vision and a controller that name a container by a variable, and the container
  flowindi::testing::TempDir dir;
  dir.WriteFile("ctl.pbtxt", "node {}\n");
  const std::string container = dir.WriteFile("flowindi_container", "#!/bin/sh\n");
  std::filesystem::permissions(container, std::filesystem::perms::owner_exec,
                               std::filesystem::perm_options::add);
  const std::string launch_path = dir.WriteFile("run.pbtxt", "");
  const std::string text = R"(
variable { name: "container" value: "" }
process { name: "controller" executable: "/bin/flowindi_controller_stand_in" config: "ctl.pbtxt"
          container: "${container}" args: "--sim-time" }
process { name: "vision" executable: "/bin/flowindi_vision_stand_in" container: "${container}"
          args: "--sim-time" }
process { name: "vehicle" executable: ")" + container + R"(" args: "--sim-time" }
process { name: "sim" executable: "/bin/true" }
)";
  // Stand-ins for the two nodes (the executables must exist), named as nodes are.
  flowindi::testing::TempDir bin;
  std::string with_paths = text;
  for (const std::string name : {"flowindi_controller_stand_in", "flowindi_vision_stand_in"}) {
    const std::string path = bin.WriteFile(name, "#!/bin/sh\n");
    std::filesystem::permissions(path, std::filesystem::perms::owner_exec,
                                 std::filesystem::perm_options::add);
    with_paths.replace(with_paths.find("/bin/" + name), 5 + name.size(), path);
  }
  const Parsed p = Parse(with_paths);
  LaunchOptions options;
  options.output_dir = dir.path() + "/out";

  // WHEN it runs with no container: a process each, and the empty container is not run
  const LaunchPlan apart = BuildLaunchPlan(p.file, p.locations, launch_path, options);
  ASSERT_EQ(apart.processes.size(), 3u);
  EXPECT_EQ(apart.processes[0].name, "controller");
  EXPECT_EQ(apart.processes[1].name, "vision");
  EXPECT_EQ(apart.processes[2].name, "sim");

  // WHEN it runs with container=vehicle: one vehicle process holding both, each with its config
  options.variables["container"] = "vehicle";
  const LaunchPlan composed = BuildLaunchPlan(p.file, p.locations, launch_path, options);
  ASSERT_EQ(composed.processes.size(), 2u);
  EXPECT_EQ(composed.processes[0].name, "vehicle");
  EXPECT_EQ(composed.processes[0].spec.args,
            (std::vector<std::string>{"--vehicle", "mav1", "--domain", "0", "--profile",
                                      "shm_udp", "--sim-time", "--component",
                                      "controller_stand_in=" + dir.path() + "/ctl.pbtxt",
                                      "--component", "vision_stand_in"}));
  EXPECT_EQ(composed.processes[1].name, "sim");

  // AND a component whose args differ from its container's, or a container that is not there,
  // is refused with its place in the file
  const auto error_of = [&](const std::string& launch) -> std::string {
    const Parsed q = Parse(launch);
    try {
      BuildLaunchPlan(q.file, q.locations, launch_path, options);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "no error";
  };
  std::string other_args = with_paths;
  other_args.replace(other_args.rfind("args: \"--sim-time\" }"), 20, "}");
  EXPECT_NE(error_of(other_args).find("launch.process[0].args: 'controller' runs in 'vehicle': "
                                      "its args must be the container's"),
            std::string::npos)
      << error_of(other_args);
  std::string no_container = with_paths;
  no_container.replace(no_container.find("name: \"vehicle\""), 15, "name: \"other\"");
  EXPECT_NE(error_of(no_container)
                .find("launch.process[0].container: no flowindi_container process 'vehicle'"),
            std::string::npos)
      << error_of(no_container);
}

}  // namespace
}  // namespace flowindi::runtime
