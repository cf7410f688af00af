#include "flowindi/campaign/lockstep_flight.h"

#include <time.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "flowindi/campaign/mission.h"
#include "flowindi/controller/applied_input_history.h"
#include "flowindi/controller/controller.h"
#include "flowindi/controller/stamp_queue.h"
#include "flowindi/simulation/truth_log.h"
#include "flowindi/vision/imu_history.h"
#include "flowindi/vision/vision_pipeline.h"

namespace flowindi::campaign {
namespace {

namespace fc = controller;
namespace gs = ground_station;
namespace sim = simulation;

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

template <std::size_t N, class Matrix>
std::array<double, N> RowMajor(const Matrix& m) {
  std::array<double, N> out{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(3 * r + c)] = m(r, c);
  }
  return out;
}

// The flow/raw the vision node publishes, as the estimator node reads it back.
estimator::FlowStatus StatusOf(const vision::FlowFrameResult& r) {
  if (r.valid) return estimator::FlowStatus::kValid;
  const auto reason = static_cast<std::uint8_t>(r.status);
  return reason > 0 && reason < estimator::kFlowStatusCount ? r.status
                                                            : estimator::FlowStatus::kBadImage;
}

// vehicle/status as the controller node reads it (StatusFromMessage).
fc::StatusInput ControllerStatus(const sim::StatusRecord& r) {
  fc::StatusInput status;
  status.landed = r.landed;
  status.failsafe = r.failsafe;
  status.hover_thrust_N = r.hover_thrust_N;
  status.sonar_height_m = r.sonar_height_m;
  return status;
}

gs::TelemetryView ConsoleTelemetry(const fc::StepOutput& out) {
  gs::TelemetryView view;
  view.mode = static_cast<gs::ControllerMode>(out.command.mode);
  for (int i = 0; i < 3; ++i) {
    view.flow_radps[static_cast<std::size_t>(i)] = out.flow_radps[i];
    view.setpoint_radps[static_cast<std::size_t>(i)] = out.setpoint_radps[i];
  }
  view.effectiveness_inverse = RowMajor<9>(out.effectiveness_inverse);
  view.fault_flags = out.faults;
  view.dims = out.dims;
  view.estimator = static_cast<std::uint8_t>(out.variant);
  view.armed = out.command.armed;
  return view;
}

gs::VehicleView ConsoleVehicle(const sim::StatusRecord& r) {
  gs::VehicleView view;
  view.armed = r.armed;
  view.landed = r.landed;
  view.failsafe = r.failsafe;
  view.link_ok = true;
  view.crashed = r.crashed;
  view.impact_speed_mps = r.impact_speed_mps;
  view.sonar_height_m = r.sonar_height_m;
  return view;
}

sim::ControlCommand SimulatorCommand(const fc::CommandOutput& c) {
  sim::ControlCommand command;
  command.pitch_rad = c.u.x();
  command.roll_rad = c.u.y();
  command.thrust_N = c.u.z();
  command.mode = static_cast<std::uint8_t>(c.mode);
  command.armed = c.armed;
  command.failsafe = c.failsafe;
  return command;
}

}  // namespace

