// The Simulator and its simulated autopilot: command semantics, the command timeout and the
// failsafe (shared with the hal), the time base, truth, ideal flow and reproducibility.
#include "flowindi/simulation/simulator.h"

#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/simulation/pose.h"

namespace flowindi::simulation {
namespace {

SimulatorParams Base(double height_m = 2.0) {
  SimulatorParams p;
  p.camera_enabled = false;
  p.initial.position_m = {0.0, 0.0, height_m};
  p.duration_s = 60.0;
  return p;
}

ControlCommand Flying(double pitch, double roll, double thrust,
                      ControllerMode mode = ControllerMode::kHover) {
  ControlCommand c;
  c.pitch_rad = pitch;
  c.roll_rad = roll;
  c.thrust_N = thrust;
  c.mode = static_cast<std::uint8_t>(mode);
  c.armed = true;
  return c;
}

void AdvanceFrames(Simulator& sim, int frames) {
  for (int i = 0; i < frames; ++i) sim.AdvanceToNextFrame([](const ImuSample&, std::int64_t) {});
}

TEST(SimulatedAutopilot, HoldsLevelWithZeroVerticalSpeedBeforeTheControllerEngages) {
  // GIVEN a vehicle sinking at 0.6 m/s when the run starts, and no command yet
  SimulatorParams p = Base(3.0);
  p.initial.velocity_mps = {0.0, 0.0, -0.6};
  p.initial.attitude_rad = {0.05, -0.04, 0.0};
  Simulator sim(p);
  // WHEN 3 s pass
  AdvanceFrames(sim, 270);
  // THEN the autopilot held it: level, vertical speed zero
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kHold);
  EXPECT_NEAR(sim.state().velocity_mps.z(), 0.0, 0.01);
  const Eigen::Vector3d euler = EulerFromBodyToWorld(sim.state().body_to_world);
  EXPECT_NEAR(euler[0], 0.0, 1e-3);
  EXPECT_NEAR(euler[1], 0.0, 1e-3);
  EXPECT_GT(sim.state().position_m.z(), 2.6);
  // AND an armed hover command not yet armed, or IDLE, keeps holding
  ControlCommand idle = Flying(0.2, 0.0, 1.0, ControllerMode::kIdle);
  sim.OnCommand(idle);
  AdvanceFrames(sim, 10);
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kHold);
  ControlCommand unarmed = Flying(0.2, 0.0, 1.0);
  unarmed.armed = false;
  sim.OnCommand(unarmed);
  AdvanceFrames(sim, 1);
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kHold);
}

TEST(SimulatedAutopilot, AppliesArmedFlyingCommandsAndStopsTheMotorsAtTouchdown) {
  SimulatorParams p = Base(2.0);
  Simulator sim(p);
  const double hover = p.vehicle.HoverThrust();
  for (int i = 0; i < 90; ++i) {
    sim.OnCommand(Flying(0.1, 0.0, hover / std::cos(0.1), ControllerMode::kTrack));
    AdvanceFrames(sim, 1);
  }
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kExternal);
  EXPECT_GT(sim.state().velocity_mps.x(), 0.3);  // positive pitch: towards +X
  sim.OnCommand(Flying(0.0, 0.0, hover, ControllerMode::kTouchdown));
  AdvanceFrames(sim, 1);
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kMotorsOff);
  EXPECT_FALSE(sim.state().motors_on);
}

TEST(SimulatedAutopilot, CommandTimeoutEngagesWhenCommandsStop) {
  // GIVEN a vehicle flown by commands at 90 Hz, tilted 0.2 rad, for 2 s at 4 m
  SimulatorParams p = Base(4.0);
  Simulator sim(p);
  const hal::FailsafeParams& failsafe = p.autopilot.failsafe;
  const double hover = p.vehicle.HoverThrust();
  double last_command_s = 0.0;
  for (int i = 0; i < 180; ++i) {
    last_command_s = sim.t_s();
    sim.OnCommand(Flying(0.2, -0.1, hover / (std::cos(0.2) * std::cos(0.1))));
    AdvanceFrames(sim, 1);
  }
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kExternal);
  // WHEN the commands stop
  double engaged_s = -1.0;
  double max_tilt_after_1s = 0.0;
  std::vector<double> descent_speeds;
  while (!sim.state().touchdown && sim.t_s() < 30.0) {
    sim.Step();
    if (sim.autopilot().failsafe() && engaged_s < 0.0) engaged_s = sim.t_s();
    if (engaged_s > 0.0 && sim.t_s() > engaged_s + 1.0) {
      max_tilt_after_1s = std::max(max_tilt_after_1s, std::acos(sim.state().body_to_world(2, 2)));
    }
    if (engaged_s > 0.0 && sim.t_s() > engaged_s + 3.0 && !sim.state().touchdown) {
      descent_speeds.push_back(sim.state().velocity_mps.z());
    }
  }
  // THEN the failsafe engages once the timeout has passed (within a step), for the timeout
  ASSERT_GT(engaged_s, 0.0);
  EXPECT_NEAR(engaged_s - last_command_s, failsafe.command_timeout_s, 2.0 * p.physics_dt_s());
  EXPECT_EQ(sim.autopilot().failsafe_reason(), hal::FailsafeReason::kCommandTimeout);
  // AND it levels the attitude (0.22 rad at 1.5 rad/s, through the inner loop) within 1 s,
  // descends at the bounded rate and lands
  EXPECT_LT(max_tilt_after_1s, 0.01);
  ASSERT_FALSE(descent_speeds.empty());
  for (double vz : descent_speeds) EXPECT_NEAR(vz, -failsafe.descent_rate_mps, 0.05);
  EXPECT_TRUE(sim.state().touchdown);
  EXPECT_FALSE(sim.state().crashed);
  EXPECT_LT(sim.state().impact_speed_mps, failsafe.descent_rate_mps + 0.1);
  // AND once down the motors stop, still in failsafe
  AdvanceFrames(sim, 45);
  EXPECT_FALSE(sim.state().motors_on);
  EXPECT_TRUE(sim.autopilot().failsafe());
}

