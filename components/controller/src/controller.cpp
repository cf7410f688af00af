#include "flowindi/controller/controller.h"

#include <algorithm>
#include <cmath>

namespace flowindi::controller {
namespace {

using Vector1 = Eigen::Matrix<double, 1, 1>;

Vector1 Scalar(double value) {
  Vector1 v;
  v[0] = value;
  return v;
}

// cos(x) by its Taylor series to x^8: within 2e-6 for |x| <= 1.2 rad, the widest attitude limit
// Params::Validate() allows, which is ample for a height threshold and a third of the cost of
// std::cos on the per-step path.
double CosOfAttitude(double x) {
  const double x2 = x * x;
  return 1.0 + x2 * (-1.0 / 2 + x2 * (1.0 / 24 + x2 * (-1.0 / 720 + x2 * (1.0 / 40320))));
}

bool BitIdentical(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // Deliberately exact: a live estimator never repeats its output to the last bit.
  return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

}  // namespace

const char* VariantName(Variant variant) {
  switch (variant) {
    case Variant::kProposedInverse: return "proposed";
    case Variant::kConventional: return "conventional";
  }
  return "unknown";
}

const char* LawName(Law law) {
  switch (law) {
    case Law::kIndi: return "indi";
    case Law::kFlowPid: return "flow_pid";
    case Law::kAdaptiveGain: return "adaptive_gain";
  }
  return "unknown";
}

const char* SetpointResultName(SetpointResult result) {
  switch (result) {
    case SetpointResult::kAccepted: return "accepted";
    case SetpointResult::kRejectedNonfinite: return "rejected: theta* not finite";
    case SetpointResult::kRejectedOutOfRange:
      return "rejected: theta* beyond safety.max_setpoint_radps";
    case SetpointResult::kRejectedNotDescending: return "rejected: land needs theta_z* < 0";
    case SetpointResult::kRejectedTransition: return "rejected: not allowed in this mode";
    case SetpointResult::kRejectedUnknown: return "rejected: unknown mode request";
  }
  return "unknown";
}

Controller::Controller(const ControllerParams& params) : params_(params) {
  params_.Validate();
  initial_inverse_ = InitialEffectivenessInverse(params_);

  const LimitParams& limits = params_.limits;
  IndiLaw<3>::Settings mimo;
  mimo.kp = params_.gains.kp;
  mimo.ki = params_.gains.ki;
  mimo.kd = params_.gains.kd;
  mimo.integral_limit = params_.gains.integral_limit_rad;
  mimo.u_min = Eigen::Vector3d(-limits.max_pitch_rad, -limits.max_roll_rad, limits.min_thrust_N);
  mimo.u_max = Eigen::Vector3d(limits.max_pitch_rad, limits.max_roll_rad, limits.max_thrust_N);
  mimo.excitation_amplitude = params_.rls.excitation_radps2;
  mimo.excitation_instrument = params_.rls.excitation_instrument;
  mimo.excitation_hold_steps = params_.rls.excitation_hold_steps;
  mimo.sync_cutoff_hz = params_.sync.cutoff_hz;
  mimo.actuator_natural_frequency_radps =
      Eigen::Vector3d(params_.sync.attitude_natural_frequency_radps,
                      params_.sync.attitude_natural_frequency_radps, 0.0);
  mimo.actuator_damping =
      Eigen::Vector3d(params_.sync.attitude_damping, params_.sync.attitude_damping, 1.0);
  mimo.actuator_time_constant_s = Eigen::Vector3d(0.0, 0.0, params_.sync.thrust_time_constant_s);
  mimo.predict_with_divergence = params_.rls.predict_with_divergence;
  mimo.divergence_scale = params_.vehicle.flow_scale.z();
  law3_ = IndiLaw<3>(mimo, params_.estimator, params_.rls);

  IndiLaw<1>::Settings vertical;
  vertical.kp = Scalar(params_.gains.kp.z());
  vertical.ki = Scalar(params_.gains.ki.z());
  vertical.kd = Scalar(params_.gains.kd.z());
  vertical.integral_limit = Scalar(params_.gains.integral_limit_rad.z());
  vertical.u_min = Scalar(limits.min_thrust_N);
  vertical.u_max = Scalar(limits.max_thrust_N);
  vertical.excitation_amplitude = Scalar(params_.rls.excitation_radps2.z());
  vertical.excitation_instrument = params_.rls.excitation_instrument;
  vertical.excitation_hold_steps = params_.rls.excitation_hold_steps;
  vertical.sync_cutoff_hz = Scalar(params_.sync.cutoff_hz.z());
  vertical.actuator_time_constant_s = Scalar(params_.sync.thrust_time_constant_s);
  vertical.predict_with_divergence = params_.rls.predict_with_divergence;
  vertical.divergence_scale = params_.vehicle.flow_scale.z();
  law1_ = IndiLaw<1>(vertical, params_.estimator, params_.rls);
  height_fusion_ = HeightFusion(params_.safety.height_fusion, params_.vehicle.flow_scale.z());

  // The baselines: the same limits; input i of flow axis i, with the sign of eq. linearG's
  // diagonal (pitch +, roll −, thrust +).
  const FlowPidParams& pid = params_.flow_pid;
  FlowPidLaw<3>::Settings pid3;
  pid3.kp = pid.kp;
  pid3.ki = pid.ki;
  pid3.kd = pid.kd;
  pid3.integral_limit = pid.integral_limit_rad;
  pid3.sign = Eigen::Vector3d(1.0, -1.0, 1.0);
  pid3.u_min = mimo.u_min;
  pid3.u_max = mimo.u_max;
  flow_pid3_ = FlowPidLaw<3>(pid3);
  FlowPidLaw<1>::Settings pid1;
  pid1.kp = Scalar(pid.kp.z());
  pid1.ki = Scalar(pid.ki.z());
  pid1.kd = Scalar(pid.kd.z());
  pid1.integral_limit = Scalar(pid.integral_limit_rad.z());
  pid1.u_min = vertical.u_min;
  pid1.u_max = vertical.u_max;
  flow_pid1_ = FlowPidLaw<1>(pid1);

  const AdaptiveGainParams& adaptive = params_.adaptive_gain;
  HeightGaugeSettings gauge;
  gauge.mass_kg = params_.vehicle.mass_kg;
  gauge.flow_scale_z = params_.vehicle.flow_scale.z();
  gauge.excitation_amplitude = adaptive.excitation_radps2;
  gauge.excitation_hold_steps = adaptive.excitation_hold_steps;
  gauge.forgetting_factor = adaptive.forgetting_factor;
  gauge.correction_gain = adaptive.correction_gain;
  gauge.max_correction_step = adaptive.max_correction_step;
  gauge.min_height_m = adaptive.min_height_m;
  gauge.max_height_m = adaptive.max_height_m;
  gauge.sync_cutoff_hz = params_.sync.cutoff_hz.z();
  gauge.thrust_time_constant_s = params_.sync.thrust_time_constant_s;
  AdaptiveGainLaw<3>::Settings adaptive3;
  adaptive3.kp = adaptive.gains.kp;
  adaptive3.ki = adaptive.gains.ki;
  adaptive3.kd = adaptive.gains.kd;
  adaptive3.integral_limit = adaptive.gains.integral_limit_rad;
  adaptive3.u_min = mimo.u_min;
  adaptive3.u_max = mimo.u_max;
  adaptive3.gauge = gauge;
  adaptive3_ = AdaptiveGainLaw<3>(adaptive3);
  AdaptiveGainLaw<1>::Settings adaptive1;
  adaptive1.kp = Scalar(adaptive.gains.kp.z());
  adaptive1.ki = Scalar(adaptive.gains.ki.z());
  adaptive1.kd = Scalar(adaptive.gains.kd.z());
  adaptive1.integral_limit = Scalar(adaptive.gains.integral_limit_rad.z());
  adaptive1.u_min = vertical.u_min;
  adaptive1.u_max = vertical.u_max;
  adaptive1.gauge = gauge;
  adaptive1_ = AdaptiveGainLaw<1>(adaptive1);

  Engage();  // so that telemetry shows the initial estimate before the first engagement
  output_.variant = params_.estimator;
  output_.law = params_.law;
  output_.dims = static_cast<std::uint8_t>(params_.dims);
  PassiveCommand();
  FillEstimatorTelemetry();
}

Eigen::Vector3d Controller::TrimCommand() const noexcept {
  const double hover =
      status_.hover_thrust_N > 0.0 ? status_.hover_thrust_N : params_.vehicle.HoverThrustN();
  return Eigen::Vector3d(0.0, 0.0, hover);
}

void Controller::Engage() noexcept {
  const Eigen::Vector3d trim = TrimCommand();
  switch (params_.law) {
    case Law::kFlowPid:
      if (params_.dims == 3) {
        flow_pid3_.Engage(trim);
      } else {
        flow_pid1_.Engage(Scalar(trim.z()));
      }
      break;
    case Law::kAdaptiveGain: {
      // G^-1 of eq. linearG at level hover per metre, and the initial estimate's height.
      const VehicleParams& vehicle = params_.vehicle;
      const Eigen::Vector3d per_m(vehicle.mass_kg / (vehicle.flow_scale.x() * trim.z()),
                                  -vehicle.mass_kg / (vehicle.flow_scale.y() * trim.z()),
                                  vehicle.mass_kg / vehicle.flow_scale.z());
      const double height_m = initial_inverse_(2, 2) / per_m.z();
      if (params_.dims == 3) {
        adaptive3_.Engage(trim, per_m, height_m);
      } else {
        adaptive1_.Engage(Scalar(trim.z()), Scalar(per_m.z()), height_m);
      }
      break;
    }
    case Law::kIndi:
    default:
      if (params_.dims == 3) {
        law3_.Engage(trim, initial_inverse_);
      } else {
        law1_.Engage(Scalar(trim.z()), Eigen::Matrix<double, 1, 1>(initial_inverse_(2, 2)));
      }
      break;
  }
  command_ = trim;
  command_saturation_ = 0;
  final_approach_ = false;
  last_shutdown_height_m_ = -1.0;
  thrust_reference_N_ = trim.z();
  updates_since_engage_ = 0;
  low_height_count_ = 0;
  // The fused height starts from the height the initial estimate assumes (eq. linearG at level
  // hover), a prior that the identified height then corrects.
  height_fusion_.Reset(initial_inverse_(2, 2) * params_.vehicle.flow_scale.z() /
                       params_.vehicle.mass_kg);
  fault_active_ = false;
}

void Controller::EnterMode(Mode mode) noexcept {
  if (mode == mode_) return;
  if (mode == Mode::kDisarmed || mode == Mode::kIdle) armed_ = false;
  if (mode == Mode::kTouchdown) touchdown_timer_started_ = false;
  mode_ = mode;
}

SetpointResult Controller::ValidateSetpoint(const Eigen::Vector3d& flow) const noexcept {
  if (!flow.allFinite()) return SetpointResult::kRejectedNonfinite;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(flow[i]) > params_.safety.max_setpoint_radps[i]) {
      return SetpointResult::kRejectedOutOfRange;
    }
  }
  return SetpointResult::kAccepted;
}

