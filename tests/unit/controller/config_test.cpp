// ControllerConfig (protobuf text) to the core's Params: documented defaults, the shipped
// configs, errors that name the file, line and column, and the binaries' behaviour on them.
#include "flowindi/runtime/config.h"

#include <algorithm>
#include <fstream>

#include <gtest/gtest.h>

#include "controller_config.h"
#include "test_support.h"

namespace {

using flowindi::config::ControllerConfig;
using flowindi::config::ControllerSimConfig;
using flowindi::controller::ClosedLoop;
using flowindi::controller::ClosedLoopFromConfig;
using flowindi::controller::ControllerParams;
using flowindi::controller::HeightSource;
using flowindi::controller::Law;
using flowindi::controller::PaperSimulation;
using flowindi::controller::PaperSimulationBaseline;
using flowindi::controller::ParamsFromConfig;
using flowindi::controller::Variant;
using flowindi::testing::Binary;
using flowindi::testing::RunCommand;
using flowindi::testing::SourceDir;
using flowindi::testing::TempDir;

TEST(ControllerConfig, AnEmptyFileGivesTheCoreDefaults) {
  // The proto's documented defaults and the core's must be the same numbers.
  const ControllerParams from_file = ParamsFromConfig(ControllerConfig{});
  const ControllerParams core;
  EXPECT_EQ(from_file.estimator, core.estimator);
  EXPECT_EQ(from_file.dims, core.dims);
  EXPECT_EQ(from_file.gains.kp, core.gains.kp);
  EXPECT_EQ(from_file.gains.ki, core.gains.ki);
  EXPECT_EQ(from_file.gains.kd, core.gains.kd);
  EXPECT_EQ(from_file.gains.integral_limit_rad, core.gains.integral_limit_rad);
  EXPECT_EQ(from_file.rls.forgetting_factor, core.rls.forgetting_factor);
  EXPECT_EQ(from_file.rls.initial_covariance, core.rls.initial_covariance);
  EXPECT_EQ(from_file.rls.min_covariance_trace, core.rls.min_covariance_trace);
  EXPECT_EQ(from_file.rls.max_covariance_trace, core.rls.max_covariance_trace);
  EXPECT_EQ(from_file.rls.min_flow_rate_step_radps2, core.rls.min_flow_rate_step_radps2);
  EXPECT_EQ(from_file.rls.min_command_step, core.rls.min_command_step);
  EXPECT_EQ(from_file.rls.max_condition_number, core.rls.max_condition_number);
  EXPECT_EQ(from_file.rls.excitation_radps2, core.rls.excitation_radps2);
  EXPECT_EQ(from_file.rls.excitation_instrument, core.rls.excitation_instrument);
  EXPECT_EQ(from_file.initial_estimate.height_m, core.initial_estimate.height_m);
  EXPECT_FALSE(from_file.initial_estimate.use_diagonal);
  EXPECT_EQ(from_file.limits.max_pitch_rad, core.limits.max_pitch_rad);
  EXPECT_EQ(from_file.limits.max_roll_rad, core.limits.max_roll_rad);
  EXPECT_EQ(from_file.limits.min_thrust_N, core.limits.min_thrust_N);
  EXPECT_EQ(from_file.limits.max_thrust_N, core.limits.max_thrust_N);
  EXPECT_EQ(from_file.vehicle.mass_kg, core.vehicle.mass_kg);
  EXPECT_EQ(from_file.vehicle.hover_thrust_N, core.vehicle.hover_thrust_N);
  EXPECT_EQ(from_file.vehicle.flow_scale, core.vehicle.flow_scale);
  EXPECT_EQ(from_file.safety.max_setpoint_radps, core.safety.max_setpoint_radps);
  EXPECT_EQ(from_file.safety.max_input_age_s, core.safety.max_input_age_s);
  EXPECT_EQ(from_file.safety.max_sample_gap_s, core.safety.max_sample_gap_s);
  EXPECT_EQ(from_file.safety.fault_failsafe_timeout_s, core.safety.fault_failsafe_timeout_s);
  EXPECT_EQ(from_file.safety.frozen_sample_limit, core.safety.frozen_sample_limit);
  EXPECT_EQ(from_file.safety.height_source, core.safety.height_source);
  EXPECT_EQ(from_file.safety.low_height_shutdown_m, core.safety.low_height_shutdown_m);
  EXPECT_EQ(from_file.safety.low_height_confirm_samples, core.safety.low_height_confirm_samples);
  EXPECT_EQ(from_file.safety.touchdown_disarm_delay_s, core.safety.touchdown_disarm_delay_s);
  EXPECT_EQ(from_file.safety.final_approach_height_m, core.safety.final_approach_height_m);
  EXPECT_EQ(from_file.safety.final_approach_flow_loss_height_m,
            core.safety.final_approach_flow_loss_height_m);
  EXPECT_EQ(from_file.safety.final_approach_thrust_deficit,
            core.safety.final_approach_thrust_deficit);
  EXPECT_EQ(from_file.safety.final_approach_timeout_s, core.safety.final_approach_timeout_s);
  EXPECT_EQ(from_file.sync.cutoff_hz, core.sync.cutoff_hz);
  EXPECT_EQ(from_file.law, core.law);
  EXPECT_EQ(from_file.flow_pid.kp, core.flow_pid.kp);
  EXPECT_EQ(from_file.flow_pid.ki, core.flow_pid.ki);
  EXPECT_EQ(from_file.flow_pid.kd, core.flow_pid.kd);
  EXPECT_EQ(from_file.flow_pid.integral_limit_rad, core.flow_pid.integral_limit_rad);
  const auto& adaptive = from_file.adaptive_gain;
  EXPECT_EQ(adaptive.gains.kp, core.adaptive_gain.gains.kp);
  EXPECT_EQ(adaptive.gains.ki, core.adaptive_gain.gains.ki);
  EXPECT_EQ(adaptive.gains.kd, core.adaptive_gain.gains.kd);
  EXPECT_EQ(adaptive.gains.integral_limit_rad, core.adaptive_gain.gains.integral_limit_rad);
  EXPECT_EQ(adaptive.excitation_radps2, core.adaptive_gain.excitation_radps2);
  EXPECT_EQ(adaptive.excitation_hold_steps, core.adaptive_gain.excitation_hold_steps);
  EXPECT_EQ(adaptive.forgetting_factor, core.adaptive_gain.forgetting_factor);
  EXPECT_EQ(adaptive.correction_gain, core.adaptive_gain.correction_gain);
  EXPECT_EQ(adaptive.max_correction_step, core.adaptive_gain.max_correction_step);
  EXPECT_EQ(adaptive.min_height_m, core.adaptive_gain.min_height_m);
  EXPECT_EQ(adaptive.max_height_m, core.adaptive_gain.max_height_m);
  EXPECT_NO_THROW(from_file.Validate());
}

TEST(ControllerConfig, AVectorKeepsTheDefaultsOfTheComponentsItLeavesOut) {
  ControllerConfig config;
  flowindi::runtime::ParseTextConfig("gains { kp { z: 2.5 } }\nsafety { height_source: SONAR }",
                                     "inline.pbtxt", &config);
  const ControllerParams params = ParamsFromConfig(config);
  EXPECT_EQ(params.gains.kp, Eigen::Vector3d(1.0, 1.0, 2.5));
  EXPECT_EQ(params.safety.height_source, HeightSource::kSonar);
}

TEST(ControllerConfig, TheShippedConfigsAreValid) {
  for (const char* name : {"controller.pbtxt", "controller_bebop.pbtxt"}) {
    SCOPED_TRACE(name);
    ControllerConfig config;
    flowindi::runtime::LoadTextConfig(SourceDir() + "/deploy/config/" + name, &config);
    const ControllerParams params = ParamsFromConfig(config);
    EXPECT_NO_THROW(params.Validate());
    EXPECT_EQ(params.estimator, Variant::kProposedInverse);
  }
}

TEST(ControllerConfig, TheShippedBaselineConfigsAreValidAndNameTheirLaw) {
  // GIVEN the baselines' configs beside the INDI ones they are compared with
  const std::pair<const char*, Law> configs[] = {
      {"controller_bebop_flow_pid.pbtxt", Law::kFlowPid},
      {"controller_bebop_adaptive_gain.pbtxt", Law::kAdaptiveGain},
      {"controller_bebop_lateral_flow_pid.pbtxt", Law::kFlowPid},
      {"controller_bebop_lateral_adaptive_gain.pbtxt", Law::kAdaptiveGain},
      {"controller_paper_ideal_flow_pid.pbtxt", Law::kFlowPid},
      {"controller_paper_ideal_adaptive_gain.pbtxt", Law::kAdaptiveGain},
  };
  for (const auto& [name, law] : configs) {
    SCOPED_TRACE(name);
    ControllerConfig config;
    flowindi::runtime::LoadTextConfig(SourceDir() + "/deploy/config/" + name, &config);
    const ControllerParams params = ParamsFromConfig(config);
    // THEN each is valid and flies its law, the fixed-gain one without an identified height
    EXPECT_NO_THROW(params.Validate());
    EXPECT_EQ(params.law, law);
    if (law == Law::kFlowPid) {
      EXPECT_NE(params.safety.height_source, HeightSource::kIdentified);
    }
  }
  // AND the paper case's FLOW_PID config carries the block's defaults, the built-in tuning
  ControllerConfig paper;
  flowindi::runtime::LoadTextConfig(
      SourceDir() + "/deploy/config/controller_paper_ideal_flow_pid.pbtxt", &paper);
  const ControllerParams built_in = PaperSimulationBaseline(Law::kFlowPid).controller;
  EXPECT_EQ(ParamsFromConfig(paper).flow_pid.kp, built_in.flow_pid.kp);
  EXPECT_EQ(ParamsFromConfig(paper).flow_pid.ki, built_in.flow_pid.ki);
  // AND the paper case's ADAPTIVE_GAIN config the built-in gains and excitation
  ControllerConfig adaptive;
  flowindi::runtime::LoadTextConfig(
      SourceDir() + "/deploy/config/controller_paper_ideal_adaptive_gain.pbtxt", &adaptive);
  const ControllerParams adaptive_built_in = PaperSimulationBaseline(Law::kAdaptiveGain).controller;
  EXPECT_EQ(ParamsFromConfig(adaptive).adaptive_gain.gains.kp,
            adaptive_built_in.adaptive_gain.gains.kp);
  EXPECT_EQ(ParamsFromConfig(adaptive).adaptive_gain.gains.ki,
            adaptive_built_in.adaptive_gain.gains.ki);
  EXPECT_EQ(ParamsFromConfig(adaptive).adaptive_gain.excitation_radps2,
            adaptive_built_in.adaptive_gain.excitation_radps2);
}

TEST(ControllerConfig, AFixedGainPidRefusesTheIdentifiedHeightAtItsPosition) {
  // GIVEN law FLOW_PID with the identified height source, which it cannot provide
  TempDir dir;
  const std::string path = dir.WriteFile(
      "controller.pbtxt", "law: FLOW_PID\ndims: 1\nsafety {\n  height_source: IDENTIFIED\n}\n");
  ControllerConfig config;
  flowindi::runtime::ConfigLocations locations;
  flowindi::runtime::LoadTextConfig(path, &config, &locations);
  // THEN the config is refused, naming the field, its position and what to set instead
  try {
    ParamsFromConfig(config).Validate();
    FAIL() << "accepted FLOW_PID with the identified height";
  } catch (const std::invalid_argument& error) {
    const std::string located =
        flowindi::runtime::LocateValidationError(config, locations, "controller", error).what();
    EXPECT_EQ(located.rfind("controller.safety.height_source IDENTIFIED is not available with law "
                            "FLOW_PID",
                            0),
              0u)
        << located;
    EXPECT_NE(located.find("set SONAR"), std::string::npos) << located;
    EXPECT_NE(located.find(path + ":4:3"), std::string::npos) << located;
  }
  // AND with SONAR it is accepted
  config.mutable_safety()->set_height_source(flowindi::config::ControllerSafety::SONAR);
  EXPECT_NO_THROW(ParamsFromConfig(config).Validate());
}

TEST(ControllerConfig, TheShippedPaperCaseIsTheBuiltInOne) {
  // GIVEN deploy/config/controller_sim_paper.pbtxt and the built-in PaperSimulation()
  ControllerSimConfig config;
  flowindi::runtime::LoadTextConfig(SourceDir() + "/deploy/config/controller_sim_paper.pbtxt",
                                    &config);
  const auto from_file = ClosedLoopFromConfig(config);
  const auto built_in = PaperSimulation(Variant::kProposedInverse);
  // WHEN both are flown THEN they are the same run, to the last bit
  const auto a = ClosedLoop(from_file).Run();
  const auto b = ClosedLoop(built_in).Run();
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.fitted_exponent_per_s, b.fitted_exponent_per_s);
  EXPECT_EQ(a.touchdown_time_s, b.touchdown_time_s);
  EXPECT_EQ(a.inverse_diagonal_rms_relative_error, b.inverse_diagonal_rms_relative_error);
}