TEST(SimulatedAutopilot, ControllerFailsafeEngagesAndAnIdleCommandHandsBack) {
  SimulatorParams p = Base(3.0);
  Simulator sim(p);
  const double hover = p.vehicle.HoverThrust();
  ControlCommand failing = Flying(0.0, 0.0, hover, ControllerMode::kFailsafe);
  failing.failsafe = true;
  sim.OnCommand(failing);
  AdvanceFrames(sim, 1);
  EXPECT_TRUE(sim.autopilot().failsafe());
  EXPECT_EQ(sim.autopilot().failsafe_reason(), hal::FailsafeReason::kController);
  // A flying command does not end the failsafe ...
  sim.OnCommand(Flying(0.0, 0.0, hover));
  AdvanceFrames(sim, 1);
  EXPECT_TRUE(sim.autopilot().failsafe());
  // ... an IDLE command after the operator reset the controller does.
  sim.OnCommand(Flying(0.0, 0.0, hover, ControllerMode::kIdle));
  AdvanceFrames(sim, 1);
  EXPECT_FALSE(sim.autopilot().failsafe());
  EXPECT_EQ(sim.autopilot().mode(), AutopilotMode::kHold);
}

TEST(SimulatedAutopilot, NonFiniteCommandsNeverReachTheMotors) {
  SimulatorParams p = Base(3.0);
  Simulator sim(p);
  const double hover = p.vehicle.HoverThrust();
  for (int i = 0; i < 90; ++i) {
    sim.OnCommand(Flying(0.0, 0.0, hover));
    sim.OnCommand(Flying(std::nan(""), 0.0, hover));
    sim.OnCommand(Flying(0.0, 0.0, std::numeric_limits<double>::infinity()));
    AdvanceFrames(sim, 1);
  }
  EXPECT_EQ(sim.autopilot().rejected_commands(), 180U);
  EXPECT_EQ(sim.autopilot().commands(), 90U);
  EXPECT_FALSE(sim.autopilot().failsafe());
  EXPECT_TRUE(std::isfinite(sim.state().position_m.z()));
  EXPECT_NEAR(sim.state().position_m.z(), 3.0, 0.01);
}

