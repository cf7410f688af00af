// Parameters of the controller core, in SI units. Field names follow ControllerConfig
// (idl/flowindi/config/controller.proto), so a Validate() message starts with the path of the
// config field that is wrong: "rls.forgetting_factor must be in (0, 1], got 1.3".
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "flowindi/controller/height_fusion.h"
#include "flowindi/controller/types.h"

namespace flowindi::controller {

inline constexpr double kStandardGravity = 9.81;  // [m/s^2]

struct GainParams {
  Eigen::Vector3d kp = Eigen::Vector3d::Constant(1.0);  // [1/s]
  Eigen::Vector3d ki = Eigen::Vector3d::Zero();         // [1/s^2]
  Eigen::Vector3d kd = Eigen::Vector3d::Zero();         // [-]
  Eigen::Vector3d integral_limit_rad = Eigen::Vector3d::Constant(0.5);
};

// The knobs both variants share (DESIGN.md §5: "so they compare on equal terms").
struct RlsParams {
  double forgetting_factor = 0.8;     // gamma, (0, 1]
  double initial_covariance = 100.0;  // P0 = p0 I
  double min_covariance_trace = 1e-6;
  double max_covariance_trace = 1e6;
  double min_flow_rate_step_radps2 = 1e-6;  // excitation dead-zone on |delta y-dot|
  double min_command_step = 1e-9;           // ... and on |delta u|
  double max_condition_number = 1e6;        // conventional: refuse to invert beyond this
  // Pseudo-random ±a perturbation of ν per flow axis [rad/s^2] that keeps the increments
  // informative in steady flight (IndiLaw); 0: off.
  Eigen::Vector3d excitation_radps2 = Eigen::Vector3d::Constant(0.02);
  // Identify by instrumental-variable RLS with the excitation as instrument (needs it on):
  // unbiased by noise on y-dot, which biases the proposed variant's plain RLS towards zero.
  bool excitation_instrument = false;
  // Steps each pseudo-random excitation chip is held [-], in [1, 1000].
  int excitation_hold_steps = 1;
  // Identify the diagonal of G-dagger (or G) only, one scalar RLS per axis.
  bool diagonal = false;
  // Keep each diagonal element on the initial estimate's side of zero (sign projection).
  bool keep_diagonal_sign = false;
  // Largest change of the identified matrix in one update, relative to its size; 0: no limit.
  double max_relative_step = 0.0;
  // Between updates the identified matrix follows the height the measured divergence implies:
  // G-dagger (and the inverse applied) scale with exp(theta_z dt / c_z), G with its inverse
  // (eq. linearG: G-dagger is proportional to the height). Off: the paper's RLS.
  bool predict_with_divergence = false;
};

struct InitialEstimateParams {
  double height_m = 1.0;  // G-dagger of eq. linearG at level hover at this height ...
  // ... unless this is set (non-zero): the diagonal of G-dagger, pitch, roll, thrust rows.
  Eigen::Vector3d effectiveness_inverse_diagonal = Eigen::Vector3d::Zero();
  bool use_diagonal = false;
};

struct LimitParams {
  double max_pitch_rad = 0.35;
  double max_roll_rad = 0.35;
  double min_thrust_N = 3.5;
  double max_thrust_N = 23.5;
};

struct VehicleParams {
  double mass_kg = 1.2;
  double hover_thrust_N = 0.0;                           // 0: mass_kg * g
  Eigen::Vector3d flow_scale = Eigen::Vector3d::Ones();  // c_x, c_y, c_z