TEST(ControllerConfig, ARangeErrorNamesTheFieldAndItsPosition) {
  TempDir dir;
  const std::string path =
      dir.WriteFile("controller.pbtxt", "dims: 3\nrls {\n  forgetting_factor: 1.3\n}\n");
  ControllerConfig config;
  flowindi::runtime::ConfigLocations locations;
  flowindi::runtime::LoadTextConfig(path, &config, &locations);
  const ControllerParams params = ParamsFromConfig(config);
  try {
    params.Validate();
    FAIL() << "accepted gamma = 1.3";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "rls.forgetting_factor must be in (0, 1], got 1.3");
    const auto located =
        flowindi::runtime::LocateValidationError(config, locations, "controller", error);
    EXPECT_EQ(std::string(located.what()),
              "controller.rls.forgetting_factor must be in (0, 1], got 1.3 at " + path + ":3:3");
  }
}

TEST(ControllerConfig, EveryRangeIsChecked) {
  // One bad value per group, each refused with its own path.
  const std::pair<const char*, const char*> cases[] = {
      {"dims: 2", "dims must be"},
      {"estimator: ESTIMATOR_UNSPECIFIED", "estimator must be"},
      {"gains { kp { y: -1 } }", "gains.kp.y must be"},
      {"gains { kd { z: 10 } }", "gains.kd.z must be"},
      {"rls { initial_covariance: 0 }", "rls.initial_covariance must be"},
      {"rls { min_covariance_trace: 1e7 }", "rls.min_covariance_trace must be"},
      {"rls { excitation_radps2 { x: -0.1 } }", "rls.excitation_radps2.x must be"},
      {"rls { max_condition_number: 1 }", "rls.max_condition_number must be"},
      {"initial_estimate { effectiveness_inverse_diagonal { x: 0 y: 1 z: 1 } }",
       "initial_estimate.effectiveness_inverse_diagonal.x must be"},
      {"limits { max_pitch_rad: 2 }", "limits.max_pitch_rad must be"},
      {"limits { max_thrust_N: 10 }", "limits.max_thrust_N must leave the hover thrust"},
      {"vehicle { mass_kg: 0 }", "vehicle.mass_kg must be"},
      {"vehicle { flow_scale { z: 0 } }", "vehicle.flow_scale.z must be"},
      {"safety { max_input_age_s: 0 }", "safety.max_input_age_s must be"},
      {"safety { frozen_sample_limit: 1 }", "safety.frozen_sample_limit must be"},
      {"safety { height_source: HEIGHT_SOURCE_UNSPECIFIED }", "safety.height_source must be"},
      {"safety { low_height_confirm_samples: 0 }", "safety.low_height_confirm_samples must be"},
      {"safety { final_approach_flow_loss_height_m: -0.1 }",
       "safety.final_approach_flow_loss_height_m must be"},
      {"sync { cutoff_hz { z: -3 } }", "sync.cutoff_hz.z must be"},
      {"law: LAW_UNSPECIFIED", "law must be"},
      {"law: FLOW_PID", "safety.height_source IDENTIFIED is not available with law FLOW_PID"},
      {"flow_pid { kp { z: -1 } }", "flow_pid.kp.z must be"},
      {"flow_pid { integral_limit_rad { x: 0 } }", "flow_pid.integral_limit_rad.x must be"},
      {"adaptive_gain { gains { kd { z: 10 } } }", "adaptive_gain.gains.kd.z must be"},
      {"adaptive_gain { excitation_radps2: -1 }", "adaptive_gain.excitation_radps2 must be"},
      {"adaptive_gain { forgetting_factor: 1 }", "adaptive_gain.forgetting_factor must be"},
      {"adaptive_gain { correction_gain: 0 }", "adaptive_gain.correction_gain must be"},
      {"adaptive_gain { max_correction_step: 1 }", "adaptive_gain.max_correction_step must be"},
      {"adaptive_gain { min_height_m: 200 }", "adaptive_gain.min_height_m must be"},
      {"law: ADAPTIVE_GAIN initial_estimate { effectiveness_inverse_diagonal { x: 1 y: -1 z: -1 } }",
       "initial_estimate.effectiveness_inverse_diagonal.z must be > 0 with law ADAPTIVE_GAIN"},
  };
  for (const auto& [text, expected] : cases) {
    SCOPED_TRACE(text);
    ControllerConfig config;
    flowindi::runtime::ParseTextConfig(text, "inline.pbtxt", &config);
    try {
      ParamsFromConfig(config).Validate();
      ADD_FAILURE() << "accepted";
    } catch (const std::invalid_argument& error) {
      EXPECT_EQ(std::string(error.what()).rfind(expected, 0), 0u) << error.what();
    }
  }
}

