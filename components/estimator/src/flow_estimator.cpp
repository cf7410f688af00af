#include "flowindi/estimator/flow_estimator.h"

#include <bit>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace flowindi::estimator {
namespace {

std::string Number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

void RequirePositive(const char* field, double value) {
  if (!(std::isfinite(value) && value > 0.0)) {
    throw std::invalid_argument(std::string(field) + " must be finite and > 0, got " +
                                Number(value));
  }
}

void RequireNonNegative(const char* field, double value) {
  if (!(std::isfinite(value) && value >= 0.0)) {
    throw std::invalid_argument(std::string(field) + " must be finite and >= 0, got " +
                                Number(value));
  }
}

KalmanRateFilter<3> MakeKalman(const FlowEstimatorParams::Derivative& d) {
  using Channel = KalmanRateFilter<3>::Channel;
  const Channel lateral{d.kalman_lateral_process_noise, d.kalman_lateral_measurement_noise_radps,
                        d.kalman_initial_rate_std_radps2};
  const Channel divergence{d.kalman_divergence_process_noise,
                           d.kalman_divergence_measurement_noise_radps,
                           d.kalman_initial_rate_std_radps2};
  return KalmanRateFilter<3>({lateral, lateral, divergence});
}

const FlowEstimatorParams& Validated(const FlowEstimatorParams& params) {
  params.Validate();
  return params;
}

}  // namespace

void FlowEstimatorParams::Validate() const {
  RequirePositive("filter.lateral_cutoff_hz", filter.lateral_cutoff_hz);
  RequirePositive("filter.divergence_cutoff_hz", filter.divergence_cutoff_hz);
  if (derivative.method != DerivativeMethod::kFilteredDifference &&
      derivative.method != DerivativeMethod::kKalman) {
    throw std::invalid_argument("derivative.method must be FILTERED_DIFFERENCE or KALMAN");
  }
  RequireNonNegative("derivative.cutoff_hz", derivative.cutoff_hz);
  RequirePositive("derivative.kalman_lateral_process_noise",
                  derivative.kalman_lateral_process_noise);
  RequirePositive("derivative.kalman_divergence_process_noise",
                  derivative.kalman_divergence_process_noise);
  RequirePositive("derivative.kalman_lateral_measurement_noise_radps",
                  derivative.kalman_lateral_measurement_noise_radps);
  RequirePositive("derivative.kalman_divergence_measurement_noise_radps",
                  derivative.kalman_divergence_measurement_noise_radps);
  RequirePositive("derivative.kalman_initial_rate_std_radps2",
                  derivative.kalman_initial_rate_std_radps2);
  RequirePositive("gate.max_jump_radps", gate.max_jump_radps);
  RequireNonNegative("gate.max_rate_radps2", gate.max_rate_radps2);
  if (gate.max_consecutive_rejections < 1 || gate.max_consecutive_rejections > 1000) {
    throw std::invalid_argument("gate.max_consecutive_rejections must be in [1, 1000], got " +
                                std::to_string(gate.max_consecutive_rejections));
  }
  if (gate.persistence_window > 32) {
    throw std::invalid_argument("gate.persistence_window must be in [0, 32], got " +
                                std::to_string(gate.persistence_window));
  }
  if (gate.persistence_window > 0 &&
      (gate.persistent_rejections < 1 || gate.persistent_rejections > gate.persistence_window)) {
    throw std::invalid_argument(
        "gate.persistent_rejections must be in [1, gate.persistence_window = " +
        std::to_string(gate.persistence_window) + "], got " +
        std::to_string(gate.persistent_rejections));
  }
  if (!(std::isfinite(validity.timeout_s) && validity.timeout_s > 0.0 &&
        validity.timeout_s <= 10.0)) {
    throw std::invalid_argument("validity.timeout_s must be in (0, 10], got " +
                                Number(validity.timeout_s));
  }
  if (validity.warmup_samples < 2 || validity.warmup_samples > 1000) {
    // Two samples are the least a derivative needs.
    throw std::invalid_argument("validity.warmup_samples must be in [2, 1000], got " +
                                std::to_string(validity.warmup_samples));
  }
}

