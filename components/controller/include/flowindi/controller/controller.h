// The controller core: the INDI law (3x3 MIMO or 1x1 vertical-only, proposed or conventional
// identification) inside the mode machine, the input checks and the low-height shutdown that
// a flying vehicle needs (DESIGN.md §5). No DDS, no clock, no logging; the node feeds it.
// `law` selects the baselines instead (FLOW_PID, ADAPTIVE_GAIN: flow_pid_law.h,
// adaptive_gain_law.h), flown behind the same mode machine, checks, limits and shutdown.
//
//   Controller controller(params);                 // throws std::invalid_argument
//   controller.HandleSetpoint({theta_star, ModeRequest::kLand});
//   const StepOutput& out = controller.Step(flow_state, now_s);   // once per flow state
//
// Lockstep contract (DESIGN.md §7): Step() returns exactly one command for every flow state,
// whatever the mode or the input's validity, stamped with that flow state's stamps. Bad input
// (not valid, non-finite, beyond kMaxPlausibleFlowRadps or kMaxPlausibleFlowRateRadps2 of
// flowindi/estimator/flow_status.h, stale or frozen) never reaches the command: the last safe
// command is held and the fault is reported; held for longer than safety.fault_failsafe_timeout_s
// it becomes failsafe. Step(), HandleSetpoint() and HandleStatus() allocate nothing and never
// throw. Not thread-safe: the node serialises the calls.
//
// Modes: idle (disarmed, then armed) -> hover / track / land -> touchdown -> disarmed;
// failsafe from anywhere on abort, on the autopilot's failsafe or on a lasting input fault;
// reset back to idle. Touchdown comes from the low-height shutdown of §III-B (the height read
// from the identified G† by default) or from vehicle/status landed.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "flowindi/controller/adaptive_gain_law.h"
#include "flowindi/controller/flow_pid_law.h"
#include "flowindi/controller/height_fusion.h"
#include "flowindi/controller/indi_law.h"
#include "flowindi/controller/params.h"
#include "flowindi/controller/types.h"
#include "flowindi/estimator/flow_status.h"

namespace flowindi::controller {

class Controller {
 public:
  explicit Controller(const ControllerParams& params);

  // One flow state; `now_s` is the node's clock (simulation time in lockstep) on the timeline
  // of the stamps, used for the input's age. `applied`, if given, is what the vehicle reports it
  // flew with at the flow state's frame (used for the inputs params.applied_input takes as
  // measured). The returned reference stays valid until the next call.
  const StepOutput& Step(const FlowInput& input, double now_s,
                         const AppliedInput* applied = nullptr) noexcept;

  // A setpoint with its mode request. Mode changes take effect at once; the next Step() flies
  // them. A rejected setpoint changes nothing and is reported by the next Step()'s faults.
  SetpointResult HandleSetpoint(const SetpointInput& setpoint) noexcept;

  // The autopilot's report. A hover thrust that is not finite, negative or above
  // limits.max_thrust_N, and a sonar height that is not finite or beyond kMaxSonarHeightM, are
  // taken as not known (the model's hover thrust, no sonar), and the status is counted in
  // counters().rejected_statuses; returns false then. The flags are used either way.
  bool HandleStatus(const StatusInput& status) noexcept;
  static constexpr double kMaxSonarHeightM = 100.0;  // [m] far beyond any downward range finder

  Mode mode() const noexcept { return mode_; }
  bool armed() const noexcept { return armed_; }
  const Eigen::Vector3d& setpoint() const noexcept { return setpoint_; }
  const ControllerCounters& counters() const noexcept { return counters_; }
  const ControllerParams& params() const noexcept { return params_; }
  const StepOutput& last_output() const noexcept { return output_; }

 private:
  enum class InputCheck : std::uint8_t { kOk, kInvalid, kNonfinite, kOutOfRange, kStale };