FlightRecord FlyLockstep(const FlightSetup& setup,
                         const std::function<void(const FrameSample&)>& on_frame) {
  const auto wall_start = std::chrono::steady_clock::now();
  Mission mission(setup.mission, setup.mission_label, gs::ConsoleLimits{});
  sim::Simulator simulator(setup.simulator);
  const bool ideal_flow = setup.simulator.ideal_flow.enabled;
  std::unique_ptr<vision::VisionPipeline> pipeline;
  if (!ideal_flow) {
    pipeline = std::make_unique<vision::VisionPipeline>(setup.vision);
    pipeline->Reserve(240, 240);
  }
  vision::ImuHistory imu(setup.imu_history);
  estimator::FlowEstimator flow_estimator(setup.estimator);
  fc::Controller controller(setup.controller);
  std::unique_ptr<sim::TruthLog> truth_log;
  if (!setup.truth_log.empty()) {
    truth_log = std::make_unique<sim::TruthLog>(setup.truth_log, setup.description,
                                                setup.simulator.seed);
  }

  FlightRecord record;
  record.estimator = static_cast<std::uint8_t>(setup.controller.estimator);
  record.dims = static_cast<std::uint8_t>(setup.controller.dims);
  record.flow_scale_z = setup.controller.vehicle.flow_scale.z();
  const sim::CameraIntrinsics& k = setup.simulator.camera.intrinsics;
  const vision::CameraIntrinsics intrinsics{k.fx_px, k.fy_px, k.cx_px, k.cy_px};
  cv::Mat image(k.height_px, k.width_px, CV_8UC1);

  // What the vehicle reports it flies with, as the controller node keeps it.
  const bool wants_applied_input =
      setup.controller.applied_input.attitude == fc::InputSource::kMeasured ||
      setup.controller.applied_input.thrust == fc::InputSource::kMeasured;
  fc::AppliedInputHistory applied_inputs;
  const auto add_imu = [&](const sim::ImuSample& s, std::int64_t stamp_ns) {
    vision::ImuSample v;
    v.stamp_ns = stamp_ns;
    v.gyro_radps = s.gyro_radps;
    v.attitude_rad = s.attitude_rad;
    imu.Add(v);
    applied_inputs.AddAttitude(stamp_ns, s.attitude_rad[1], s.attitude_rad[0]);
  };
  add_imu(simulator.imu(), simulator.StampNs());

  fc::StampQueue<fc::StatusInput> statuses(64);
  fc::StampQueue<fc::SetpointInput> schedule(64);
  std::int64_t last_flow_stamp_ns = std::numeric_limits<std::int64_t>::min();
  bool have_frame = false;
  std::int64_t previous_frame_ns = 0;
  bool have_raw = false;
  std::int64_t epoch_ns = 0;
  std::vector<gs::SetpointRequest> sent;
  gs::TelemetryView telemetry = ConsoleTelemetry(controller.last_output());
  const auto apply_status = [&](const fc::StatusInput& status) { controller.HandleStatus(status); };
  const auto apply_setpoint = [&](const fc::SetpointInput& setpoint) {
    controller.HandleSetpoint(setpoint);
  };

  for (;;) {
    const std::int64_t stamp = simulator.StampNs();
    const sim::TruthRecord truth = simulator.TruthNow();
    const sim::StatusRecord status = simulator.StatusNow();
    if (truth_log != nullptr) truth_log->Write(truth);
    statuses.Add(status.stamp_ns, ControllerStatus(status));
    applied_inputs.AddThrust(status.stamp_ns, status.thrust_N);

    // The console acts on what it has seen so far; its setpoints are scheduled in simulation
    // time, sent ahead, and reach the controller before their frame.
    sent.clear();
    mission.Advance(stamp, telemetry, ConsoleVehicle(status), &sent);
    for (const gs::SetpointRequest& request : sent) {
      fc::SetpointInput input;
      input.flow_radps = Eigen::Vector3d(request.flow_radps[0], request.flow_radps[1],
                                         request.flow_radps[2]);
      input.request = static_cast<fc::ModeRequest>(request.mode_request);
      if (request.at_stamp_ns && *request.at_stamp_ns > last_flow_stamp_ns && !schedule.full()) {
        schedule.Add(*request.at_stamp_ns, input);
      } else {
        apply_setpoint(input);
      }
    }

    FrameSample sample;
    sample.stamp_ns = stamp;
    if (simulator.FrameDropped()) {
      ++record.frames_lost;
    } else {
      fc::FlowInput input;
      if (ideal_flow) {
        const sim::IdealFlowSample flow = simulator.IdealFlow();
        input.stamp_ns = flow.measured_ns;
        input.source_stamp_ns = stamp;
        input.flow_radps = flow.flow_radps;
        input.flow_rate_radps2 = flow.flow_rate_radps2;
        input.age_s = static_cast<double>(stamp - flow.measured_ns) * 1e-9;
        input.valid = true;
      } else {
        simulator.RenderFrame(image);
        vision::FrameMotion motion;
        if (setup.vision.derotation.enabled && have_frame) {
          motion = vision::MotionBetween(imu, previous_frame_ns, stamp, setup.vision.derotation);
        }
        const vision::GrayImageView view{image.data, image.cols, image.rows,
                                         static_cast<int>(image.step)};
        const vision::FlowFrameResult& raw = pipeline->Measure(view, stamp, intrinsics, motion);
        sample.flow_valid = raw.valid;
        sample.inliers = raw.inliers;
        sample.spread_px = raw.spread_px;
        sample.raw_flow_radps = raw.flow_radps;
        have_frame = true;
        previous_frame_ns = stamp;
        pipeline->PrepareNextFrame();
        if (!have_raw) epoch_ns = stamp;
        have_raw = true;
        estimator::FlowMeasurement m;
        m.stamp_s = static_cast<double>(stamp - epoch_ns) * 1e-9;
        m.flow_radps = raw.flow_radps;
        m.status = StatusOf(raw);
        const estimator::FlowEstimate& e = flow_estimator.Step(m);
        input.stamp_ns = stamp;
        input.source_stamp_ns = stamp;
        input.flow_radps = e.flow_radps;
        input.flow_rate_radps2 = e.flow_rate_radps2;
        input.age_s = e.age_s;
        input.valid = e.valid;
      }
      statuses.TakeUpTo(input.stamp_ns - 1, apply_status);
      schedule.TakeUpTo(input.stamp_ns, apply_setpoint);
      last_flow_stamp_ns = std::max(last_flow_stamp_ns, input.stamp_ns);
      // The node's clock on simulation time: the last sim/clock, which frame 0 goes without.
      const double now_s = simulator.frame() == 0 ? std::numeric_limits<double>::quiet_NaN()
                                                  : static_cast<double>(stamp) * 1e-9;
      const fc::AppliedInput applied = applied_inputs.At(input.source_stamp_ns, fc::kAppliedInputMaxAgeNs);
      const double cpu_before = ThreadCpuSeconds();
      const fc::StepOutput& out =
          controller.Step(input, now_s, wants_applied_input ? &applied : nullptr);
      record.controller_cpu_s += ThreadCpuSeconds() - cpu_before;
      ++record.controller_steps;
      simulator.OnCommand(SimulatorCommand(out.command));
      telemetry = ConsoleTelemetry(out);
      sample.stepped = true;
    }
    const fc::StepOutput& out = controller.last_output();
    sample.mode = static_cast<std::uint8_t>(out.command.mode);
    sample.final_approach = out.final_approach;
    sample.flow_radps = out.flow_radps;
    sample.setpoint_radps = out.setpoint_radps;
    sample.command = out.command.u;
    sample.effectiveness = RowMajor<9>(out.effectiveness);
    sample.effectiveness_inverse = RowMajor<9>(out.effectiveness_inverse);
    sample.height_estimate_m = out.height_estimate_m;
    sample.faults = out.faults;
    sample.height_m = truth.height_above_surface_m;
    sample.velocity_mps = truth.velocity_mps;
    sample.platform_velocity_mps = truth.platform_velocity_mps;
    sample.true_flow_radps = truth.flow_radps;
    sample.G = truth.G;
    sample.impact_speed_mps = truth.impact_speed_mps;
    sample.contact = truth.contact;
    sample.touchdown = truth.touchdown;
    sample.crashed = truth.crashed;
    record.frames.push_back(sample);
    if (on_frame) on_frame(sample);

    const auto mode = static_cast<fc::Mode>(sample.mode);
    const bool holding = mode == fc::Mode::kHover || mode == fc::Mode::kTrack ||
                         mode == fc::Mode::kIdle;
    if (simulator.Finished() || (mission.done() && (mission.failed() || holding))) break;
    simulator.AdvanceToNextFrame(add_imu);
  }
  if (truth_log != nullptr) truth_log->Flush();
  record.duration_s = simulator.t_s();
  record.crashed = simulator.state().crashed;
  record.mission_done = mission.done();
  record.mission_failed = mission.failed();
  record.mission_transcript = mission.transcript();
  record.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return record;
}

}  // namespace flowindi::campaign
