// One flight in one process, without DDS (DESIGN.md §9): the same cores the nodes run
// (Simulator, VisionPipeline, FlowEstimator, Controller) and the console's mission, stepped in
// lockstep in the order the distributed lockstep pipeline gives them their data, so that the same
// scenario, configs and seed fly the same flight, frame for frame:
//
//   frame k: truth, vehicle/status, then (unless the frame is lost) the image, which the vision
//   measures with the IMU samples up to its stamp -> flow/raw -> the estimator -> flow/state ->
//   the controller (statuses stamped before the frame, the setpoints due at it, its applied
//   input) -> control/command -> the simulator, which then advances to frame k + 1. The mission
//   sees the frame's telemetry and status and may send setpoints, scheduled in simulation time.
//
// With ideal flow (the scenario's ideal_flow.enabled) the simulator's truth-derived flow/state
// replaces the vision and the estimator, as the simulation node publishes it.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "flowindi/controller/params.h"
#include "flowindi/estimator/flow_estimator.h"
#include "flowindi/simulation/simulator.h"
#include "flowindi/vision/vision_params.h"

namespace flowindi::campaign {

// Everything a flight is made of, already converted and validated by the callers' loaders.
struct FlightSetup {
  simulation::SimulatorParams simulator;
  vision::VisionParams vision;
  std::uint32_t imu_history = 2048;  // [-] the vision's IMU samples (VisionNodeSettings)
  estimator::FlowEstimatorParams estimator;
  controller::ControllerParams controller;
  std::vector<std::string> mission;  // the console script's lines
  std::string mission_label;         // its file, for messages
  std::string truth_log;             // a truth log (TruthLog) to write; empty: none
  std::string description;           // for the truth log's header
};

// What the report reads of one frame: the controller's telemetry and the truth.
struct FrameSample {
  std::int64_t stamp_ns = 0;
  bool stepped = false;  // the controller stepped on this frame (not lost, not before flow)
  // control/telemetry of the step
  std::uint8_t mode = 0;
  bool final_approach = false;  // the landing's final approach (Telemetry.final_approach)
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d setpoint_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d command = Eigen::Vector3d::Zero();
  std::array<double, 9> effectiveness{};          // row-major, G-dagger or G
  std::array<double, 9> effectiveness_inverse{};  // the matrix applied
  double height_estimate_m = -1.0;
  std::uint32_t faults = 0;
  // flow/raw of the frame (vision only)
  bool flow_valid = false;
  std::uint32_t inliers = 0;
  double spread_px = 0.0;
  Eigen::Vector3d raw_flow_radps = Eigen::Vector3d::Zero();  // the vision's, before the estimator
  // sim/truth
  double height_m = 0.0;
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d platform_velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d true_flow_radps = Eigen::Vector3d::Zero();
  std::array<double, 9> G{};
  double impact_speed_mps = 0.0;
  bool contact = false;
  bool touchdown = false;
  bool crashed = false;
};

struct FlightRecord {
  std::vector<FrameSample> frames;
  std::uint8_t estimator = 1;  // ESTIMATOR_*: 1 G-dagger, 2 conventional G
  std::uint8_t dims = 3;
  double flow_scale_z = 1.0;  // the controller's c_z
  double duration_s = 0.0;    // simulated
  std::uint64_t frames_lost = 0;
  std::uint64_t controller_steps = 0;
  double controller_cpu_s = 0.0;  // thread CPU time in Controller::Step, all steps
  double wall_s = 0.0;
  bool mission_done = false;
  bool mission_failed = false;
  std::string mission_transcript;
  bool crashed = false;
};

// Flies the setup to its end: the simulator's (its duration, or a while after touchdown or a
// crash), or the mission's when it ends with the vehicle hovering or tracking. `on_frame`, if
// given, sees every frame as it is recorded. Throws std::invalid_argument for a bad setup (a
// mission line, a texture image), before anything flies.
FlightRecord FlyLockstep(const FlightSetup& setup,
                         const std::function<void(const FrameSample&)>& on_frame = nullptr);

}  // namespace flowindi::campaign