TEST(ControllerBinary, AnOutOfRangeValueExitsTwoNamingFileLineAndColumn) {
  TempDir dir;
  const std::string path = dir.WriteFile(
      "controller.pbtxt", "node { vehicle: \"cfg_test\" }\nlimits {\n  max_pitch_rad: 3.0\n}\n");
  const auto result = RunCommand(Binary("flowindi_controller"), {"--config", path}, 30.0);
  EXPECT_EQ(result.exit_status, 2) << result.err;
  EXPECT_NE(result.err.find("controller.limits.max_pitch_rad must be in (0, 1.2], got 3 at " +
                            path + ":3:3"),
            std::string::npos)
      << result.err;
}

TEST(ControllerBinary, AMisspeltFieldExitsTwoNamingFileLineAndColumn) {
  TempDir dir;
  const std::string path = dir.WriteFile("controller.pbtxt", "rls {\n  forgeting_factor: 0.9\n}\n");
  const auto result = RunCommand(Binary("flowindi_controller"), {"--config", path}, 30.0);
  EXPECT_EQ(result.exit_status, 2);
  EXPECT_NE(result.err.find(path + ":2:3"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("forgeting_factor"), std::string::npos) << result.err;
}

TEST(ControllerBinary, TheNodeNeedsAConfig) {
  const auto result = RunCommand(Binary("flowindi_controller"), {}, 30.0);
  EXPECT_EQ(result.exit_status, 2);
  EXPECT_NE(result.err.find("--config"), std::string::npos) << result.err;
}

TEST(ControllerSimBinary, RunsThePaperCaseByDefaultAndWritesCsv) {
  TempDir dir;
  const std::string csv = dir.path() + "/run.csv";
  const auto result = RunCommand(Binary("flowindi_controller_sim"), {"--csv", csv}, 60.0);
  EXPECT_EQ(result.exit_status, 0) << result.err;
  EXPECT_NE(result.out.find("estimator=proposed dims=3 forgetting_factor=0.8 steps=5001"),
            std::string::npos)
      << result.out;
  EXPECT_NE(result.out.find("landed_safely=yes"), std::string::npos) << result.out;
  // 5001 rows and a header, 44 columns each
  std::ifstream in(csv);
  std::string line;
  int lines = 0;
  std::size_t columns = 0;
  while (std::getline(in, line)) {
    if (lines == 0)
      columns = static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1;
    ++lines;
  }
  EXPECT_EQ(lines, 5002);
  EXPECT_EQ(columns, 44u);
}

TEST(ControllerSimBinary, FliesEachBaselineOnThePapersCase) {
  // GIVEN the batch runner WHEN it is asked for each baseline by name
  for (const std::string law : {"flow_pid", "adaptive_gain"}) {
    const auto result = RunCommand(Binary("flowindi_controller_sim"), {"--law", law}, 60);
    // THEN it flies the paper's case with that law at its nominal tuning, and it lands
    EXPECT_EQ(result.exit_status, 0) << result.out;
    EXPECT_NE(result.out.find("law=" + law + " "), std::string::npos) << result.out;
    EXPECT_NE(result.out.find("landed_safely=yes"), std::string::npos) << result.out;
  }
}

TEST(ControllerSimBinary, AFailedLandingExitsOne) {
  // 10 s are too short to reach the ground from 3 m at theta_z* = -0.1
  const auto result = RunCommand(Binary("flowindi_controller_sim"), {"--duration", "10"}, 60.0);
  EXPECT_EQ(result.exit_status, 1) << result.err;
  EXPECT_NE(result.out.find("landed_safely=no"), std::string::npos) << result.out;
}

TEST(ControllerSimBinary, ABadConfigExitsTwoWithItsPosition) {
  TempDir dir;
  const std::string path =
      dir.WriteFile("sim.pbtxt", "controller {\n  rls { forgetting_factor: 0 }\n}\n");
  const auto result = RunCommand(Binary("flowindi_controller_sim"), {"--config", path}, 30.0);
  EXPECT_EQ(result.exit_status, 2);
  EXPECT_NE(result.err.find("controller.rls.forgetting_factor must be in (0, 1], got 0 at " + path +
                            ":2:9"),
            std::string::npos)
      << result.err;
}

}  // namespace
