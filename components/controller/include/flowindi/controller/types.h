// Plain types of the controller core: its modes, fault and saturation flags, and what goes in
// and out of a step. The numeric values equal the constants of Telemetry.idl, Command.idl and
// Setpoint.idl (the node checks that at compile time), so the node copies them unchanged.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "flowindi_msgs/controller_mode.h"

namespace flowindi::controller {

// Which matrix the recursive least squares identifies (DESIGN.md §5).
enum class Variant : std::uint8_t {
  kProposedInverse = 1,  // G-dagger directly, eq. taylorIOTSinverse
  kConventional = 2,     // G, eq. taylorIOTSdiscrete, inverted every step
};

// Which control law flies the vehicle: the paper's INDI (either identification), or one of the
// baselines it is compared with, behind the same mode machine, input checks, saturation,
// failsafe and shutdown (Controller).
enum class Law : std::uint8_t {
  kIndi = 1,          // incremental inversion with identified G-dagger or G (IndiLaw)
  kFlowPid = 2,       // fixed-gain PID on the flow, as Paparazzi's modules (FlowPidLaw)
  kAdaptiveGain = 3,  // PID whose gains follow a gauged height, after Ho et al. 2018
};

// The modes, their values and names: flowindi_msgs/controller_mode.h, for every component.
using Mode = flowindi::ControllerMode;
using flowindi::IsEngaged;
using flowindi::ModeName;

const char* VariantName(Variant variant);
const char* LawName(Law law);

enum class ModeRequest : std::uint8_t {
  kNone = 0,    // keep the mode, update theta*
  kArm = 1,     // idle -> armed idle
  kDisarm = 2,  // motors off; refused while engaged (abort instead)
  kHover = 3,
  kTrack = 4,
  kLand = 5,
  kAbort = 6,  // failsafe, from any mode
  kReset = 7,  // failsafe / touchdown / disarmed -> idle
};

// Bits of StepOutput::faults (Telemetry.idl FAULT_*).
namespace fault {
inline constexpr std::uint32_t kNonfiniteInput = 1;
inline constexpr std::uint32_t kStaleInput = 2;
inline constexpr std::uint32_t kInvalidFlow = 4;
inline constexpr std::uint32_t kSetpointRejected = 8;
inline constexpr std::uint32_t kIllConditioned = 16;
inline constexpr std::uint32_t kLowHeightShutdown = 32;
inline constexpr std::uint32_t kCommandHeld = 64;
}  // namespace fault

// Bits of Command::saturation (Command.idl SATURATION_*).
namespace saturation {
inline constexpr std::uint8_t kPitch = 1;
inline constexpr std::uint8_t kRoll = 2;
inline constexpr std::uint8_t kThrust = 4;
}  // namespace saturation

// One flow/state sample (FlowState.idl).
struct FlowInput {
  std::int64_t stamp_ns = 0;                                   // [ns] newest frame that contributed
  std::int64_t source_stamp_ns = 0;                            // [ns] camera frame at its origin
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();        // y = theta_x, theta_y, theta_z
  Eigen::Vector3d flow_rate_radps2 = Eigen::Vector3d::Zero();  // y-dot
  double age_s = 0.0;  // [s] the estimator's time since its last valid raw input
  bool valid = true;
};

// One control/setpoint sample (Setpoint.idl).
struct SetpointInput {
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();  // theta*
  ModeRequest request = ModeRequest::kNone;
};

enum class SetpointResult : std::uint8_t {
  kAccepted = 0,
  kRejectedNonfinite,      // theta* not finite
  kRejectedOutOfRange,     // |theta*| beyond safety.max_setpoint_radps
  kRejectedNotDescending,  // LAND with theta_z* >= 0
  kRejectedTransition,     // the request is not allowed in the current mode
  kRejectedUnknown,        // not a MODE_REQUEST_*
};
const char* SetpointResultName(SetpointResult result);

// What the vehicle reports it flies with at a flow sample's frame: INDI's u_k measured instead of
// modelled (§III-B: u_k is the input that acted while y-dot_k was measured). The attitude comes
// from the IMU, the thrust from the autopilot's vehicle/status (in the command's units).
struct AppliedInput {
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
  double thrust_N = 0.0;
  bool attitude_known = false;
  bool thrust_known = false;
};

// The autopilot side's vehicle/status (VehicleStatus.idl), the parts the controller uses.
struct StatusInput {
  bool landed = false;
  bool failsafe = false;
  double hover_thrust_N = 0.0;   // 0 if unknown
  double sonar_height_m = -1.0;  // < 0 if none
};

// The command of one step (Command.idl).
struct CommandOutput {
  std::int64_t stamp_ns = 0;         // the flow state's stamp
  std::int64_t source_stamp_ns = 0;  // the flow state's source stamp
  std::uint64_t sequence_number = 0;
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  // pitch [rad], roll [rad], thrust [N]
  Mode mode = Mode::kIdle;
  bool armed = false;
  bool failsafe = false;
  std::uint8_t saturation = 0;  // saturation::*
};

// Running counts of what the controller refused or could not do, since construction.
struct ControllerCounters {
  std::uint64_t steps = 0;
  std::uint64_t nonfinite_inputs = 0;
  // Finite flow states beyond kMaxPlausibleFlowRadps or kMaxPlausibleFlowRateRadps2
  // (flowindi/estimator/flow_status.h), refused as invalid flow (fault::kInvalidFlow).
  std::uint64_t implausible_inputs = 0;
  // Statuses whose hover thrust or sonar height was not usable (Controller::HandleStatus).
  std::uint64_t rejected_statuses = 0;
  std::uint64_t stale_inputs = 0;
  std::uint64_t invalid_inputs = 0;
  std::uint64_t held_commands = 0;
  std::uint64_t rejected_setpoints = 0;
  std::uint64_t identification_updates = 0;
  std::uint64_t ill_conditioned_inversions = 0;
  // Steps whose config takes an input as measured (applied_input) when none was given for the
  // sample's frame: the model stood in for it.
  std::uint64_t applied_input_missing = 0;
};

// Everything a step produced: the command and what telemetry reports about it.
struct StepOutput {
  CommandOutput command;
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();              // y used (last accepted)
  Eigen::Vector3d flow_rate_radps2 = Eigen::Vector3d::Zero();        // y-dot used
  Eigen::Vector3d setpoint_radps = Eigen::Vector3d::Zero();          // theta*
  Eigen::Vector3d virtual_control_radps2 = Eigen::Vector3d::Zero();  // nu
  Eigen::Vector3d integral_rad = Eigen::Vector3d::Zero();            // int (y - theta*)
  // The identified matrix (G-dagger or G) and the one applied to (nu - y-dot), 3x3; with
  // dims = 1 only element (2, 2) is meaningful and the rest is 0. FLOW_PID: both 0;
  // ADAPTIVE_GAIN: the diagonal of G^-1 at the gauged height, and its inverse.
  Eigen::Matrix3d effectiveness = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d effectiveness_inverse = Eigen::Matrix3d::Zero();
  double covariance_trace = 0.0;
  double height_estimate_m = -1.0;  // the low-height shutdown's height, < 0 if none
  std::uint32_t faults = 0;         // fault::*
  Variant variant = Variant::kProposedInverse;
  Law law = Law::kIndi;
  std::uint8_t dims = 3;
  bool identified = false;  // the estimate was updated this step
  // Flying the final approach (safety.final_approach_height_m): the flow is no longer tracked.
  bool final_approach = false;
};

}  // namespace flowindi::controller