SetpointResult Controller::HandleSetpoint(const SetpointInput& setpoint) noexcept {
  const bool engaged = IsEngaged(mode_);
  const bool may_engage = engaged || (mode_ == Mode::kIdle && armed_ && !status_.failsafe);
  SetpointResult result = SetpointResult::kAccepted;
  switch (setpoint.request) {
    case ModeRequest::kNone:
      result = ValidateSetpoint(setpoint.flow_radps);
      if (result == SetpointResult::kAccepted && mode_ == Mode::kLand &&
          !(setpoint.flow_radps.z() < 0.0)) {
        result = SetpointResult::kRejectedNotDescending;
      }
      if (result == SetpointResult::kAccepted) setpoint_ = setpoint.flow_radps;
      break;
    case ModeRequest::kArm:
      if (mode_ == Mode::kIdle || mode_ == Mode::kDisarmed) {
        EnterMode(Mode::kIdle);
        armed_ = true;
      } else if (!engaged) {
        result = SetpointResult::kRejectedTransition;
      }
      break;
    case ModeRequest::kDisarm:
      if (engaged) {
        result = SetpointResult::kRejectedTransition;  // in flight: abort, never motors off
      } else {
        EnterMode(Mode::kDisarmed);
      }
      break;
    case ModeRequest::kHover:
    case ModeRequest::kTrack:
    case ModeRequest::kLand: {
      if (!may_engage) {
        result = SetpointResult::kRejectedTransition;
        break;
      }
      Mode target = Mode::kHover;
      if (setpoint.request != ModeRequest::kHover) {
        result = ValidateSetpoint(setpoint.flow_radps);
        if (result != SetpointResult::kAccepted) break;
        if (setpoint.request == ModeRequest::kLand && !(setpoint.flow_radps.z() < 0.0)) {
          result = SetpointResult::kRejectedNotDescending;
          break;
        }
        setpoint_ = setpoint.flow_radps;
        target = setpoint.request == ModeRequest::kLand ? Mode::kLand : Mode::kTrack;
      }
      if (!engaged) Engage();
      EnterMode(target);
      break;
    }
    case ModeRequest::kAbort: EnterMode(Mode::kFailsafe); break;
    case ModeRequest::kReset:
      if (engaged) {
        result = SetpointResult::kRejectedTransition;
      } else {
        EnterMode(Mode::kIdle);
      }
      break;
    default: result = SetpointResult::kRejectedUnknown; break;
  }
  if (result != SetpointResult::kAccepted) {
    pending_faults_ |= fault::kSetpointRejected;
    ++counters_.rejected_setpoints;
  }
  return result;
}