FlowEstimator::FlowEstimator(const FlowEstimatorParams& params)
    : params_(Validated(params)),
      lateral_filter_(params.filter.lateral_cutoff_hz),
      divergence_filter_(params.filter.divergence_cutoff_hz),
      kalman_(MakeKalman(params.derivative)) {
  if (params_.derivative.method == DerivativeMethod::kFilteredDifference &&
      params_.derivative.cutoff_hz > 0.0) {
    rate_filter_.emplace(params_.derivative.cutoff_hz);
  }
}

void FlowEstimator::Reset() noexcept {
  running_ = false;
  valid_since_restart_ = 0;
  ForgetRejections();
  lateral_filter_.Clear();
  divergence_filter_.Clear();
  if (rate_filter_) rate_filter_->Clear();
  kalman_.Clear();
}

void FlowEstimator::Restart(const Eigen::Vector3d& flow) noexcept {
  lateral_filter_.Reset(flow.head<2>());
  divergence_filter_.Reset(flow.tail<1>());
  if (rate_filter_) rate_filter_->Reset(Eigen::Vector3d::Zero());
  kalman_.Reset(flow);
  estimate_.flow_radps = flow;
  estimate_.flow_rate_radps2.setZero();
  running_ = true;
  valid_since_restart_ = 0;
  ForgetRejections();
  ++estimate_.restart_count;
}

void FlowEstimator::ForgetRejections() noexcept {
  consecutive_rejections_ = 0;
  rejected_above_ = 0;
  rejected_below_ = 0;
}

bool FlowEstimator::JumpIsReal() const noexcept {
  const FlowEstimatorParams::Gate& gate = params_.gate;
  if (consecutive_rejections_ > gate.max_consecutive_rejections) return true;
  if (gate.persistence_window == 0) return false;
  const std::uint32_t window =
      gate.persistence_window >= 32 ? ~0u : (1u << gate.persistence_window) - 1u;
  const auto count = [window](std::uint32_t bits) {
    return static_cast<std::uint32_t>(std::popcount(bits & window));
  };
  return count(rejected_above_) >= gate.persistent_rejections ||
         count(rejected_below_) >= gate.persistent_rejections;
}

Eigen::Vector3d FlowEstimator::Predicted(double dt_s) const noexcept {
  return estimate_.flow_radps + estimate_.flow_rate_radps2 * dt_s;
}

void FlowEstimator::Filter(const Eigen::Vector3d& input, double dt_s,
                           const std::array<bool, 3>& measured) noexcept {
  if (params_.derivative.method == DerivativeMethod::kKalman) {
    // A channel without a measurement is only propagated: feeding it its own prediction would
    // shrink its covariance as if it had been measured.
    kalman_.Predict(dt_s);
    for (int i = 0; i < 3; ++i) {
      if (measured[static_cast<std::size_t>(i)]) kalman_.Update(i, input(i));
    }
    estimate_.flow_radps = kalman_.value();
    estimate_.flow_rate_radps2 = kalman_.rate();
    return;
  }
  const Eigen::Vector3d previous = estimate_.flow_radps;
  Eigen::Vector3d filtered;
  filtered.head<2>() = lateral_filter_.Step(input.head<2>(), dt_s);
  filtered.tail<1>() = divergence_filter_.Step(input.tail<1>(), dt_s);
  Eigen::Vector3d rate = (filtered - previous) / dt_s;
  if (rate_filter_) rate = rate_filter_->Step(rate, dt_s);
  estimate_.flow_radps = filtered;
  estimate_.flow_rate_radps2 = rate;
}

