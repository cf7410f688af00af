#include "estimator_config.h"

namespace flowindi::estimator {

FlowEstimatorParams ToParams(const flowindi::config::EstimatorConfig& config) {
  FlowEstimatorParams p;
  p.filter.lateral_cutoff_hz = config.filter().lateral_cutoff_hz();
  p.filter.divergence_cutoff_hz = config.filter().divergence_cutoff_hz();
  const auto& d = config.derivative();
  p.derivative.method = d.method() == flowindi::config::EstimatorDerivative::KALMAN
                            ? DerivativeMethod::kKalman
                            : DerivativeMethod::kFilteredDifference;
  p.derivative.cutoff_hz = d.cutoff_hz();
  p.derivative.kalman_lateral_process_noise = d.kalman_lateral_process_noise();
  p.derivative.kalman_divergence_process_noise = d.kalman_divergence_process_noise();
  p.derivative.kalman_lateral_measurement_noise_radps = d.kalman_lateral_measurement_noise_radps();
  p.derivative.kalman_divergence_measurement_noise_radps =
      d.kalman_divergence_measurement_noise_radps();
  p.derivative.kalman_initial_rate_std_radps2 = d.kalman_initial_rate_std_radps2();
  p.gate.enabled = config.gate().enabled();
  p.gate.max_jump_radps = config.gate().max_jump_radps();
  p.gate.max_rate_radps2 = config.gate().max_rate_radps2();
  p.gate.max_consecutive_rejections = config.gate().max_consecutive_rejections();
  p.gate.persistence_window = config.gate().persistence_window();
  p.gate.persistent_rejections = config.gate().persistent_rejections();
  p.validity.timeout_s = config.validity().timeout_s();
  p.validity.warmup_samples = config.validity().warmup_samples();
  return p;
}

}  // namespace flowindi::estimator