bool Controller::HandleStatus(const StatusInput& status) noexcept {
  status_ = status;
  bool usable = true;
  // Written so that NaN fails the test: 0 (not known) and anything up to the thrust limit pass.
  if (!(status_.hover_thrust_N >= 0.0 && status_.hover_thrust_N <= params_.limits.max_thrust_N)) {
    status_.hover_thrust_N = 0.0;
    usable = false;
  }
  // Negative: no sonar, as VehicleStatus.idl has it.
  if (!(status_.sonar_height_m <= kMaxSonarHeightM)) {
    status_.sonar_height_m = -1.0;
    usable = false;
  }
  if (!usable) ++counters_.rejected_statuses;
  if (!IsEngaged(mode_)) return usable;
  if (status_.failsafe) {
    EnterMode(Mode::kFailsafe);
  } else if (status_.landed) {
    EnterMode(Mode::kTouchdown);
  }
  return usable;
}

Controller::InputCheck Controller::CheckInput(const FlowInput& input, double now_s) noexcept {
  InputCheck check = InputCheck::kOk;
  // Sum of products with 0: NaN and infinity survive, anything finite becomes 0. One test.
  const double probe = 0.0 * (input.flow_radps.x() + input.flow_radps.y() + input.flow_radps.z() +
                              input.flow_rate_radps2.x() + input.flow_rate_radps2.y() +
                              input.flow_rate_radps2.z() + input.age_s);
  const bool finite = probe == 0.0;
  const bool plausible =
      input.flow_radps.cwiseAbs().maxCoeff() <= estimator::kMaxPlausibleFlowRadps &&
      input.flow_rate_radps2.cwiseAbs().maxCoeff() <= estimator::kMaxPlausibleFlowRateRadps2;
  const SafetyParams& safety = params_.safety;
  bool stale = have_seen_ &&
               (input.stamp_ns <= last_stamp_ns_ || input.source_stamp_ns <= last_source_stamp_ns_);
  stale = stale || input.age_s > safety.max_input_age_s;
  if (std::isfinite(now_s)) {
    stale = stale || now_s - static_cast<double>(input.stamp_ns) * 1e-9 > safety.max_input_age_s;
  }
  if (safety.frozen_sample_limit > 0) {
    const bool identical = have_seen_ && BitIdentical(input.flow_radps, seen_flow_) &&
                           BitIdentical(input.flow_rate_radps2, seen_flow_rate_);
    identical_samples_ = identical ? identical_samples_ + 1 : 0;
    stale = stale || identical_samples_ + 1 >= safety.frozen_sample_limit;
  }
  if (!finite) {
    check = InputCheck::kNonfinite;
  } else if (!plausible) {
    check = InputCheck::kOutOfRange;
  } else if (!input.valid) {
    check = InputCheck::kInvalid;
  } else if (stale) {
    check = InputCheck::kStale;
  }

  if (!have_seen_ || input.stamp_ns > last_stamp_ns_) last_stamp_ns_ = input.stamp_ns;
  if (!have_seen_ || input.source_stamp_ns > last_source_stamp_ns_) {
    last_source_stamp_ns_ = input.source_stamp_ns;
  }
  seen_flow_ = input.flow_radps;
  seen_flow_rate_ = input.flow_rate_radps2;
  have_seen_ = true;
  return check;
}