TEST(Simulator, FramesAreStampedExactlyWithImuSamplesUpToEachFrame) {
  SimulatorParams p = Base();
  Simulator sim(p);
  EXPECT_EQ(sim.StampNs(), 0);
  std::vector<std::int64_t> imu_stamps;
  for (int frame = 1; frame <= 90; ++frame) {
    imu_stamps.clear();
    sim.AdvanceToNextFrame(
        [&](const ImuSample&, std::int64_t stamp) { imu_stamps.push_back(stamp); });
    ASSERT_EQ(imu_stamps.size(), 5U);             // 900 Hz physics, IMU every 2 steps
    EXPECT_EQ(imu_stamps.back(), sim.StampNs());  // the last one at the frame time itself
    EXPECT_EQ(sim.frame(), frame);
    EXPECT_EQ(sim.StampNs(), frame * 1'000'000'000LL / 90);
  }
  EXPECT_EQ(sim.StampNs(), 1'000'000'000);
  EXPECT_NEAR(sim.t_s(), 1.0, 1e-12);
}

TEST(Simulator, TruthIsThePapersModel) {
  // GIVEN a known state over a platform moving at (0.2, -0.1, 0.05) m/s
  VehicleState s;
  s.t_s = 0.0;
  s.position_m = {1.0, 2.0, 2.5};
  s.velocity_mps = {0.6, -0.3, -0.4};
  const double roll = 0.1, pitch = -0.2, yaw = 0.5;
  s.body_to_world = BodyToWorld(roll, pitch, yaw);
  s.thrust_N = 6.0;
  const double w = 2 * std::numbers::pi * 0.001;
  const SurfaceMotion motion(Eigen::Vector3d(0, 0, 0.5), {{0.2 / w, 0.001, 0.0}},
                             {{-0.1 / w, 0.001, 0.0}}, {{0.05 / w, 0.001, 0.0}});
  const Truth truth = ComputeTruth(s, Surface::Flat(motion), 0.536);
  // THEN theta = relative velocity / relative height, lateral in the heading frame
  const double h = 2.0;
  EXPECT_NEAR(truth.height_above_surface_m, h, 1e-12);
  const double vx = 0.4, vy = -0.2, vz = -0.45;
  EXPECT_NEAR(truth.flow_radps[0], (std::cos(yaw) * vx + std::sin(yaw) * vy) / h, 1e-12);
  EXPECT_NEAR(truth.flow_radps[1], (-std::sin(yaw) * vx + std::cos(yaw) * vy) / h, 1e-12);
  EXPECT_NEAR(truth.flow_radps[2], vz / h, 1e-12);
  // AND G is eq. linearG written out
  const double k = 1.0 / (0.536 * h);
  const double T = 6.0;
  const double expected[9] = {k * std::cos(roll) * std::cos(pitch) * T,
                              -k * std::sin(roll) * std::sin(pitch) * T,
                              k * std::cos(roll) * std::sin(pitch),
                              0.0,
                              -k * std::cos(roll) * T,
                              -k * std::sin(roll),
                              -k * std::cos(roll) * std::sin(pitch) * T,
                              -k * std::sin(roll) * std::cos(pitch) * T,
                              k * std::cos(roll) * std::cos(pitch)};
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(truth.G[static_cast<std::size_t>(i)], expected[i], 1e-12) << i;
}

TEST(Simulator, IdealFlowIsTheTruthDelayedWithTheConfiguredNoise) {
  // GIVEN ideal flow delayed by 50 ms, no noise, on a vehicle accelerating over moving ground
  SimulatorParams p = Base(2.0);
  p.ideal_flow.enabled = true;
  p.ideal_flow.delay_s = 0.05;
  p.surface = Surface::Flat(SurfaceMotion(Eigen::Vector3d::Zero(), {{0.3, 0.2, 0.0}}, {}, {}));
  Simulator sim(p);
  std::vector<Eigen::Vector3d> truth_per_step;
  std::vector<std::int64_t> stamps;
  const double hover = p.vehicle.HoverThrust();
  for (int frame = 0; frame < 60; ++frame) {
    sim.OnCommand(Flying(0.05, 0.02, 0.97 * hover));
    for (int k = 0; k < p.physics_steps_per_frame; ++k) {
      sim.Step();
      truth_per_step.push_back(sim.truth().flow_radps);
      stamps.push_back(sim.StampNs());
    }
    const IdealFlowSample flow = sim.IdealFlow();
    // THEN it is the truth 45 steps (50 ms at 900 Hz) before the frame, stamped then
    const std::size_t now = truth_per_step.size() - 1;
    if (now < 45) continue;
    EXPECT_EQ(flow.measured_ns, stamps[now - 45]);
    EXPECT_LT((flow.flow_radps - truth_per_step[now - 45]).norm(), 1e-12);
    const Eigen::Vector3d rate =
        (truth_per_step[now - 45] - truth_per_step[now - 46]) / p.physics_dt_s();
    EXPECT_LT((flow.flow_rate_radps2 - rate).norm(), 1e-9);
  }
  EXPECT_LT(sim.truth().flow_radps.z(), -0.01);  // it was descending: divergence negative
}

TEST(Simulator, IdealFlowNoiseHasTheConfiguredSpread) {
  SimulatorParams p = Base(2.0);
  p.ideal_flow.enabled = true;
  p.ideal_flow.noise_stddev_radps = 0.02;
  Simulator sim(p);
  double sum2 = 0.0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    AdvanceFrames(sim, 1);
    const double error = sim.IdealFlow().flow_radps.z() - sim.truth().flow_radps.z();
    sum2 += error * error;
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.02, 0.002);
}

std::vector<double> FlyAndRecord(std::uint64_t seed) {
  SimulatorParams p = Base(2.0);
  p.seed = seed;
  p.wind.gust_stddev_mps = {0.3, 0.3, 0.1};
  p.camera_enabled = true;
  p.camera.noise_stddev = 2.0;
  p.texture.procedural.size_px = 256;
  p.texture.procedural.max_radius_px = 60;
  Simulator sim(p);
  std::vector<double> record;
  cv::Mat image;
  const double hover = p.vehicle.HoverThrust();
  for (int frame = 0; frame < 180; ++frame) {
    sim.RenderFrame(image);
    sim.OnCommand(Flying(0.02 * std::sin(frame * 0.1), 0.0, 0.98 * hover, ControllerMode::kLand));
    AdvanceFrames(sim, 1);
    const VehicleState& s = sim.state();
    record.insert(record.end(), {s.position_m.x(), s.position_m.y(), s.position_m.z(),
                                 s.velocity_mps.z(), sim.imu().accel_mps2.z(), cv::mean(image)[0]});
  }
  return record;
}

TEST(Simulator, SameSeedGivesBitIdenticalRunsAndAnotherSeedDiffers) {
  const std::vector<double> a = FlyAndRecord(5);
  const std::vector<double> b = FlyAndRecord(5);
  const std::vector<double> c = FlyAndRecord(6);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(double)));
  EXPECT_NE(0, std::memcmp(a.data(), c.data(), a.size() * sizeof(double)));
}

