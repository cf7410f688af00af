// The controller component (flowindi_controller alone, or in a container): the INDI optical-flow
// controller node. Adapts the controller core to the
// bus: flow/state in, one control/command (and one control/telemetry) out per flow state, with
// setpoints and mode requests from control/setpoint and the autopilot's vehicle/status.
//
// Lockstep (DESIGN.md §7): every flow state gets exactly one command, stamped with its stamp and
// source stamp, whatever the mode or the validity of the input, so a simulator waiting for the
// command of frame k never stalls on the controller. A setpoint scheduled in simulation time
// (SETPOINT_TIMING_AT_STAMP) waits for the first flow state stamped at or after it, so that a
// scripted mission changes mode on the same frame on every run, however late it was sent.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "controller_component.h"
#include "controller_config.h"
#include "controller_messages.h"
#include "flowindi/config/controller.pb.h"
#include "flowindi/controller/applied_input_history.h"
#include "flowindi/controller/controller.h"
#include "flowindi/controller/stamp_queue.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"

namespace {

namespace rt = flowindi::runtime;
namespace fc = flowindi::controller;
namespace msg = flowindi_msgs::msg;

constexpr std::uint32_t kInputFaults =
    fc::fault::kNonfiniteInput | fc::fault::kStaleInput | fc::fault::kInvalidFlow;


// What the DDS callbacks leave for the main thread to log and report (no I/O in them).
struct Events {
  fc::Mode mode = fc::Mode::kIdle;
  fc::Mode logged_mode = fc::Mode::kIdle;
  std::uint32_t faults_since_report = 0;
  std::uint64_t rejected_setpoints_logged = 0;
  fc::SetpointResult last_rejection = fc::SetpointResult::kAccepted;
  std::uint32_t low_height_shutdowns = 0;
  std::uint64_t scheduled_setpoints = 0;  // taken at their stamp
  std::uint64_t late_setpoints = 0;       // scheduled, but arrived after their frame
  std::uint64_t late_setpoints_logged = 0;
  double last_late_by_s = 0.0;
};

std::string Hex(std::uint32_t value) {
  char text[16];
  std::snprintf(text, sizeof(text), "0x%02x", value);
  return text;
}

int RunController(const flowindi::config::NodeOptions& options,
                  const fc::ControllerParams& params, rt::ProcessBus* bus) {
  rt::Node node("controller", options, bus);
  fc::Controller controller(params);
  std::mutex mutex;
  Events events;
  msg::Command command_message;
  msg::Telemetry telemetry_message;

  auto command_pub = node.Advertise<msg::CommandPubSubType>(rt::topic::kControlCommand);
  auto telemetry_pub = node.Advertise<msg::TelemetryPubSubType>(rt::topic::kControlTelemetry);

  // On simulation time a vehicle/status is applied to the first flow state stamped after it:
  // the simulator sends frame k's status before its image but on another writer, so it may
  // reach this node before or after the flow state of frame k, but always before that of
  // frame k + 1. On the vehicle's
  // clock it applies on arrival.
  const bool on_sim_time = options.use_sim_time();
  fc::StampQueue<fc::StatusInput> statuses(64);  // under the mutex
  // What the vehicle reports it flies with (params.applied_input), under the mutex.
  const bool wants_applied_input = params.applied_input.attitude == fc::InputSource::kMeasured ||
                                   params.applied_input.thrust == fc::InputSource::kMeasured;
  fc::AppliedInputHistory applied_inputs;
  // A status or setpoint with a bad value (not finite, out of range, an unknown request) is a
  // fault on health, besides the controller's own counters; a setpoint refused for the mode it
  // finds (the operator's request, not a broken value) is not.
  const auto apply_status = [&](const fc::StatusInput& status) {
    if (!controller.HandleStatus(status)) node.CountFault();
    events.mode = controller.mode();
  };
  // Under the mutex.
  fc::StampQueue<fc::SetpointInput> schedule(64);
  std::int64_t last_flow_stamp_ns = std::numeric_limits<std::int64_t>::min();
  const auto apply_setpoint = [&](const fc::SetpointInput& setpoint) {
    const fc::SetpointResult result = controller.HandleSetpoint(setpoint);
    if (result != fc::SetpointResult::kAccepted) events.last_rejection = result;
    if (result == fc::SetpointResult::kRejectedNonfinite ||
        result == fc::SetpointResult::kRejectedOutOfRange ||
        result == fc::SetpointResult::kRejectedUnknown) {
      node.CountFault();
    }
    events.mode = controller.mode();
  };
  // A reader history of one could lose all but the last of the setpoints a console scheduling
  // in simulation time sends ahead (a late match gets a writer's whole history).
  rt::QosOverrides setpoint_qos;
  setpoint_qos.history_depth = rt::kScheduledSetpointHistory;
  auto setpoint_sub = node.Subscribe<msg::SetpointPubSubType>(
      rt::topic::kControlSetpoint, [&](const msg::Setpoint& setpoint, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex);
        const fc::SetpointInput input = fc::SetpointFromMessage(setpoint);
        if (on_sim_time && setpoint.timing() == msg::SETPOINT_TIMING_AT_STAMP) {
          if (setpoint.stamp_ns() > last_flow_stamp_ns && !schedule.full()) {
            schedule.Add(setpoint.stamp_ns(), input);
            ++events.scheduled_setpoints;
            return;
          }
          ++events.late_setpoints;
          events.last_late_by_s =
              1e-9 * static_cast<double>(last_flow_stamp_ns - setpoint.stamp_ns());
        }
        apply_setpoint(input);
      },
      setpoint_qos);
  // One control step on a flow state; under the mutex.
  const auto step = [&](const msg::FlowState& flow) {
    // The input's age is checked against this node's clock only once it runs (sim time
    // starts with the first sim/clock sample).
    const double now_s =
        node.clock().Started() ? node.clock().NowS() : std::numeric_limits<double>::quiet_NaN();
    statuses.TakeUpTo(flow.stamp_ns() - 1, apply_status);
    schedule.TakeUpTo(flow.stamp_ns(), apply_setpoint);
    last_flow_stamp_ns = std::max(last_flow_stamp_ns, flow.stamp_ns());
    const fc::AppliedInput applied =
        applied_inputs.At(flow.source_stamp_ns(), fc::kAppliedInputMaxAgeNs);
    const fc::StepOutput& out = controller.Step(fc::FlowInputFromMessage(flow), now_s,
                                                wants_applied_input ? &applied : nullptr);
    fc::CommandToMessage(out.command, &command_message);
    fc::TelemetryToMessage(out, &telemetry_message);
    command_pub->Publish(command_message);
    telemetry_pub->Publish(telemetry_message);
    if ((out.faults & kInputFaults) != 0) node.CountFault();
    if ((out.faults & fc::fault::kLowHeightShutdown) != 0) ++events.low_height_shutdowns;
    events.faults_since_report |= out.faults;
    events.mode = out.command.mode;
  };
  // On simulation time the simulator sends a frame's IMU sample and status before its image,
  // but on other writers: a flow state can overtake them. It then waits here for its frame's
  // reports (the simulator, in lockstep, sends no next frame before this one's command), so
  // the step takes the same u_k on every run. A newer flow state steps a waiting one with what
  // it has (the model, counted). On the vehicle's clock a flow state steps at once.
  const bool await_reports = on_sim_time && wants_applied_input;
  const bool await_attitude = params.applied_input.attitude == fc::InputSource::kMeasured;
  const bool await_thrust = params.applied_input.thrust == fc::InputSource::kMeasured;
  std::optional<msg::FlowState> waiting;  // under the mutex
  const auto step_waiting_if_covered = [&] {
    if (waiting && applied_inputs.Covers(waiting->source_stamp_ns(), await_attitude,
                                         await_thrust)) {
      step(*waiting);
      waiting.reset();
    }
  };
  auto status_sub = node.Subscribe<msg::VehicleStatusPubSubType>(
      rt::topic::kVehicleStatus, [&](const msg::VehicleStatus& status, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!applied_inputs.AddThrust(status.stamp_ns(), status.thrust_N())) node.CountFault();
        step_waiting_if_covered();
        if (!on_sim_time) {
          apply_status(fc::StatusFromMessage(status));
          return;
        }
        // No flow states (the estimator down): the statuses go in, in order, as they come.
        if (statuses.full()) {
          statuses.TakeUpTo(std::numeric_limits<std::int64_t>::max(), apply_status);
        }
        statuses.Add(status.stamp_ns(), fc::StatusFromMessage(status));
      });
  // The attitude as flown: IMU samples come several per frame, hence the reader's depth.
  std::unique_ptr<rt::Subscription<msg::ImuPubSubType>> imu_sub;
  if (wants_applied_input) {
    rt::QosOverrides imu_qos;
    imu_qos.history_depth = 64;
    imu_sub = node.Subscribe<msg::ImuPubSubType>(
        rt::topic::kImu,
        [&](const msg::Imu& imu, const rt::SampleMeta&) {
          std::lock_guard<std::mutex> lock(mutex);
          if (!applied_inputs.AddAttitude(imu.stamp_ns(), imu.attitude_rad()[1],
                                          imu.attitude_rad()[0])) {
            node.CountFault();
          }
          step_waiting_if_covered();
        },
        imu_qos);
  }
  auto flow_sub = node.Subscribe<msg::FlowStatePubSubType>(
      rt::topic::kFlowState, [&](const msg::FlowState& flow, const rt::SampleMeta&) {
        // The input's time base is checked on every flow state as it comes, waiting or not.
        node.CheckStamp(flow.stamp_ns());
        std::lock_guard<std::mutex> lock(mutex);
        // The simulator repeats frame 0 until it is answered: a repeat of the waiting frame
        // changes nothing, that frame steps once, when its reports are in.
        if (waiting && waiting->source_stamp_ns() == flow.source_stamp_ns()) return;
        if (waiting) {
          step(*waiting);
          waiting.reset();
        }
        if (await_reports &&
            !applied_inputs.Covers(flow.source_stamp_ns(), await_attitude, await_thrust)) {
          waiting = flow;
          return;
        }
        step(flow);
      });

  // The input's age is its stamp against this node's clock: a wrong --sim-time is said, not
  // left to show as stale input.
  node.WatchTimeBase();
  node.log().Info("started", {{"law", fc::LawName(params.law)},
                              {"estimator", fc::VariantName(params.estimator)},
                              {"dims", params.dims},
                              {"forgetting_factor", params.rls.forgetting_factor},
                              {"sync_cutoff_hz_x", params.sync.cutoff_hz.x()},
                              {"sync_cutoff_hz_z", params.sync.cutoff_hz.z()},
                              {"low_height_shutdown_m", params.safety.low_height_shutdown_m},
                              {"attitude_input", params.applied_input.attitude ==
                                                         fc::InputSource::kMeasured
                                                     ? "measured"
                                                     : "model"},
                              {"thrust_input", params.applied_input.thrust ==
                                                       fc::InputSource::kMeasured
                                                   ? "measured"
                                                   : "model"}});
  node.SetHealth(rt::HealthState::kOk, "mode=idle");

  auto last_report = std::chrono::steady_clock::now();
  while (!rt::ShutdownRequested()) {
    rt::WaitForShutdown(std::chrono::milliseconds(50));
    Events snapshot;
    fc::ControllerCounters counters;
    {
      std::lock_guard<std::mutex> lock(mutex);
      snapshot = events;
      counters = controller.counters();
      events.logged_mode = events.mode;
      events.rejected_setpoints_logged = counters.rejected_setpoints;
      events.late_setpoints_logged = events.late_setpoints;
    }
    if (snapshot.late_setpoints != snapshot.late_setpoints_logged) {
      node.log().Warn("setpoint_late",
                      {{"detail", "a setpoint scheduled in simulation time arrived after its "
                                  "frame and was applied at once: this run is not reproducible"},
                       {"late_by_s", snapshot.last_late_by_s},
                       {"late_total", snapshot.late_setpoints}});
    }
    if (snapshot.mode != snapshot.logged_mode) {
      node.log().Info("mode_change", {{"from", fc::ModeName(snapshot.logged_mode)},
                                      {"to", fc::ModeName(snapshot.mode)},
                                      {"low_height_shutdowns", snapshot.low_height_shutdowns},
                                      {"steps", counters.steps}});
    }
    if (counters.rejected_setpoints != snapshot.rejected_setpoints_logged) {
      node.log().Warn("setpoint_rejected",
                      {{"reason", fc::SetpointResultName(snapshot.last_rejection)},
                       {"mode", fc::ModeName(snapshot.mode)},
                       {"rejected_total", counters.rejected_setpoints}});
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - last_report >= std::chrono::seconds(1) || snapshot.mode != snapshot.logged_mode) {
      last_report = now;
      std::uint32_t faults = 0;
      {
        std::lock_guard<std::mutex> lock(mutex);
        faults = events.faults_since_report;
        events.faults_since_report = 0;
      }
      const bool degraded = (faults & kInputFaults) != 0 || snapshot.mode == fc::Mode::kFailsafe;
      const std::string detail =
          std::string("mode=") + fc::ModeName(snapshot.mode) + " faults=" + Hex(faults) +
          " steps=" + std::to_string(counters.steps) +
          " held=" + std::to_string(counters.held_commands) +
          " rejected_setpoints=" + std::to_string(counters.rejected_setpoints);
      node.SetHealth(degraded ? rt::HealthState::kDegraded : rt::HealthState::kOk, detail);
    }
  }
  node.SetHealth(rt::HealthState::kStopping, "stopping");
  Events last;
  {
    std::lock_guard<std::mutex> lock(mutex);
    last = events;
  }
  const fc::ControllerCounters counters = controller.counters();
  node.log().Info("stopped", {{"steps", counters.steps},
                              {"held_commands", counters.held_commands},
                              {"nonfinite_inputs", counters.nonfinite_inputs},
                              {"implausible_inputs", counters.implausible_inputs},
                              {"rejected_statuses", counters.rejected_statuses},
                              {"stale_inputs", counters.stale_inputs},
                              {"invalid_inputs", counters.invalid_inputs},
                              {"rejected_setpoints", counters.rejected_setpoints},
                              {"scheduled_setpoints", last.scheduled_setpoints},
                              {"late_setpoints", last.late_setpoints},
                              {"identification_updates", counters.identification_updates},
                              {"applied_input_missing", counters.applied_input_missing}});
  return rt::kExitOk;
}

}  // namespace