void Controller::PassiveCommand() noexcept {
  switch (mode_) {
    case Mode::kTouchdown:
    case Mode::kDisarmed: command_.setZero(); break;
    case Mode::kFailsafe:
    case Mode::kIdle:
    default: command_ = TrimCommand(); break;
  }
  command_saturation_ = 0;
}

void Controller::FlyStep(const FlowInput& input, double dt_s, bool pairable,
                         const AppliedInput* applied, std::uint32_t* faults) noexcept {
  switch (params_.law) {
    case Law::kFlowPid: FlyFlowPid(input, dt_s); break;
    case Law::kAdaptiveGain: FlyAdaptiveGain(input, dt_s, pairable); break;
    case Law::kIndi:
    default: FlyIndi(input, dt_s, pairable, applied, faults); break;
  }
}

void Controller::FlyFlowPid(const FlowInput& input, double dt_s) noexcept {
  const Eigen::Vector3d setpoint =
      mode_ == Mode::kHover ? Eigen::Vector3d::Zero() : Eigen::Vector3d(setpoint_);
  // A fixed-gain PID has no virtual control: telemetry shows 0.
  if (params_.dims == 3) {
    FlowPidLaw<3>::Result result;
    flow_pid3_.Step(input.flow_radps, input.flow_rate_radps2, setpoint, dt_s, &result);
    TakeStep(result.u, result.saturated_mask, Eigen::Vector3d::Zero(), -flow_pid3_.integral());
  } else {
    FlowPidLaw<1>::Result result;
    flow_pid1_.Step(Scalar(input.flow_radps.z()), Scalar(input.flow_rate_radps2.z()),
                    Scalar(setpoint.z()), dt_s, &result);
    TakeVerticalStep(result.u[0], result.saturated_mask != 0, 0.0, -flow_pid1_.integral()[0]);
  }
}

