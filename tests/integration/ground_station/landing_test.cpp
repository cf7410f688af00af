// The ground station end to end over DDS, every part its own process: the simulator
// (flowindi_simulation, the paper's numerical case, ideal flow, lockstep), the controller
// (flowindi_controller, the paper's G-dagger configuration), the recorder, and a scripted
// console that arms and commands the landing and waits for touchdown. The recorder's log is
// exported to CSV and the flight report must reproduce the paper's landing: touchdown, the
// height decaying with exponent theta_z*/c_z, divergence tracked, G-dagger following the truth,
// and both figures drawn.
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace rt = flowindi::runtime;
using flowindi::testing::Binary;
using flowindi::testing::JsonNumber;
using flowindi::testing::KeepForInspection;
using flowindi::testing::ReadFile;
using flowindi::testing::RunCommand;

namespace {

// The paper's controller (§IV): G-dagger identified directly, Kp = 1, gamma = 0.8.
constexpr const char* kControllerConfig = R"(
estimator: PROPOSED_INVERSE
dims: 3
gains { kp { x: 1 y: 1 z: 1 } }
rls { forgetting_factor: 0.8 excitation_radps2 { x: 0.02 y: 0.02 z: 0.02 } }
initial_estimate { height_m: 1.0 }
vehicle { mass_kg: 1.2 }
safety { height_source: IDENTIFIED low_height_shutdown_m: 0.04 }
)";

// The console's part: arm, land at the paper's divergence, wait for touchdown.
constexpr const char* kLandingScript = R"(# the paper's landing, commanded from the ground station
wait link timeout 60
arm
wait armed timeout 20
land -0.1
wait mode land timeout 20
wait mode touchdown timeout 180
)";

}  // namespace

TEST(GroundStationLanding, ScriptedConsoleLandsRecorderLogsReportReproducesTheFigures) {
  flowindi::testing::TempDir dir("gs_landing");
  const std::string vehicle = flowindi::testing::UniqueVehicle("gsland");
  const std::string domain = std::to_string(flowindi::testing::UniqueDomain());
  const std::vector<std::string> bus = {"--vehicle", vehicle,       "--domain",
                                        domain,      "--log-level", "warn"};
  const auto with_bus = [&](std::vector<std::string> args) {
    args.insert(args.end(), bus.begin(), bus.end());
    return args;
  };
  const std::string controller_config = dir.WriteFile("controller.pbtxt", kControllerConfig);
  const std::string script = dir.WriteFile("landing.txt", kLandingScript);
  const std::string log = dir.path() + "/landing.flog";

  // GIVEN the recorder, the controller and the simulator, each a process on one DDS domain
  flowindi::testing::CapturedOutput recorder_out, controller_out, simulation_out;
  rt::ProcessSpec recorder_spec;
  recorder_spec.executable = Binary("flowindi_recorder");
  recorder_spec.args =
      with_bus({"--output", log, "--exclude", "camera/bottom/image", "--stop-when-sim-finishes",
                "--embed-config", "controller=" + controller_config});
  rt::Subprocess recorder(recorder_spec, recorder_out.Handler());
  rt::ProcessSpec controller_spec;
  controller_spec.executable = Binary("flowindi_controller");
  // Lockstep: the controller runs on simulation time, as every node behind the simulator.
  controller_spec.args = with_bus({"--config", controller_config, "--sim-time"});
  rt::Subprocess controller(controller_spec, controller_out.Handler());
  rt::ProcessSpec simulation_spec;
  simulation_spec.executable = Binary("flowindi_simulation");
  simulation_spec.args =
      with_bus({"--scenario", "paper_numerical", "--ideal-flow", "--duration", "120"});
  rt::Subprocess simulation(simulation_spec, simulation_out.Handler());

  // WHEN the scripted console arms, commands the landing and waits for touchdown
  const auto console = RunCommand(Binary("flowindi_console"), with_bus({"--script", script}), 400);

  // THEN the console succeeds: the controller reported touchdown
  EXPECT_EQ(console.exit_status, 0) << console.out << console.err;
  EXPECT_NE(console.out.find("wait mode touchdown: reached after"), std::string::npos)
      << console.out;
  // AND the simulation ends after the touchdown, the recorder with it
  const auto simulation_status = simulation.Wait(std::chrono::seconds(300));
  EXPECT_EQ(simulation_status.value_or(-1), 0) << simulation_out.Get();
  const auto recorder_status = recorder.Wait(std::chrono::seconds(60));
  controller.Stop();
  ASSERT_EQ(recorder_status.value_or(-1), 0) << recorder_out.Get();
  const std::string counts = recorder_out.Get();
  EXPECT_NE(counts.find(" 0 samples lost"), std::string::npos) << counts;

  // AND the log exports to one CSV per topic
  const std::string csv = dir.path() + "/csv";
  const auto exported = RunCommand(Binary("flowindi_log_export"), {log, "--out", csv}, 300);
  ASSERT_EQ(exported.exit_status, 0) << exported.out << exported.err;
  for (const char* file : {"control_telemetry.csv", "sim_truth.csv", "flow_state.csv",
                           "control_command.csv", "control_setpoint.csv", "vehicle_status.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(csv + "/" + file)) << file;
  }
  EXPECT_TRUE(std::filesystem::exists(csv + "/configs/controller.pbtxt"));

  // AND the flight report reproduces the paper's landing
  const std::string out = dir.path() + "/report";
  const auto report = RunCommand(Binary("flowindi_report"),
                                 {csv, "--out", out, "--require-touchdown", "--max-exponent-error",
                                  "0.10", "--max-touchdown-speed", "0.5"},
                                 300);
  EXPECT_EQ(report.exit_status, 0) << report.out << report.err;
  // Keep the CSV files and the report for a person to look at (FLOWINDI_KEEP_REPORT=dir).
  KeepForInspection({csv, out});
  const std::string json = ReadFile(out + "/report.json");
  ASSERT_NE(json.find("\"landings\": ["), std::string::npos) << json;
  EXPECT_NEAR(JsonNumber(json, "theta_z_setpoint_radps"), -0.1, 1e-12);
  EXPECT_LT(JsonNumber(json, "exponent_error_fraction"), 0.10) << report.out;
  EXPECT_LT(JsonNumber(json, "touchdown_speed_mps"), 0.5) << report.out;
  EXPECT_GT(JsonNumber(json, "touchdown_duration_s"), 20.0) << report.out;  // ln(3/0.04)/0.1 = 43 s
  const std::regex rms(
      "\"tracking_rms_radps\": \\[\\s*([0-9.eE+-]+),\\s*([0-9.eE+-]+),\\s*([0-9.eE+-]+)");
  std::smatch match;
  ASSERT_TRUE(std::regex_search(json, match, rms)) << json;
  EXPECT_LT(std::stod(match[3]), 0.03) << "divergence tracking RMS, " << report.out;
  EXPECT_NE(json.find("\"matrix\": \"G-dagger\""), std::string::npos) << json;
  for (const char* png : {"landing.png", "three_column.png"}) {
    ASSERT_TRUE(std::filesystem::exists(out + "/" + png)) << png;
    EXPECT_GT(std::filesystem::file_size(out + "/" + png), 30000u) << png;
  }
  std::cout << report.out;
}
