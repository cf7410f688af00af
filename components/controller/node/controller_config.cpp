#include "controller_config.h"

#include <limits>

namespace flowindi::controller {
namespace {

namespace pb = flowindi::config;

// A vector field: each component the file set, else the default.
Eigen::Vector3d VectorOr(bool present, const pb::ControllerVector3& v,
                         const Eigen::Vector3d& fallback) {
  if (!present) return fallback;
  return Eigen::Vector3d(v.has_x() ? v.x() : fallback.x(), v.has_y() ? v.y() : fallback.y(),
                         v.has_z() ? v.z() : fallback.z());
}

int ClampToInt(std::uint32_t value) {
  return value > static_cast<std::uint32_t>(std::numeric_limits<int>::max())
             ? std::numeric_limits<int>::max()
             : static_cast<int>(value);
}

GainParams GainsFromConfig(const pb::ControllerGains& gains) {
  GainParams params;
  params.kp = VectorOr(gains.has_kp(), gains.kp(), params.kp);
  params.ki = VectorOr(gains.has_ki(), gains.ki(), params.ki);
  params.kd = VectorOr(gains.has_kd(), gains.kd(), params.kd);
  params.integral_limit_rad =
      VectorOr(gains.has_integral_limit_rad(), gains.integral_limit_rad(), params.integral_limit_rad);
  return params;
}

PlatformAxisMotion AxisFromConfig(bool present, const pb::ReferencePlatformAxis& axis) {
  PlatformAxisMotion motion;
  if (!present) return motion;
  motion.amplitude_m = axis.amplitude_m();
  motion.frequency_hz = axis.frequency_hz();
  motion.phase_rad = axis.phase_rad();
  return motion;
}

}  // namespace

ControllerParams ParamsFromConfig(const pb::ControllerConfig& config) {
  ControllerParams params;
  switch (config.law()) {
    case pb::ControllerConfig::INDI: params.law = Law::kIndi; break;
    case pb::ControllerConfig::FLOW_PID: params.law = Law::kFlowPid; break;
    case pb::ControllerConfig::ADAPTIVE_GAIN: params.law = Law::kAdaptiveGain; break;
    default: params.law = static_cast<Law>(0); break;  // refused by Validate()
  }
  switch (config.estimator()) {
    case pb::ControllerConfig::PROPOSED_INVERSE:
      params.estimator = Variant::kProposedInverse;
      break;
    case pb::ControllerConfig::CONVENTIONAL: params.estimator = Variant::kConventional; break;
    default: params.estimator = static_cast<Variant>(0); break;  // refused by Validate()
  }
  params.dims = ClampToInt(config.dims());

  params.gains = GainsFromConfig(config.gains());

  const pb::ControllerRls& rls = config.rls();
  params.rls.forgetting_factor = rls.forgetting_factor();
  params.rls.initial_covariance = rls.initial_covariance();
  params.rls.min_covariance_trace = rls.min_covariance_trace();
  params.rls.max_covariance_trace = rls.max_covariance_trace();
  params.rls.min_flow_rate_step_radps2 = rls.min_flow_rate_step_radps2();
  params.rls.min_command_step = rls.min_command_step();
  params.rls.max_condition_number = rls.max_condition_number();
  params.rls.excitation_instrument = rls.excitation_instrument();
  params.rls.excitation_hold_steps = static_cast<int>(rls.excitation_hold_steps());
  params.rls.diagonal = rls.diagonal();
  params.rls.keep_diagonal_sign = rls.keep_diagonal_sign();
  params.rls.max_relative_step = rls.max_relative_step();
  params.rls.predict_with_divergence = rls.predict_with_divergence();
  params.rls.excitation_radps2 =
      VectorOr(rls.has_excitation_radps2(), rls.excitation_radps2(), params.rls.excitation_radps2);

  const pb::ControllerInitialEstimate& initial = config.initial_estimate();
  params.initial_estimate.height_m = initial.height_m();
  params.initial_estimate.use_diagonal = initial.has_effectiveness_inverse_diagonal();
  params.initial_estimate.effectiveness_inverse_diagonal =
      VectorOr(initial.has_effectiveness_inverse_diagonal(),
               initial.effectiveness_inverse_diagonal(), Eigen::Vector3d::Zero());

  const pb::ControllerLimits& limits = config.limits();
  params.limits.max_pitch_rad = limits.max_pitch_rad();
  params.limits.max_roll_rad = limits.max_roll_rad();
  params.limits.min_thrust_N = limits.min_thrust_n();
  params.limits.max_thrust_N = limits.max_thrust_n();

  const pb::ControllerVehicle& vehicle = config.vehicle();
  params.vehicle.mass_kg = vehicle.mass_kg();
  params.vehicle.hover_thrust_N = vehicle.hover_thrust_n();
  params.vehicle.flow_scale =
      VectorOr(vehicle.has_flow_scale(), vehicle.flow_scale(), params.vehicle.flow_scale);

  const pb::ControllerSafety& safety = config.safety();
  params.safety.max_setpoint_radps =
      VectorOr(safety.has_max_setpoint_radps(), safety.max_setpoint_radps(),
               params.safety.max_setpoint_radps);
  params.safety.max_input_age_s = safety.max_input_age_s();
  params.safety.max_sample_gap_s = safety.max_sample_gap_s();
  params.safety.fault_failsafe_timeout_s = safety.fault_failsafe_timeout_s();
  params.safety.frozen_sample_limit = safety.frozen_sample_limit();
  switch (safety.height_source()) {
    case pb::ControllerSafety::IDENTIFIED:
      params.safety.height_source = HeightSource::kIdentified;
      break;
    case pb::ControllerSafety::SONAR: params.safety.height_source = HeightSource::kSonar; break;
    case pb::ControllerSafety::NONE: params.safety.height_source = HeightSource::kNone; break;
    default: params.safety.height_source = static_cast<HeightSource>(0); break;
  }
  params.safety.low_height_shutdown_m = safety.low_height_shutdown_m();
  params.safety.low_height_confirm_samples = safety.low_height_confirm_samples();
  params.safety.touchdown_disarm_delay_s = safety.touchdown_disarm_delay_s();
  const pb::ControllerHeightFusion& fusion = safety.height_fusion();
  params.safety.height_fusion.enabled = fusion.enabled();
  params.safety.height_fusion.identified_error_factor = fusion.identified_error_factor();
  params.safety.height_fusion.identified_correlation_s = fusion.identified_correlation_s();
  params.safety.height_fusion.divergence_error_radps = fusion.divergence_error_radps();
  params.safety.height_fusion.prior_error_factor = fusion.prior_error_factor();
  params.safety.height_fusion.gate_sigmas = fusion.gate_sigmas();
  params.safety.final_approach_height_m = safety.final_approach_height_m();
  params.safety.final_approach_flow_loss_height_m = safety.final_approach_flow_loss_height_m();
  params.safety.final_approach_thrust_deficit = safety.final_approach_thrust_deficit();
  params.safety.final_approach_timeout_s = safety.final_approach_timeout_s();

  params.sync.cutoff_hz =
      VectorOr(config.sync().has_cutoff_hz(), config.sync().cutoff_hz(), params.sync.cutoff_hz);
  params.sync.attitude_natural_frequency_radps = config.sync().attitude_natural_frequency_radps();
  params.sync.attitude_damping = config.sync().attitude_damping();
  params.sync.thrust_time_constant_s = config.sync().thrust_time_constant_s();

  const auto source = [](pb::ControllerAppliedInput::Source s) {
    switch (s) {
      case pb::ControllerAppliedInput::MODEL: return InputSource::kModel;
      case pb::ControllerAppliedInput::MEASURED: return InputSource::kMeasured;
      default: return static_cast<InputSource>(0);  // refused by Validate()
    }
  };
  params.applied_input.attitude = source(config.applied_input().attitude());
  params.applied_input.thrust = source(config.applied_input().thrust());

  const pb::ControllerFlowPid& pid = config.flow_pid();
  params.flow_pid.kp = VectorOr(pid.has_kp(), pid.kp(), params.flow_pid.kp);
  params.flow_pid.ki = VectorOr(pid.has_ki(), pid.ki(), params.flow_pid.ki);
  params.flow_pid.kd = VectorOr(pid.has_kd(), pid.kd(), params.flow_pid.kd);
  params.flow_pid.integral_limit_rad = VectorOr(
      pid.has_integral_limit_rad(), pid.integral_limit_rad(), params.flow_pid.integral_limit_rad);

  const pb::ControllerAdaptiveGain& adaptive = config.adaptive_gain();
  params.adaptive_gain.gains = GainsFromConfig(adaptive.gains());
  params.adaptive_gain.excitation_radps2 = adaptive.excitation_radps2();
  params.adaptive_gain.excitation_hold_steps = ClampToInt(adaptive.excitation_hold_steps());
  params.adaptive_gain.forgetting_factor = adaptive.forgetting_factor();
  params.adaptive_gain.correction_gain = adaptive.correction_gain();
  params.adaptive_gain.max_correction_step = adaptive.max_correction_step();
  params.adaptive_gain.min_height_m = adaptive.min_height_m();
  params.adaptive_gain.max_height_m = adaptive.max_height_m();
  return params;
}

ReferencePlantParams PlantFromConfig(const pb::ReferencePlantConfig& config) {
  ReferencePlantParams params;
  params.mass_kg = config.mass_kg();
  params.flow_scale = VectorOr(config.has_flow_scale(), config.flow_scale(), params.flow_scale);
  params.linear_drag_Nspm = config.linear_drag_nspm();
  params.gravity_mps2 = config.gravity_mps2();
  params.initial_height_m = config.initial_height_m();
  params.initial_velocity_mps =
      VectorOr(config.has_initial_velocity_mps(), config.initial_velocity_mps(),
               params.initial_velocity_mps);
  params.platform[0] = AxisFromConfig(config.has_platform_x(), config.platform_x());
  params.platform[1] = AxisFromConfig(config.has_platform_y(), config.platform_y());
  params.platform[2] = AxisFromConfig(config.has_platform_z(), config.platform_z());
  params.wind_mps = VectorOr(config.has_wind_mps(), config.wind_mps(), params.wind_mps);
  params.flow_noise_radps = config.flow_noise_radps();
  params.flow_rate_noise_radps2 = config.flow_rate_noise_radps2();
  params.seed = config.seed();
  return params;
}

ClosedLoopParams ClosedLoopFromConfig(const pb::ControllerSimConfig& config) {
  ClosedLoopParams params;
  params.controller = ParamsFromConfig(config.controller());
  params.plant = PlantFromConfig(config.plant());
  params.duration_s = config.duration_s();
  params.rate_hz = config.rate_hz();
  params.setpoint_radps =
      VectorOr(config.has_setpoint_radps(), config.setpoint_radps(), params.setpoint_radps);
  params.settle_time_s = config.settle_time_s();
  params.max_impact_speed_mps = config.max_impact_speed_mps();
  params.near_ground_height_m = config.near_ground_height_m();
  return params;
}

}  // namespace flowindi::controller