void Controller::TakeStep(const Eigen::Vector3d& u, std::uint8_t saturated_mask,
                          const Eigen::Vector3d& virtual_control,
                          const Eigen::Vector3d& integral) noexcept {
  command_ = u;
  command_saturation_ = saturated_mask;  // bits pitch 1, roll 2, thrust 4
  output_.virtual_control_radps2 = virtual_control;
  output_.integral_rad = integral;
}

void Controller::TakeVerticalStep(double thrust_N, bool saturated, double virtual_control,
                                  double integral) noexcept {
  command_ = Eigen::Vector3d(0.0, 0.0, thrust_N);
  command_saturation_ = saturated ? saturation::kThrust : 0;
  output_.virtual_control_radps2 = Eigen::Vector3d(0.0, 0.0, virtual_control);
  output_.integral_rad = Eigen::Vector3d(0.0, 0.0, integral);
}

void Controller::FlyAdaptiveGain(const FlowInput& input, double dt_s, bool pairable) noexcept {
  const Eigen::Vector3d setpoint =
      mode_ == Mode::kHover ? Eigen::Vector3d::Zero() : Eigen::Vector3d(setpoint_);
  bool corrected = false;
  if (params_.dims == 3) {
    AdaptiveGainLaw<3>::Result result;
    adaptive3_.Step(input.flow_radps, input.flow_rate_radps2, setpoint, dt_s, pairable, &result);
    TakeStep(result.u, result.saturated_mask, result.virtual_control, adaptive3_.integral());
    corrected = result.corrected;
  } else {
    AdaptiveGainLaw<1>::Result result;
    adaptive1_.Step(Scalar(input.flow_radps.z()), Scalar(input.flow_rate_radps2.z()),
                    Scalar(setpoint.z()), dt_s, pairable, &result);
    TakeVerticalStep(result.u[0], result.saturated_mask != 0, result.virtual_control[0],
                     adaptive1_.integral()[0]);
    corrected = result.corrected;
  }
  output_.identified = corrected;
  if (corrected) {
    ++updates_since_engage_;
    ++counters_.identification_updates;
  }
}

void Controller::BreakHistory() noexcept {
  switch (params_.law) {
    case Law::kFlowPid: break;  // no increments to pair
    case Law::kAdaptiveGain:
      if (params_.dims == 3) {
        adaptive3_.BreakHistory();
      } else {
        adaptive1_.BreakHistory();
      }
      break;
    case Law::kIndi:
    default:
      if (params_.dims == 3) {
        law3_.BreakHistory();
      } else {
        law1_.BreakHistory();
      }
      break;
  }
}