const FlowEstimate& FlowEstimator::Step(const FlowMeasurement& m) noexcept {
  FlowEstimate& out = estimate_;
  out.rejected = false;
  out.bridged = false;
  out.raw_flow_radps = m.flow_radps;

  // 1. Timing: stamps must advance; a repeated or older stamp changes nothing.
  if (have_stamp_ && !(m.stamp_s > last_stamp_s_)) {
    ++out.refused_count;
    out.valid = false;
    out.status = FlowStatus::kBadTiming;
    return out;
  }
  const double dt_s = have_stamp_ ? m.stamp_s - last_stamp_s_ : 0.0;
  have_stamp_ = true;
  last_stamp_s_ = m.stamp_s;
  out.stamp_s = m.stamp_s;

  if (!have_valid_) last_valid_stamp_s_ = m.stamp_s - dt_s;  // age counts from the first sample
  // A sample flagged valid whose flow is not finite, or beyond what any camera measures, is
  // broken: refused like an invalid one, and counted.
  const bool finite =
      m.flow_radps.allFinite() && m.flow_radps.cwiseAbs().maxCoeff() <= kMaxPlausibleFlowRadps;
  if (m.status == FlowStatus::kValid && !finite) ++out.refused_count;
  const bool usable = m.status == FlowStatus::kValid && finite;
  const double age_s = m.stamp_s - last_valid_stamp_s_;

  // 2. Invalid input: bridge by extrapolation while young enough, else go stale.
  if (!usable) {
    out.age_s = age_s;
    if (running_ && age_s <= params_.validity.timeout_s) {
      Filter(Predicted(dt_s), dt_s, {false, false, false});
      out.bridged = true;
      out.valid = valid_since_restart_ >= params_.validity.warmup_samples;
      out.status = out.valid ? FlowStatus::kValid : FlowStatus::kFirstFrame;
      return out;
    }
    if (running_) Reset();
    out.valid = false;
    if (have_valid_) {
      out.status = FlowStatus::kStale;
    } else {
      out.status = finite ? m.status : FlowStatus::kOutlier;
    }
    return out;
  }
  have_valid_ = true;

  // A valid sample after a long gap, or the very first one: start from it.
  if (!running_ || age_s > params_.validity.timeout_s) {
    Restart(m.flow_radps);
    last_valid_stamp_s_ = m.stamp_s;
    valid_since_restart_ = 1;
    out.age_s = 0.0;
    out.valid = false;
    out.status = FlowStatus::kFirstFrame;
    return out;
  }

  // 3. Gate on the divergence.
  Eigen::Vector3d input = m.flow_radps;
  std::array<bool, 3> measured = {true, true, true};
  if (params_.gate.enabled) {
    const double predicted_z = Predicted(dt_s)(2);
    const double residual = input(2) - predicted_z;
    const double limit = params_.gate.max_jump_radps + params_.gate.max_rate_radps2 * dt_s;
    const bool rejected = std::abs(residual) > limit;
    rejected_above_ = (rejected_above_ << 1) | (rejected && residual > 0.0 ? 1u : 0u);
    rejected_below_ = (rejected_below_ << 1) | (rejected && residual < 0.0 ? 1u : 0u);
    consecutive_rejections_ = rejected ? consecutive_rejections_ + 1 : 0;
    if (rejected) {
      ++out.rejected_count;
      out.rejected = true;
      if (JumpIsReal()) {
        // Persistent: the divergence really changed (e.g. a step in the terrain).
        divergence_filter_.Reset(input.tail<1>());
        kalman_.ResetChannel(2, input(2));
        estimate_.flow_radps(2) = input(2);
        estimate_.flow_rate_radps2(2) = 0.0;
        ForgetRejections();
        valid_since_restart_ = 0;
        ++out.restart_count;
      } else {
        input(2) = predicted_z;
        measured[2] = false;
      }
    }
  }

  // 4. Filter and differentiate.
  Filter(input, dt_s, measured);
  last_valid_stamp_s_ = m.stamp_s;
  if (valid_since_restart_ < params_.validity.warmup_samples) ++valid_since_restart_;

  // 5. Valid once warmed up.
  out.age_s = 0.0;
  out.valid = valid_since_restart_ >= params_.validity.warmup_samples;
  out.status = out.valid ? FlowStatus::kValid : FlowStatus::kFirstFrame;
  return out;
}

}  // namespace flowindi::estimator
