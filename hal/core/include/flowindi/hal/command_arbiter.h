// Who flies the vehicle: the controller, the failsafe, or the autopilot on its own.
//
// Turns each control/command into what the autopilot link must do, exactly as the simulated
// autopilot does in simulation (the command semantics agreed with the controller):
//   IDLE, or armed = 0        the controller is not in control: release, the autopilot keeps
//                             its own mode, and no command timeout is watched
//   HOVER, TRACK, LAND        attitude + thrust, the command timeout is watched
//   TOUCHDOWN, DISARMED       motors off
//   failsafe = 1 (or mode FAILSAFE), a missed deadline, no fresh command within the timeout,
//   an operator abort         the shared FailsafeSupervisor levels and descends at a bounded
//                             rate, then stops the motors on the ground
// The failsafe hands control back only on an explicit HandBack() (the node calls it for a
// control/setpoint with MODE_REQUEST_RESET) while a fresh, healthy command is flowing.
//
// Core only: time is an argument; nothing allocates or throws after construction.
#pragma once

#include <cstdint>

#include "flowindi/hal/failsafe.h"
#include "flowindi/hal/interfaces.h"
#include "flowindi/hal/thrust_calibration.h"
#include "flowindi_msgs/controller_mode.h"

namespace flowindi::hal {

// Command.mode: the controller's modes (flowindi_msgs/controller_mode.h).
using ControllerMode = flowindi::ControllerMode;

struct ArbiterParams {
  FailsafeParams failsafe;
  ThrustCalibration thrust;
  double max_tilt_rad = 0.6;        // [rad] (0, 1.2]: commands beyond are clamped and counted
  double hand_back_window_s = 1.0;  // [s] (0, 10]: how long a refused hand-back stays pending

  void Validate() const;  // throws std::invalid_argument naming the field
};

struct IncomingCommand {
  double t_s = 0.0;  // [s] arrival on the vehicle clock
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
  double thrust_N = 0.0;
  std::uint8_t mode = 0;  // CONTROLLER_MODE_*
  bool armed = false;
  bool failsafe = false;
};

enum class ActionKind : std::uint8_t {
  kRelease,         // leave the autopilot in its own mode
  kAttitudeThrust,  // send `setpoint`
  kMotorsOff,
};

struct Action {
  ActionKind kind = ActionKind::kRelease;
  AttitudeThrustSetpoint setpoint;
  AttitudeThrust command_N;  // the same setpoint with thrust in newtons, for status and logs
  bool failsafe = false;
  FailsafeReason reason = FailsafeReason::kNone;
};

struct ArbiterCounters {
  std::uint64_t commands = 0;
  std::uint64_t rejected_nonfinite = 0;  // commands with a NaN/inf field, never forwarded
  std::uint64_t clamped_tilt = 0;
  std::uint64_t unknown_mode = 0;  // treated as IDLE
  std::uint64_t deadlines_missed = 0;
  std::uint64_t hand_backs = 0;
  std::uint64_t hand_backs_refused = 0;
};

class CommandArbiter {
 public:
  explicit CommandArbiter(const ArbiterParams& params);  // throws std::invalid_argument

  void OnCommand(const IncomingCommand& command) noexcept;
  // The command topic's deadline passed without a sample.
  void OnDeadlineMissed(double t_s) noexcept;
  // Engages the failsafe for an autopilot-side reason (operator abort, link, battery).
  void Trigger(FailsafeReason reason, double t_s) noexcept;
  // Explicit hand-back from the failsafe (the operator's reset). True if the failsafe is
  // inactive now. Otherwise the request stays pending for `hand_back_window_s` and is granted
  // by the first healthy command in that window: a controller that receives the same reset
  // leaves its own failsafe a moment later and sends healthy (e.g. idle) commands again.
  bool HandBack(double t_s) noexcept;

  // What to send now. `vehicle` supplies the vertical speed and landed flag for the failsafe.
  Action Step(double t_s, const AutopilotState& vehicle) noexcept;

  bool failsafe_active() const noexcept { return supervisor_.active(); }
  FailsafeReason failsafe_reason() const noexcept { return supervisor_.reason(); }
  double failsafe_engaged_at_s() const noexcept { return supervisor_.engaged_at_s(); }
  // [s] age of the last accepted command at t_s (+inf before the first).
  double CommandAge(double t_s) const noexcept;
  const ArbiterCounters& counters() const noexcept { return counters_; }
  const ArbiterParams& params() const noexcept { return params_; }

 private:
  Action FromNewtons(ActionKind kind, const AttitudeThrust& command) const noexcept;

  ArbiterParams params_;
  FailsafeSupervisor supervisor_;
  ArbiterCounters counters_;
  bool TryHandBack(double t_s) noexcept;

  bool has_command_ = false;
  double hand_back_until_s_ = -1.0;  // pending hand-back request, valid until then
  double last_command_s_ = 0.0;
  IncomingCommand last_;
};

}  // namespace flowindi::hal