void Controller::FlyIndi(const FlowInput& input, double dt_s, bool pairable,
                         const AppliedInput* applied, std::uint32_t* faults) noexcept {
  const Eigen::Vector3d setpoint =
      mode_ == Mode::kHover ? Eigen::Vector3d::Zero() : Eigen::Vector3d(setpoint_);
  // The inputs taken as measured: bits pitch 1, roll 2, thrust 4, where the vehicle reported them.
  const AppliedInputParams& sources = params_.applied_input;
  const bool attitude_wanted = params_.dims == 3 && sources.attitude == InputSource::kMeasured;
  const bool thrust_wanted = sources.thrust == InputSource::kMeasured;
  const bool attitude = attitude_wanted && applied != nullptr && applied->attitude_known &&
                        std::isfinite(applied->pitch_rad) && std::isfinite(applied->roll_rad);
  const bool thrust =
      thrust_wanted && applied != nullptr && applied->thrust_known && std::isfinite(applied->thrust_N);
  if ((attitude_wanted && !attitude) || (thrust_wanted && !thrust)) {
    ++counters_.applied_input_missing;
  }
  const Eigen::Vector3d measured =
      applied != nullptr ? Eigen::Vector3d(applied->pitch_rad, applied->roll_rad, applied->thrust_N)
                         : Eigen::Vector3d::Zero();
  UpdateResult update = UpdateResult::kNoExcitation;
  bool offered = false;
  if (params_.dims == 3) {
    const auto mask = static_cast<std::uint8_t>((attitude ? 3u : 0u) | (thrust ? 4u : 0u));
    law3_.Step(input.flow_radps, input.flow_rate_radps2, setpoint, dt_s, pairable, measured, mask,
               &result3_);
    TakeStep(result3_.u, result3_.saturated_mask, result3_.virtual_control, law3_.integral());
    update = result3_.update;
    offered = result3_.identified;
  } else {
    law1_.Step(Scalar(input.flow_radps.z()), Scalar(input.flow_rate_radps2.z()),
               Scalar(setpoint.z()), dt_s, pairable, Scalar(measured.z()),
               thrust ? std::uint8_t{1} : std::uint8_t{0}, &result1_);
    TakeVerticalStep(result1_.u[0], result1_.saturated_mask != 0, result1_.virtual_control[0],
                     law1_.integral()[0]);
    update = result1_.update;
    offered = result1_.identified;
  }
  // The thrust flown lately, its mean over about a second: what the final approach commits to.
  thrust_reference_N_ += std::min(1.0, dt_s / 1.0) * (command_.z() - thrust_reference_N_);
  output_.identified = offered && update == UpdateResult::kUpdated;
  if (update == UpdateResult::kUpdated) {
    ++updates_since_engage_;
    ++counters_.identification_updates;
  } else if (update == UpdateResult::kIllConditioned) {
    *faults |= fault::kIllConditioned;
    ++counters_.ill_conditioned_inversions;
  }
}

double Controller::HeightEstimate() const noexcept {
  const SafetyParams& safety = params_.safety;
  switch (safety.height_source) {
    case HeightSource::kIdentified: {
      if (params_.law == Law::kAdaptiveGain) {
        // The height the gains follow: predicted from the divergence from engagement on.
        return params_.dims == 3 ? adaptive3_.height_m() : adaptive1_.height_m();
      }
      if (params_.law != Law::kIndi) return -1.0;  // refused by Validate()
      if (updates_since_engage_ < safety.low_height_confirm_samples) return -1.0;
      const double mass = params_.vehicle.mass_kg;
      const double c_z = params_.vehicle.flow_scale.z();
      const double tilt = CosOfAttitude(command_.x()) * CosOfAttitude(command_.y());
      // eq. linearG: the MIMO G† has (G†)_zz = M h cos(phi) cos(theta) / c_z (the thrust row of
      // the inverse is the thrust direction); the vertical-only G† is M h / (c_z cos cos).
      const double height = params_.dims == 3
                                ? law3_.estimator().applied_inverse()(2, 2) * c_z / (mass * tilt)
                                : law1_.estimator().applied_inverse()(0, 0) * c_z * tilt / mass;
      return std::isfinite(height) && height >= 0.0 ? height : -1.0;
    }
    case HeightSource::kSonar: return status_.sonar_height_m;
    case HeightSource::kNone:
    default: return -1.0;
  }
}

void Controller::UpdateFinalApproach(double height_m, std::int64_t stamp_ns) noexcept {
  const SafetyParams& safety = params_.safety;
  if (final_approach_ || mode_ != Mode::kLand || !(safety.final_approach_height_m > 0.0) ||
      !(height_m >= 0.0) || height_m >= safety.final_approach_height_m) {
    return;
  }
  StartFinalApproach(stamp_ns);
}

bool Controller::FinalApproachOnFlowLoss(std::int64_t stamp_ns) noexcept {
  const double below = params_.safety.final_approach_flow_loss_height_m;
  if (mode_ != Mode::kLand || !(below > 0.0) || !(last_shutdown_height_m_ >= 0.0) ||
      last_shutdown_height_m_ >= below) {
    return false;
  }
  StartFinalApproach(stamp_ns);
  return true;
}

