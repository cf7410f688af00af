// The setpoint console's command language: parsing and validation (no DDS).
//
//   arm | disarm | hover | land [theta_z] | track <x> <y> <z> | set <x|y|z> <value> | abort |
//   reset | status | wait <condition> [timeout <s>] | sleep <s> | help [command] | quit |
//   at <t> <setpoint command>
//
// `at t` sends a setpoint command at t s of the run: simulated time with --sim-time, where it
// is sent ahead and stamped to take effect at t (Setpoint.idl SETPOINT_TIMING_AT_STAMP), so a
// scripted mission flies the same on every run; else t s after the console started.
//
// Every number is checked (finite, within the configured limits) before anything is sent; an
// invalid line yields an error message and no command. Flows are in rad/s (DESIGN.md §4).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "flowindi_msgs/controller_mode.h"

namespace flowindi::ground_station {

// Mode requests of Setpoint.idl (MODE_REQUEST_*), repeated here so the core needs no DDS types.
enum class ModeRequest : std::uint8_t {
  kNone = 0,
  kArm = 1,
  kDisarm = 2,
  kHover = 3,
  kTrack = 4,
  kLand = 5,
  kAbort = 6,
  kReset = 7,
};

// The controller's modes, their names as `wait mode <name>` spells them
// (flowindi_msgs/controller_mode.h).
using ControllerMode = flowindi::ControllerMode;
using flowindi::ModeName;
using flowindi::ParseModeName;
std::string_view ModeRequestName(ModeRequest request);

// Ranges a console accepts, from ConsoleConfig.
struct ConsoleLimits {
  double max_lateral_flow_radps = 1.5;
  double max_divergence_radps = 0.5;
  double min_landing_divergence_radps = 0.02;
  double default_landing_divergence_radps = -0.1;
  double default_wait_timeout_s = 60.0;
  double max_wait_timeout_s = 3600.0;

  // Throws std::invalid_argument naming the ConsoleConfig field ("console.max_... must ...").
  void Validate() const;
};

enum class CommandKind {
  kEmpty,  // blank line or comment
  kArm,
  kDisarm,
  kHover,
  kLand,
  kTrack,
  kSet,
  kAbort,
  kReset,
  kStatus,
  kWait,
  kSleep,
  kHelp,
  kQuit,
};

enum class ConditionKind {
  kMode,      // wait mode <name>: the controller reports that mode
  kArmed,     // vehicle/status armed
  kDisarmed,  // vehicle/status not armed
  kLanded,    // vehicle/status landed
  kLink,      // telemetry fresh (within link_timeout_s)
  kSetpoint,  // the controller's telemetry shows this console's last setpoint
  kHealthy,   // wait healthy <node>: that node reports HEALTH_OK
};

struct WaitCondition {
  ConditionKind kind = ConditionKind::kLink;
  ControllerMode mode = ControllerMode::kIdle;  // kMode
  std::string node;                             // kHealthy
};

std::string Describe(const WaitCondition& condition);

struct ConsoleCommand {
  CommandKind kind = CommandKind::kEmpty;
  std::array<double, 3> flow_radps{};  // kTrack: theta*; kLand: theta_z* in [2]
  int axis = 0;                        // kSet: 0 x, 1 y, 2 z
  double value = 0.0;                  // kSet: rad/s; kSleep: s
  WaitCondition condition;             // kWait
  double timeout_s = 0.0;              // kWait
  std::string help_topic;              // kHelp
  std::optional<double> at_s;          // `at <t>` before a setpoint command [s]
};

struct ParseResult {
  std::optional<ConsoleCommand> command;  // set on success
  std::string error;                      // set on failure: what is wrong and what is allowed
};

ParseResult ParseCommand(std::string_view line, const ConsoleLimits& limits);

// What to publish for a command, given the setpoint currently in force (theta*).
struct SetpointRequest {
  ModeRequest mode_request = ModeRequest::kNone;
  std::array<double, 3> flow_radps{};
  // Set: to take effect at this simulation time [ns] (SETPOINT_TIMING_AT_STAMP); else on arrival.
  std::optional<std::int64_t> at_stamp_ns;
};

// The Setpoint a sending command produces, or nullopt for local commands (status, wait...).
// `current` is the theta* in force; land and set keep its other components.
std::optional<SetpointRequest> ToSetpoint(const ConsoleCommand& command,
                                          const std::array<double, 3>& current);

// Validates a complete setpoint against the limits (used for `set`, which changes one
// component of whatever is in force). Empty string if fine.
std::string CheckSetpoint(const std::array<double, 3>& flow_radps, const ConsoleLimits& limits);

// The built-in help: all commands, or one in detail; empty if `topic` is unknown.
std::string HelpText(std::string_view topic = {});

// Command words, for tab completion.
const std::array<std::string_view, 15>& CommandWords();

}  // namespace flowindi::ground_station