  double HoverThrustN() const {
    return hover_thrust_N > 0.0 ? hover_thrust_N : mass_kg * kStandardGravity;
  }
};

enum class HeightSource : std::uint8_t { kIdentified = 1, kSonar = 2, kNone = 3 };

struct SafetyParams {
  Eigen::Vector3d max_setpoint_radps{1.5, 1.5, 1.0};
  double max_input_age_s = 0.1;
  double max_sample_gap_s = 0.05;
  double fault_failsafe_timeout_s = 0.3;
  std::uint32_t frozen_sample_limit = 0;  // 0: off
  HeightSource height_source = HeightSource::kIdentified;
  double low_height_shutdown_m = 0.04;
  std::uint32_t low_height_confirm_samples = 3;
  // The height fused from the divergence and the identified one (height_fusion.h): with it the
  // shutdown needs both below the threshold. Off: the height source alone.
  HeightFusionParams height_fusion;
  // The final approach of a landing: below this height (the shutdown's height) the flow a few
  // centimetres above the ground is not trusted any more; the vehicle goes down level on
  // final_approach_thrust_deficit below the thrust it flew with just before (its 1 s mean)
  // until vehicle/status reports it landed, the low-height shutdown set aside, and after
  // final_approach_timeout_s the failsafe takes over. [m] [0, 10]; 0: off.
  double final_approach_height_m = 0.0;
  // The final approach also starts when the flow fails this low: in a landing, a sample the
  // controller cannot use (the estimator's output invalid, stale or not finite) with the last
  // shutdown height below this [m] starts it at once, instead of holding the command and
  // resuming INDI on the flow that comes back. [0, 10]; 0: off.
  double final_approach_flow_loss_height_m = 0.0;
  double final_approach_thrust_deficit = 0.015;  // [-] (0, 0.5]
  double final_approach_timeout_s = 3.0;         // [s] (0, 60]
  double touchdown_disarm_delay_s = 1.0;
};

// Cutoff [Hz] of the Butterworth that synchronises each input with its flow axis: pitch with
// theta_x, roll with theta_y, thrust with theta_z. 0: that input is not filtered.
struct SyncParams {
  Eigen::Vector3d cutoff_hz = Eigen::Vector3d::Zero();
  // The autopilot's response to a command (ActuatorModel), applied before the filter: pitch and
  // roll through the attitude loop (second order; 0: at once), thrust through the motor lag
  // (first order; 0: at once).
  double attitude_natural_frequency_radps = 0.0;
  double attitude_damping = 0.9;
  double thrust_time_constant_s = 0.0;
};

// Where INDI's u_k comes from, per input: the model of the autopilot (SyncParams) fed with the
// commands sent, or what the vehicle reports it flies with (AppliedInput), the model standing in
// for a sample the vehicle reported nothing for.
enum class InputSource : std::uint8_t { kModel = 1, kMeasured = 2 };

struct AppliedInputParams {
  InputSource attitude = InputSource::kModel;  // pitch and roll (IMU attitude)
  InputSource thrust = InputSource::kModel;    // thrust (vehicle/status)
};

// law FLOW_PID (flow_pid_law.h): fixed gains per flow axis, x -> pitch, y -> roll, z -> thrust.
// Units: pitch and roll in rad, thrust in N, per rad/s of flow (kp), per rad of its integral
// (ki), per rad/s^2 of its rate (kd). The defaults are the loop gain of the INDI default
// (1 /s) at 1 m for the 1.2 kg vehicle of the paper: kp_z = M h / c_z, kp_x = h / (g c_x), with an
// integral at a quarter of it.
struct FlowPidParams {
  Eigen::Vector3d kp{0.1, 0.1, 1.2};
  Eigen::Vector3d ki{0.025, 0.025, 0.3};
  Eigen::Vector3d kd = Eigen::Vector3d::Zero();
  Eigen::Vector3d integral_limit_rad = Eigen::Vector3d::Constant(0.5);  // |∫(ϑ* − y) dt|
};

// law ADAPTIVE_GAIN (adaptive_gain_law.h): loop gains as INDI's, applied through G^-1 of
// eq. linearG at a height gauged by the efference copy of a thrust excitation.
struct AdaptiveGainParams {
  GainParams gains;
  double excitation_radps2 = 0.02;  // a on the divergence rate; 0: the height is only predicted
  int excitation_hold_steps = 1;    // [1, 1000]
  double forgetting_factor = 0.995;  // of the efference-copy correlation, (0, 1)
  double correction_gain = 0.005;    // fraction of the height error corrected per step, (0, 1]
  double max_correction_step = 0.05;  // largest relative change of the height per step, (0, 1)
  double min_height_m = 0.001;        // the gauged height stays in [min, max]
  double max_height_m = 100.0;
};

struct ControllerParams {
  Law law = Law::kIndi;
  Variant estimator = Variant::kProposedInverse;
  int dims = 3;  // 3 (MIMO) or 1 (vertical only)
  GainParams gains;
  RlsParams rls;
  InitialEstimateParams initial_estimate;
  LimitParams limits;
  VehicleParams vehicle;
  SafetyParams safety;
  SyncParams sync;
  AppliedInputParams applied_input;
  FlowPidParams flow_pid;
  AdaptiveGainParams adaptive_gain;

  // Throws std::invalid_argument naming the first bad field by its config path.
  void Validate() const;
};

// G-dagger of eq. linearG at level hover (theta = phi = 0, T = hover thrust) at a height:
// the inverse of diag(c_x T, -c_y T, c_z) / (M h).
Eigen::Matrix3d NominalEffectivenessInverse(const VehicleParams& vehicle, double height_m);

// The initial G-dagger the params describe (3x3; the vertical-only law uses element (2, 2)).
Eigen::Matrix3d InitialEffectivenessInverse(const ControllerParams& params);

}  // namespace flowindi::controller