void Controller::StartFinalApproach(std::int64_t stamp_ns) noexcept {
  final_approach_ = true;
  final_approach_since_ns_ = stamp_ns;
  final_approach_thrust_N_ =
      thrust_reference_N_ * (1.0 - params_.safety.final_approach_thrust_deficit);
}

void Controller::FinalApproachStep(const FlowInput& input, bool accepted, double dt_s) noexcept {
  command_ = Eigen::Vector3d(0.0, 0.0, final_approach_thrust_N_);
  command_saturation_ = 0;
  output_.virtual_control_radps2.setZero();
  // The height goes on being reported (the flow's, for the log); it decides nothing now.
  output_.height_estimate_m = accepted ? ShutdownHeight(input.flow_radps.z(), dt_s) : -1.0;
  if (static_cast<double>(last_stamp_ns_ - final_approach_since_ns_) * 1e-9 >=
      params_.safety.final_approach_timeout_s) {
    EnterMode(Mode::kFailsafe);
    PassiveCommand();
  }
}

double Controller::ShutdownHeight(double flow_z_radps, double dt_s) noexcept {
  const double identified = HeightEstimate();
  if (!params_.safety.height_fusion.enabled) return identified;
  const double fused = height_fusion_.Update(flow_z_radps, dt_s, identified);
  return fused > 0.0 ? std::max(identified, fused) : identified;
}

void Controller::FillEstimatorTelemetry() noexcept {
  if (params_.law == Law::kFlowPid) {
    output_.effectiveness.setZero();
    output_.effectiveness_inverse.setZero();
    output_.covariance_trace = 0.0;
    return;
  }
  if (params_.law == Law::kAdaptiveGain) {
    // G^-1 of eq. linearG at the gauged height, and G.
    const Eigen::Vector3d inverse = params_.dims == 3
                                        ? adaptive3_.inverse()
                                        : Eigen::Vector3d(0.0, 0.0, adaptive1_.inverse()[0]);
    output_.effectiveness_inverse = inverse.asDiagonal();
    output_.effectiveness.setZero();
    for (int i = 0; i < 3; ++i) {
      if (inverse[i] != 0.0) output_.effectiveness(i, i) = 1.0 / inverse[i];
    }
    output_.covariance_trace = 0.0;
    return;
  }
  if (params_.dims == 3) {
    output_.effectiveness = law3_.estimator().identified();
    output_.effectiveness_inverse = law3_.estimator().applied_inverse();
    output_.covariance_trace = law3_.estimator().covariance_trace();
  } else {
    output_.effectiveness.setZero();
    output_.effectiveness_inverse.setZero();
    output_.effectiveness(2, 2) = law1_.estimator().identified()(0, 0);
    output_.effectiveness_inverse(2, 2) = law1_.estimator().applied_inverse()(0, 0);
    output_.covariance_trace = law1_.estimator().covariance_trace();
  }
}

