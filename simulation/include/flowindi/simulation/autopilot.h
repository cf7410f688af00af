// The simulated autopilot: what Paparazzi does on the Bebop 2 between the controller's
// control/command and the motors, with the failsafe shared with the real hal
// (hal/failsafe, FailsafeSupervisor).
//
// Command semantics (agreed with the controller):
//  * no command yet, mode IDLE, or HOVER/TRACK/LAND not yet armed: the controller is not in
//    control; the autopilot holds level with zero vertical speed, as a pilot would before
//    switching to automatic;
//  * HOVER, TRACK, LAND and armed: pitch, roll and thrust go to the attitude inner loop and
//    the motors;
//  * TOUCHDOWN, DISARMED: motors off;
//  * Command.failsafe, mode FAILSAFE, or no fresh command for the timeout: failsafe (level,
//    bounded descent, motors off on the ground). It ends only on an explicit hand-back: a fresh
//    command in mode IDLE without the failsafe flag (the operator reset the controller).
#pragma once

#include <cstdint>

#include "flowindi/hal/failsafe.h"
#include "flowindi/simulation/physics.h"
#include "flowindi_msgs/controller_mode.h"

namespace flowindi::simulation {

// ControlCommand.mode: the controller's modes (flowindi_msgs/controller_mode.h).
using ControllerMode = flowindi::ControllerMode;

// One control/command as the autopilot receives it.
struct ControlCommand {
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
  double thrust_N = 0.0;
  std::uint8_t mode = 0;  // ControllerMode value; unknown values are treated as failsafe
  bool armed = false;
  bool failsafe = false;
};

enum class AutopilotMode : std::uint8_t {
  kHold = 0,       // level, zero vertical speed: nobody in control yet
  kExternal = 1,   // the controller's commands fly the vehicle
  kMotorsOff = 2,  // touchdown or disarmed
  kFailsafe = 3,
};
const char* AutopilotModeName(AutopilotMode mode);

struct AutopilotParams {
  hal::FailsafeParams failsafe;  // mass, gravity and thrust range come from the vehicle
  double hold_vertical_speed_gain_per_s = 3.0;  // [1/s] (0, 50]

  // Throws std::invalid_argument naming the field ("autopilot.command_timeout_s ...").
  void Validate() const;
};

class SimulatedAutopilot {
 public:
  // Throws std::invalid_argument for invalid params.
  SimulatedAutopilot(const AutopilotParams& params, const VehicleParams& vehicle);

  // A control/command arrived at t_s (simulation time). Non-finite attitude or thrust is
  // rejected and counted; it never reaches the motors.
  void OnCommand(double t_s, const ControlCommand& command) noexcept;
  // What the vehicle does this step.
  ActuatorCommand Step(double t_s, const VehicleState& state) noexcept;

  AutopilotMode mode() const noexcept { return mode_; }
  bool failsafe() const noexcept { return supervisor_.active(); }
  hal::FailsafeReason failsafe_reason() const noexcept { return supervisor_.reason(); }
  double CommandAge(double t_s) const noexcept { return supervisor_.CommandAge(t_s); }
  std::uint64_t commands() const noexcept { return commands_; }
  std::uint64_t rejected_commands() const noexcept { return rejected_; }
  const ControlCommand& last_command() const noexcept { return last_; }

 private:
  AutopilotParams params_;
  VehicleParams vehicle_;
  hal::FailsafeSupervisor supervisor_;
  ControlCommand last_;
  bool has_command_ = false;
  std::uint64_t commands_ = 0;
  std::uint64_t rejected_ = 0;
  AutopilotMode mode_ = AutopilotMode::kHold;
};

}  // namespace flowindi::simulation