// What one frame's publication draws: the image, the ideal flow and the sonar range.
struct Published {
  cv::Mat image;
  IdealFlowSample flow;
  double sonar_m = 0.0;
};

Published Publish(Simulator& sim) {
  Published out;
  sim.RenderFrame(out.image);
  out.flow = sim.IdealFlow();
  out.sonar_m = sim.SonarRange();
  return out;
}

bool Same(const Published& a, const Published& b) {
  return cv::countNonZero(a.image != b.image) == 0 && a.flow.flow_radps == b.flow.flow_radps &&
         a.flow.flow_rate_radps2 == b.flow.flow_rate_radps2 && a.sonar_m == b.sonar_m;
}

TEST(Simulator, ARepeatedFrameIsTheSameFrameAndLeavesTheLaterFramesAsTheyWere) {
  SimulatorParams p = Base(2.0);
  p.camera_enabled = true;
  p.camera.noise_stddev = 2.0;
  p.texture.procedural.size_px = 256;
  p.texture.procedural.max_radius_px = 60;
  p.ideal_flow.enabled = true;
  p.ideal_flow.noise_stddev_radps = 0.02;
  p.ideal_flow.rate_noise_stddev_radps2 = 0.5;
  // GIVEN two simulators of one seed; the second sends frame 0 three times, as lockstep does
  // until frame 0 is answered, restoring the streams before each repeat
  Simulator once(p), repeated(p);
  const Published first = Publish(once);
  const Simulator::FrameStreams saved = repeated.SaveFrameStreams();
  std::vector<Published> repeats;
  for (int i = 0; i < 3; ++i) {
    repeated.RestoreFrameStreams(saved);
    repeats.push_back(Publish(repeated));
  }
  // THEN every repeat is the frame sent once
  for (const Published& r : repeats) EXPECT_TRUE(Same(first, r));
  // AND the frames after it are the same too
  for (int frame = 1; frame <= 3; ++frame) {
    AdvanceFrames(once, 1);
    AdvanceFrames(repeated, 1);
    EXPECT_TRUE(Same(Publish(once), Publish(repeated))) << "frame " << frame;
  }
  // AND without the restore a repeat is a new frame 0 (the check above can fail)
  Simulator unrestored(p);
  const Published a = Publish(unrestored);
  EXPECT_FALSE(Same(a, Publish(unrestored)));
}

TEST(Simulator, FinishesAfterTheDurationOrSoonAfterTouchdown) {
  SimulatorParams p = Base(0.3);
  p.end_after_touchdown_s = 0.5;
  Simulator sim(p);
  const double hover = p.vehicle.HoverThrust();
  while (!sim.Finished()) {
    sim.OnCommand(Flying(0.0, 0.0, 0.9 * hover, ControllerMode::kLand));
    AdvanceFrames(sim, 1);
  }
  ASSERT_TRUE(sim.state().touchdown);
  EXPECT_NEAR(sim.t_s(), sim.state().touchdown_time_s + 0.5, 1.0 / 90.0 + 1e-9);
  SimulatorParams q = Base(2.0);
  q.duration_s = 0.5;
  Simulator short_run(q);
  int frames = 0;
  while (!short_run.Finished()) {
    AdvanceFrames(short_run, 1);
    ++frames;
  }
  EXPECT_EQ(frames, 45);
}

TEST(Simulator, RejectsAStartBelowTheSurface) {
  SimulatorParams p = Base(0.01);
  try {
    Simulator sim(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("initial_state.position_m[2] must be", 0), 0U)
        << e.what();
  }
}

}  // namespace
}  // namespace flowindi::simulation