namespace flowindi::controller {

const rt::ComponentSpec& ControllerComponent() {
  static const rt::ComponentSpec spec{
      "controller", "flowindi_controller",
      "INDI optical-flow controller (Ho & Zhou, RSS 2023). Subscribes flow/state, "
      "control/setpoint and vehicle/status; publishes one control/command and one "
      "control/telemetry per flow state, stamped with the flow state's stamps (lockstep). "
      "Identifies the inverse control effectiveness G-dagger online (estimator "
      "PROPOSED_INVERSE) or G with an inversion every step (CONVENTIONAL); `law` flies the "
      "paper's baselines instead (FLOW_PID, ADAPTIVE_GAIN) behind the same mode machine and "
      "checks. Starts idle and "
      "disarmed; arm, then hover, track or land through control/setpoint mode requests. "
      "The configuration (ControllerConfig, e.g. share/flowindi/config/controller.pbtxt) "
      "documents every field with unit, default and range.",
      true, [](const rt::ComponentContext& context) -> rt::ComponentRun {
        auto cfg = rt::LoadNodeConfig<flowindi::config::ControllerConfig>(
            *context.app, context.config_path, "controller");
        const fc::ControllerParams params = fc::ParamsFromConfig(cfg.config);
        try {
          params.Validate();
        } catch (const std::invalid_argument& error) {
          throw rt::LocateValidationError(cfg.config, cfg.locations, "controller", error);
        }
        return [options = cfg.node, params, bus = context.bus] {
          return RunController(options, params, bus);
        };
      }};
  return spec;
}

}  // namespace flowindi::controller
