// The estimator core: from the raw optical flow of each frame pair (vision) to the filtered
// output y = [theta_x, theta_y, theta_z] and its derivative y-dot that the INDI controller
// consumes (paper §III, eq. EINDIvirtualFD; §V-A: "a low-pass filter was introduced to
// minimize the estimation noise").
//
// Per sample, in this order:
//  1. timing: a stamp that does not advance is refused (the estimate is kept, flagged invalid;
//     counted in refused_count);
//  2. validity: invalid, non-finite or implausible input (beyond kMaxPlausibleFlowRadps, counted
//     in refused_count when it was flagged valid) is bridged by extrapolation for at most
//     validity.timeout_s after the last valid one, after which the output is invalid (stale)
//     and the filters restart from the next valid sample;
//  3. gate: a divergence that jumps further from the prediction than gate.max_jump_radps +
//     gate.max_rate_radps2 * dt is rejected (counted, replaced by the prediction); after
//     gate.max_consecutive_rejections in a row the jump is taken as real and the divergence
//     channel restarts there; with gate.persistence_window set, also once
//     gate.persistent_rejections of the last persistence_window samples were rejected on the
//     same side of the prediction, however many accepted ones came between: a real change
//     keeps its side while the noise on it lets a sample through now and then, a spike does
//     not;
//  4. filtering and derivative: a second-order prewarped Butterworth low-pass per channel and
//     the difference of its output (default: y and y-dot share the Butterworth's delay, which
//     the controller reproduces on u with the same filter), or a Kalman filter on
//     [theta, theta-dot] per channel, which gives both;
//  5. warm-up: after a (re)start the output stays invalid for validity.warmup_samples samples
//     while the derivative settles, rather than report a made-up rate.
//
// Step() is noexcept and allocates nothing; all memory is held by the object.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include <Eigen/Core>

#include "flowindi/estimator/butterworth.h"
#include "flowindi/estimator/flow_status.h"
#include "flowindi/estimator/kalman_rate.h"

namespace flowindi::estimator {

enum class DerivativeMethod : std::uint8_t {
  kFilteredDifference = 0,  // y-dot = (y_k - y_{k-1}) / dt of the low-passed y
  kKalman = 1,              // y and y-dot from a Kalman filter on [theta, theta-dot]
};

// Field names follow EstimatorConfig (idl/flowindi/config/estimator.proto), so validation
// messages name the field of the file ("filter.divergence_cutoff_hz must be ...").
struct FlowEstimatorParams {
  struct Filter {
    double lateral_cutoff_hz = 5.0;     // [Hz] Butterworth cutoff for theta_x, theta_y
    double divergence_cutoff_hz = 3.0;  // [Hz] Butterworth cutoff for theta_z
    bool operator==(const Filter&) const = default;
  } filter;
  struct Derivative {
    DerivativeMethod method = DerivativeMethod::kFilteredDifference;
    double cutoff_hz = 0.0;  // [Hz] extra low-pass on the difference; 0: none
    // Kalman filter: spectral density of the white noise driving d(theta-dot)/dt [rad^2/s^5]
    double kalman_lateral_process_noise = 4.0;
    double kalman_divergence_process_noise = 1.0;
    double kalman_lateral_measurement_noise_radps = 0.02;     // [rad/s] per raw sample
    double kalman_divergence_measurement_noise_radps = 0.05;  // [rad/s] per raw sample
    double kalman_initial_rate_std_radps2 = 0.5;              // [rad/s^2] at a restart
    bool operator==(const Derivative&) const = default;
  } derivative;
  struct Gate {
    bool enabled = true;
    double max_jump_radps = 0.5;                    // [rad/s] beyond the rate limit
    double max_rate_radps2 = 5.0;                   // [rad/s^2] plausible |d theta_z / dt|
    std::uint32_t max_consecutive_rejections = 10;  // then the jump is accepted
    std::uint32_t persistence_window = 6;           // [samples] in [0, 32]; 0: off
    std::uint32_t persistent_rejections = 4;        // same-side rejections in the window, then
                                                    // the jump is accepted; in [1, window]
    bool operator==(const Gate&) const = default;
  } gate;
  struct Validity {
    double timeout_s = 0.1;            // [s] bridge invalid input at most this long
    std::uint32_t warmup_samples = 5;  // [-] valid samples after a restart before valid
    bool operator==(const Validity&) const = default;
  } validity;