  InputCheck CheckInput(const FlowInput& input, double now_s) noexcept;
  void Engage() noexcept;
  void EnterMode(Mode mode) noexcept;
  void FlyStep(const FlowInput& input, double dt_s, bool pairable, const AppliedInput* applied,
               std::uint32_t* faults) noexcept;
  void FlyIndi(const FlowInput& input, double dt_s, bool pairable, const AppliedInput* applied,
               std::uint32_t* faults) noexcept;
  void FlyFlowPid(const FlowInput& input, double dt_s) noexcept;
  void FlyAdaptiveGain(const FlowInput& input, double dt_s, bool pairable) noexcept;
  void BreakHistory() noexcept;
  // A law's step into the command and telemetry: 3 axes, or the thrust alone (level attitude).
  void TakeStep(const Eigen::Vector3d& u, std::uint8_t saturated_mask,
                const Eigen::Vector3d& virtual_control, const Eigen::Vector3d& integral) noexcept;
  void TakeVerticalStep(double thrust_N, bool saturated, double virtual_control,
                        double integral) noexcept;
  // The height the low-height shutdown uses: the identified (or sonar) one, and with
  // safety.height_fusion the fused one, whichever is higher. Updates the fusion; once per
  // accepted sample.
  double ShutdownHeight(double flow_z_radps, double dt_s) noexcept;
  // Enters the final approach (safety.final_approach_height_m) at this height.
  void UpdateFinalApproach(double height_m, std::int64_t stamp_ns) noexcept;
  // A sample the controller cannot use in a landing, below
  // safety.final_approach_flow_loss_height_m: the final approach starts; true if it did.
  bool FinalApproachOnFlowLoss(std::int64_t stamp_ns) noexcept;
  void StartFinalApproach(std::int64_t stamp_ns) noexcept;
  // One sample of the final approach: the committed command, the timeout.
  void FinalApproachStep(const FlowInput& input, bool accepted, double dt_s) noexcept;
  void PassiveCommand() noexcept;
  double HeightEstimate() const noexcept;
  void FillEstimatorTelemetry() noexcept;
  Eigen::Vector3d TrimCommand() const noexcept;
  SetpointResult ValidateSetpoint(const Eigen::Vector3d& flow) const noexcept;

  ControllerParams params_;
  Eigen::Matrix3d initial_inverse_;
  IndiLaw<3> law3_;
  IndiLaw<1> law1_;
  IndiLaw<3>::Result result3_;
  IndiLaw<1>::Result result1_;
  FlowPidLaw<3> flow_pid3_;
  FlowPidLaw<1> flow_pid1_;
  AdaptiveGainLaw<3> adaptive3_;
  AdaptiveGainLaw<1> adaptive1_;

  Mode mode_ = Mode::kIdle;
  bool armed_ = false;
  Eigen::Vector3d setpoint_ = Eigen::Vector3d::Zero();  // theta* flown in track / land
  StatusInput status_;
  std::uint32_t pending_faults_ = 0;  // reported by the next step (e.g. a rejected setpoint)

  // Input history.
  bool have_accepted_ = false;
  std::int64_t last_stamp_ns_ = 0;  // last sample seen (accepted or not)
  std::int64_t last_source_stamp_ns_ = 0;
  bool have_seen_ = false;
  std::int64_t last_accepted_stamp_ns_ = 0;
  double last_good_time_s_ = 0.0;  // now_s of the last accepted sample, at least its stamp
  Eigen::Vector3d last_flow_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_flow_rate_ = Eigen::Vector3d::Zero();
  std::uint32_t identical_samples_ = 0;
  Eigen::Vector3d seen_flow_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d seen_flow_rate_ = Eigen::Vector3d::Zero();

  // Engagement.
  bool fault_active_ = false;
  double fault_since_s_ = 0.0;             // node clock at the last good sample
  std::int64_t fault_since_stamp_ns_ = 0;  // its stamp
  std::uint32_t updates_since_engage_ = 0;
  std::uint32_t low_height_count_ = 0;
  HeightFusion height_fusion_;
  bool final_approach_ = false;
  double last_shutdown_height_m_ = -1.0;  // of the last accepted sample; -1: none yet
  double thrust_reference_N_ = 0.0;       // the thrust flown lately (its 1 s mean)
  double final_approach_thrust_N_ = 0.0;  // the committed thrust
  std::int64_t final_approach_since_ns_ = 0;
  std::int64_t touchdown_since_ns_ = 0;  // stamp at which touchdown was first stepped
  bool touchdown_timer_started_ = false;

  Eigen::Vector3d command_ = Eigen::Vector3d::Zero();  // the last command sent
  std::uint8_t command_saturation_ = 0;
  std::uint64_t sequence_ = 0;
  ControllerCounters counters_;
  StepOutput output_;
};

}  // namespace flowindi::controller
