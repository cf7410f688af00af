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

}  // namespace
}  // namespace flowindi::runtime