  // Throws std::invalid_argument naming the field, e.g.
  // "filter.divergence_cutoff_hz must be finite and > 0, got -1".
  void Validate() const;
  bool operator==(const FlowEstimatorParams&) const = default;
};

struct FlowMeasurement {
  double stamp_s = 0.0;                                  // [s] stamp of the frame (source clock)
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();  // [rad/s] raw theta_x, theta_y, theta_z
  FlowStatus status = FlowStatus::kFirstFrame;           // kValid if flow_radps may be used
};

struct FlowEstimate {
  double stamp_s = 0.0;                                        // [s] of the last input
  Eigen::Vector3d flow_radps = Eigen::Vector3d::Zero();        // [rad/s] filtered y
  Eigen::Vector3d flow_rate_radps2 = Eigen::Vector3d::Zero();  // [rad/s^2] y-dot
  Eigen::Vector3d raw_flow_radps = Eigen::Vector3d::Zero();    // [rad/s] the input, for logs
  double age_s = 0.0;                           // [s] since the last accepted valid input
  bool valid = false;                           // y and y-dot may be used
  FlowStatus status = FlowStatus::kFirstFrame;  // why not, if !valid
  bool rejected = false;                        // this sample's divergence was rejected by the gate
  bool bridged = false;              // this output was extrapolated over an invalid input
  std::uint32_t rejected_count = 0;  // [-] gate rejections since construction
  // [-] samples refused before any filter since construction: flagged valid but not finite or
  // beyond kMaxPlausibleFlowRadps (flow_status.h), or stamped at or before the previous one
  std::uint32_t refused_count = 0;
  std::uint32_t restart_count = 0;   // [-] filter restarts since construction
};

class FlowEstimator {
 public:
  // Validates params (throws std::invalid_argument).
  explicit FlowEstimator(const FlowEstimatorParams& params);

  // Filters one raw sample; one estimate per sample, whatever its validity.
  const FlowEstimate& Step(const FlowMeasurement& measurement) noexcept;

  // Forgets the filter state (not the counters): the next valid sample restarts.
  void Reset() noexcept;

  const FlowEstimate& estimate() const noexcept { return estimate_; }
  const FlowEstimatorParams& params() const noexcept { return params_; }

 private:
  void Restart(const Eigen::Vector3d& flow) noexcept;
  // Steps the filters; measured[i] false: channel i has no measurement (bridged or rejected),
  // input(i) is its prediction.
  void Filter(const Eigen::Vector3d& input, double dt_s,
              const std::array<bool, 3>& measured) noexcept;
  Eigen::Vector3d Predicted(double dt_s) const noexcept;
  // The gate's verdict on the rejections so far: the jump is real (step 3).
  bool JumpIsReal() const noexcept;
  void ForgetRejections() noexcept;

  FlowEstimatorParams params_;
  ButterworthLowPass<2> lateral_filter_;
  ButterworthLowPass<1> divergence_filter_;
  std::optional<ButterworthLowPass<3>> rate_filter_;
  KalmanRateFilter<3> kalman_;

  FlowEstimate estimate_;
  bool running_ = false;     // filters hold a state
  bool have_stamp_ = false;  // a previous sample exists (for dt)
  bool have_valid_ = false;  // a valid sample was seen since construction
  double last_stamp_s_ = 0.0;
  double last_valid_stamp_s_ = 0.0;
  std::uint32_t valid_since_restart_ = 0;
  std::uint32_t consecutive_rejections_ = 0;
  // The gate's last samples, newest in bit 0: rejected above / below the prediction.
  std::uint32_t rejected_above_ = 0;
  std::uint32_t rejected_below_ = 0;
};

}  // namespace flowindi::estimator