const StepOutput& Controller::Step(const FlowInput& input, double now_s,
                                   const AppliedInput* applied) noexcept {
  ++counters_.steps;
  std::uint32_t faults = pending_faults_;
  pending_faults_ = 0;
  output_.identified = false;

  const InputCheck check = CheckInput(input, now_s);
  const bool accepted = check == InputCheck::kOk;
  double dt_s = 0.0;
  bool pairable = false;
  if (accepted) {
    if (have_accepted_) {
      dt_s = static_cast<double>(input.stamp_ns - last_accepted_stamp_ns_) * 1e-9;
      pairable = dt_s <= params_.safety.max_sample_gap_s;
      // Integrate over at most one nominal gap: after an outage the integral must not jump.
      if (dt_s > params_.safety.max_sample_gap_s) dt_s = params_.safety.max_sample_gap_s;
    }
    have_accepted_ = true;
    last_accepted_stamp_ns_ = input.stamp_ns;
    // A node clock behind the sample it reads is late (sim/clock comes on its own reader), not
    // the sample early: the fault timeout must not count that lag as time without good input.
    last_good_time_s_ =
        std::isfinite(now_s) ? std::max(now_s, static_cast<double>(input.stamp_ns) * 1e-9) : now_s;
    last_flow_ = input.flow_radps;
    last_flow_rate_ = input.flow_rate_radps2;
  } else {
    switch (check) {
      case InputCheck::kNonfinite:
        faults |= fault::kNonfiniteInput;
        ++counters_.nonfinite_inputs;
        break;
      case InputCheck::kInvalid:
        faults |= fault::kInvalidFlow;
        ++counters_.invalid_inputs;
        break;
      case InputCheck::kOutOfRange:
        faults |= fault::kInvalidFlow;
        ++counters_.implausible_inputs;
        break;
      case InputCheck::kStale:
      default:
        faults |= fault::kStaleInput;
        ++counters_.stale_inputs;
        break;
    }
  }

  output_.height_estimate_m = -1.0;
  if (IsEngaged(mode_) && final_approach_) {
    FinalApproachStep(input, accepted, dt_s);
  } else if (IsEngaged(mode_)) {
    if (accepted) {
      fault_active_ = false;
      FlyStep(input, dt_s, pairable, applied, &faults);
      output_.height_estimate_m = ShutdownHeight(input.flow_radps.z(), dt_s);
      last_shutdown_height_m_ = output_.height_estimate_m;
      UpdateFinalApproach(output_.height_estimate_m, input.stamp_ns);
      const SafetyParams& safety = params_.safety;
      const double height = output_.height_estimate_m;
      // Only a landing ends in the shutdown: hovering or tracking low is the operator's call.
      low_height_count_ =
          mode_ == Mode::kLand && height >= 0.0 && height < safety.low_height_shutdown_m
              ? low_height_count_ + 1
              : 0;
      if (low_height_count_ >= safety.low_height_confirm_samples) {
        faults |= fault::kLowHeightShutdown;
        EnterMode(Mode::kTouchdown);
        PassiveCommand();
      }
    } else if (FinalApproachOnFlowLoss(last_stamp_ns_)) {
      FinalApproachStep(input, accepted, dt_s);
    } else {
      // Hold the last safe command; the next good sample does not pair across the gap.
      faults |= fault::kCommandHeld;
      ++counters_.held_commands;
      BreakHistory();
      if (!fault_active_) {
        fault_active_ = true;
        fault_since_s_ =
            have_accepted_ && std::isfinite(last_good_time_s_) ? last_good_time_s_ : now_s;
        fault_since_stamp_ns_ = have_accepted_ ? last_accepted_stamp_ns_ : last_stamp_ns_;
      }
      // How long without good input: on the stamps while they advance (the estimator reports
      // bad samples), on the node's clock while they do not (a frozen estimator). Either may
      // lag in lockstep; the larger one counts.
      const double by_stamps_s = static_cast<double>(last_stamp_ns_ - fault_since_stamp_ns_) * 1e-9;
      const double by_clock_s =
          std::isfinite(now_s - fault_since_s_) ? now_s - fault_since_s_ : 0.0;
      if (std::max(by_stamps_s, by_clock_s) >= params_.safety.fault_failsafe_timeout_s) {
        EnterMode(Mode::kFailsafe);
        PassiveCommand();
      }
    }
  } else {
    if (mode_ == Mode::kTouchdown) {
      // On the stamps: deterministic in lockstep, whatever the node's clock does.
      if (!touchdown_timer_started_) {
        touchdown_timer_started_ = true;
        touchdown_since_ns_ = last_stamp_ns_;
      } else if (static_cast<double>(last_stamp_ns_ - touchdown_since_ns_) * 1e-9 >=
                 params_.safety.touchdown_disarm_delay_s) {
        EnterMode(Mode::kDisarmed);
      }
    }
    PassiveCommand();
  }

  CommandOutput& command = output_.command;
  command.stamp_ns = input.stamp_ns;
  command.source_stamp_ns = input.source_stamp_ns;
  command.sequence_number = ++sequence_;
  command.u = command_;
  command.mode = mode_;
  command.armed = armed_ && mode_ != Mode::kTouchdown && mode_ != Mode::kDisarmed;
  command.failsafe = mode_ == Mode::kFailsafe;
  command.saturation = command_saturation_;

  output_.flow_radps = last_flow_;
  output_.flow_rate_radps2 = last_flow_rate_;
  output_.setpoint_radps = mode_ == Mode::kHover ? Eigen::Vector3d::Zero() : setpoint_;
  if (!IsEngaged(mode_)) {
    output_.virtual_control_radps2.setZero();
  }
  FillEstimatorTelemetry();
  output_.faults = faults;
  output_.final_approach = final_approach_ && IsEngaged(mode_);
  return output_;
}

}  // namespace flowindi::controller
