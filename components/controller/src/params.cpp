#include "flowindi/controller/params.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <utility>

namespace flowindi::controller {
namespace {

std::string Number(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", value);
  return text;
}

[[noreturn]] void Fail(const std::string& path, const std::string& requirement, double value) {
  throw std::invalid_argument(path + " must be " + requirement + ", got " + Number(value));
}

// value in (low, high] / [low, high] / ... with a finite check first.
void RequireOpenClosed(const std::string& path, double value, double low, double high) {
  if (!(std::isfinite(value) && value > low && value <= high)) {
    Fail(path, "in (" + Number(low) + ", " + Number(high) + "]", value);
  }
}
void RequireClosed(const std::string& path, double value, double low, double high) {
  if (!(std::isfinite(value) && value >= low && value <= high)) {
    Fail(path, "in [" + Number(low) + ", " + Number(high) + "]", value);
  }
}
void RequireOpen(const std::string& path, double value, double low, double high) {
  if (!(std::isfinite(value) && value > low && value < high)) {
    Fail(path, "in (" + Number(low) + ", " + Number(high) + ")", value);
  }
}
void RequireClosedOpen(const std::string& path, double value, double low, double high) {
  if (!(std::isfinite(value) && value >= low && value < high)) {
    Fail(path, "in [" + Number(low) + ", " + Number(high) + ")", value);
  }
}

const char* const kAxes[3] = {"x", "y", "z"};

template <class Check>
void EachAxis(const std::string& path, const Eigen::Vector3d& v, Check check) {
  for (int i = 0; i < 3; ++i) check(path + "." + kAxes[i], v[i]);
}

}  // namespace

void ControllerParams::Validate() const {
  if (law != Law::kIndi && law != Law::kFlowPid && law != Law::kAdaptiveGain) {
    Fail("law", "INDI (1), FLOW_PID (2) or ADAPTIVE_GAIN (3)", static_cast<int>(law));
  }
  if (estimator != Variant::kProposedInverse && estimator != Variant::kConventional) {
    Fail("estimator", "PROPOSED_INVERSE (1) or CONVENTIONAL (2)", static_cast<int>(estimator));
  }
  if (dims != 1 && dims != 3) Fail("dims", "1 (vertical only) or 3 (MIMO)", dims);

  EachAxis("gains.kp", gains.kp,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("gains.ki", gains.ki,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("gains.kd", gains.kd,
           [](const std::string& p, double v) { RequireClosedOpen(p, v, 0.0, 10.0); });
  EachAxis("gains.integral_limit_rad", gains.integral_limit_rad,
           [](const std::string& p, double v) { RequireOpenClosed(p, v, 0.0, 1e3); });

  RequireOpenClosed("rls.forgetting_factor", rls.forgetting_factor, 0.0, 1.0);
  RequireOpenClosed("rls.initial_covariance", rls.initial_covariance, 0.0, 1e12);
  RequireOpenClosed("rls.max_covariance_trace", rls.max_covariance_trace, 0.0, 1e15);
  RequireClosedOpen("rls.min_covariance_trace", rls.min_covariance_trace, 0.0,
                    rls.max_covariance_trace);
  RequireClosed("rls.min_flow_rate_step_radps2", rls.min_flow_rate_step_radps2, 0.0, 1e3);
  RequireClosed("rls.min_command_step", rls.min_command_step, 0.0, 1e3);
  RequireClosed("rls.max_condition_number", rls.max_condition_number, 10.0, 1e12);
  EachAxis("rls.excitation_radps2", rls.excitation_radps2,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 10.0); });
  RequireClosed("rls.excitation_hold_steps", rls.excitation_hold_steps, 1.0, 1000.0);
  RequireClosed("rls.max_relative_step", rls.max_relative_step, 0.0, 10.0);

  RequireOpenClosed("vehicle.mass_kg", vehicle.mass_kg, 0.0, 100.0);
  RequireClosed("vehicle.hover_thrust_N", vehicle.hover_thrust_N, 0.0, 1e4);
  EachAxis("vehicle.flow_scale", vehicle.flow_scale,
           [](const std::string& p, double v) { RequireOpenClosed(p, v, 0.0, 100.0); });

  RequireOpenClosed("limits.max_pitch_rad", limits.max_pitch_rad, 0.0, 1.2);
  RequireOpenClosed("limits.max_roll_rad", limits.max_roll_rad, 0.0, 1.2);
  RequireOpenClosed("limits.max_thrust_N", limits.max_thrust_N, 0.0, 1e4);
  RequireClosedOpen("limits.min_thrust_N", limits.min_thrust_N, 0.0, limits.max_thrust_N);
  const double hover = vehicle.HoverThrustN();
  if (!(hover > limits.min_thrust_N && hover < limits.max_thrust_N)) {
    throw std::invalid_argument("limits.max_thrust_N must leave the hover thrust " + Number(hover) +
                                " N inside [limits.min_thrust_N, " + "limits.max_thrust_N] = [" +
                                Number(limits.min_thrust_N) + ", " + Number(limits.max_thrust_N) +
                                "] (check vehicle.mass_kg and vehicle.hover_thrust_N)");
  }

  RequireOpenClosed("initial_estimate.height_m", initial_estimate.height_m, 0.0, 100.0);
  if (initial_estimate.use_diagonal) {
    EachAxis("initial_estimate.effectiveness_inverse_diagonal",
             initial_estimate.effectiveness_inverse_diagonal, [](const std::string& p, double v) {
               if (!(std::isfinite(v) && v != 0.0)) Fail(p, "finite and non-zero", v);
             });
  }

  EachAxis("safety.max_setpoint_radps", safety.max_setpoint_radps,
           [](const std::string& p, double v) { RequireOpenClosed(p, v, 0.0, 10.0); });
  RequireOpenClosed("safety.max_input_age_s", safety.max_input_age_s, 0.0, 10.0);
  RequireOpenClosed("safety.max_sample_gap_s", safety.max_sample_gap_s, 0.0, 10.0);
  RequireOpenClosed("safety.fault_failsafe_timeout_s", safety.fault_failsafe_timeout_s, 0.0, 60.0);
  if (safety.frozen_sample_limit == 1 || safety.frozen_sample_limit > 10000) {
    Fail("safety.frozen_sample_limit", "0 (off) or in [2, 10000]",
         static_cast<double>(safety.frozen_sample_limit));
  }
  if (safety.height_source != HeightSource::kIdentified &&
      safety.height_source != HeightSource::kSonar && safety.height_source != HeightSource::kNone) {
    Fail("safety.height_source", "IDENTIFIED, SONAR or NONE",
         static_cast<int>(safety.height_source));
  }
  RequireClosed("safety.low_height_shutdown_m", safety.low_height_shutdown_m, 0.0, 10.0);
  if (safety.low_height_confirm_samples < 1 || safety.low_height_confirm_samples > 1000) {
    Fail("safety.low_height_confirm_samples", "in [1, 1000]",
         static_cast<double>(safety.low_height_confirm_samples));
  }
  if (law == Law::kAdaptiveGain && initial_estimate.use_diagonal &&
      !(initial_estimate.effectiveness_inverse_diagonal.z() > 0.0)) {
    Fail("initial_estimate.effectiveness_inverse_diagonal.z",
         "> 0 with law ADAPTIVE_GAIN (it is M h / c_z, the height the gains start from)",
         initial_estimate.effectiveness_inverse_diagonal.z());
  }
  if (law == Law::kFlowPid && safety.height_source == HeightSource::kIdentified) {
    throw std::invalid_argument(
        "safety.height_source IDENTIFIED is not available with law FLOW_PID: a fixed-gain PID "
        "identifies nothing to read a height from; set SONAR (low-height shutdown on the sonar) "
        "or NONE (touchdown from vehicle/status landed only)");
  }
  RequireClosed("safety.touchdown_disarm_delay_s", safety.touchdown_disarm_delay_s, 0.0, 600.0);
  const HeightFusionParams& fusion = safety.height_fusion;
  RequireOpenClosed("safety.height_fusion.identified_error_factor",
                    fusion.identified_error_factor, 1.0, 100.0);
  RequireOpenClosed("safety.height_fusion.identified_correlation_s",
                    fusion.identified_correlation_s, 0.0, 60.0);
  RequireClosed("safety.height_fusion.divergence_error_radps", fusion.divergence_error_radps, 0.0,
                1.0);
  RequireOpenClosed("safety.height_fusion.prior_error_factor", fusion.prior_error_factor, 1.0,
                    100.0);
  RequireOpenClosed("safety.height_fusion.gate_sigmas", fusion.gate_sigmas, 0.0, 100.0);
  RequireClosed("safety.final_approach_height_m", safety.final_approach_height_m, 0.0, 10.0);
  RequireClosed("safety.final_approach_flow_loss_height_m",
                safety.final_approach_flow_loss_height_m, 0.0, 10.0);
  RequireOpenClosed("safety.final_approach_thrust_deficit", safety.final_approach_thrust_deficit,
                    0.0, 0.5);
  RequireOpenClosed("safety.final_approach_timeout_s", safety.final_approach_timeout_s, 0.0,
                    60.0);
  for (const auto& [path, value] :
       {std::pair{"applied_input.attitude", applied_input.attitude},
        std::pair{"applied_input.thrust", applied_input.thrust}}) {
    if (value != InputSource::kModel && value != InputSource::kMeasured) {
      Fail(path, "MODEL or MEASURED", static_cast<int>(value));
    }
  }

  EachAxis("sync.cutoff_hz", sync.cutoff_hz, [](const std::string& p, double v) {
    if (!(std::isfinite(v) && v >= 0.0 && v <= 1000.0)) Fail(p, "0 (off) or in (0, 1000]", v);
  });
  RequireClosed("sync.attitude_natural_frequency_radps", sync.attitude_natural_frequency_radps, 0.0,
                1000.0);
  RequireOpenClosed("sync.attitude_damping", sync.attitude_damping, 0.0, 5.0);
  RequireClosed("sync.thrust_time_constant_s", sync.thrust_time_constant_s, 0.0, 1.0);

  EachAxis("flow_pid.kp", flow_pid.kp,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("flow_pid.ki", flow_pid.ki,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("flow_pid.kd", flow_pid.kd,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("flow_pid.integral_limit_rad", flow_pid.integral_limit_rad,
           [](const std::string& p, double v) { RequireOpenClosed(p, v, 0.0, 1e3); });

  const AdaptiveGainParams& adaptive = adaptive_gain;
  EachAxis("adaptive_gain.gains.kp", adaptive.gains.kp,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("adaptive_gain.gains.ki", adaptive.gains.ki,
           [](const std::string& p, double v) { RequireClosed(p, v, 0.0, 1e3); });
  EachAxis("adaptive_gain.gains.kd", adaptive.gains.kd,
           [](const std::string& p, double v) { RequireClosedOpen(p, v, 0.0, 10.0); });
  EachAxis("adaptive_gain.gains.integral_limit_rad", adaptive.gains.integral_limit_rad,
           [](const std::string& p, double v) { RequireOpenClosed(p, v, 0.0, 1e3); });
  RequireClosed("adaptive_gain.excitation_radps2", adaptive.excitation_radps2, 0.0, 10.0);
  RequireClosed("adaptive_gain.excitation_hold_steps", adaptive.excitation_hold_steps, 1.0,
                1000.0);
  RequireOpen("adaptive_gain.forgetting_factor", adaptive.forgetting_factor, 0.0, 1.0);
  RequireOpenClosed("adaptive_gain.correction_gain", adaptive.correction_gain, 0.0, 1.0);
  RequireOpen("adaptive_gain.max_correction_step", adaptive.max_correction_step, 0.0, 1.0);
  RequireOpenClosed("adaptive_gain.max_height_m", adaptive.max_height_m, 0.0, 1e3);
  RequireOpen("adaptive_gain.min_height_m", adaptive.min_height_m, 0.0, adaptive.max_height_m);
}

Eigen::Matrix3d NominalEffectivenessInverse(const VehicleParams& vehicle, double height_m) {
  const double thrust = vehicle.HoverThrustN();
  const double scale = vehicle.mass_kg * height_m;
  Eigen::Matrix3d inverse = Eigen::Matrix3d::Zero();
  // eq. linearG at theta = phi = 0: G = diag(c_x T, -c_y T, c_z) / (M h).
  inverse(0, 0) = scale / (vehicle.flow_scale.x() * thrust);
  inverse(1, 1) = -scale / (vehicle.flow_scale.y() * thrust);
  inverse(2, 2) = scale / vehicle.flow_scale.z();
  return inverse;
}

Eigen::Matrix3d InitialEffectivenessInverse(const ControllerParams& params) {
  if (params.initial_estimate.use_diagonal) {
    return params.initial_estimate.effectiveness_inverse_diagonal.asDiagonal();
  }
  return NominalEffectivenessInverse(params.vehicle, params.initial_estimate.height_m);
}

}  // namespace flowindi::controller
