#include "flowindi/ground_station/console_commands.h"

#include <charconv>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace flowindi::ground_station {
namespace {

constexpr std::array<std::string_view, 15> kCommandWords = {
    "arm",    "disarm", "hover", "land", "track", "set",  "abort", "reset",
    "status", "wait",   "sleep", "at",   "help",  "quit", "exit"};

struct HelpEntry {
  std::string_view name;
  std::string_view usage;
  std::string_view text;
};

constexpr HelpEntry kHelp[] = {
    {"arm", "arm", "request the controller to arm (idle -> armed idle)"},
    {"disarm", "disarm", "request the controller to disarm"},
    {"hover", "hover", "hold position over the surface: theta* = [0, 0, 0]"},
    {"land", "land [theta_z]",
     "land at constant divergence theta_z* < 0 [rad/s] (default from console config), keeping "
     "the lateral setpoint; height decays as exp(theta_z* t)"},
    {"track", "track <theta_x> <theta_y> <theta_z>", "track any flow vector theta* [rad/s]"},
    {"set", "set <x|y|z> <value>",
     "change one component of theta* [rad/s], keeping the mode and the other components"},
    {"abort", "abort", "enter failsafe now (the autopilot levels and descends)"},
    {"reset", "reset", "leave failsafe or touchdown, back to idle, theta* = 0"},
    {"status", "status", "print the full status: mode, flows, diag(G-dagger), link, nodes"},
    {"wait", "wait <condition> [timeout <s>]",
     "wait until a condition holds; fails after the timeout. Conditions: mode <idle|hover|track|"
     "land|touchdown|disarmed|failsafe>, armed, disarmed (the controller), landed, link, "
     "setpoint (the "
     "controller reports this console's last setpoint), healthy <node>"},
    {"sleep", "sleep <s>", "pause a script for s seconds (of simulated time with --sim-time)"},
    {"at", "at <t> <setpoint command>",
     "send a setpoint command (arm, land, track...) at t s: of simulated time with --sim-time, "
     "sent ahead and applied by the controller on the frame at t, the same on every run; else "
     "t s after the console started"},
    {"help", "help [command]", "this help, or the detail of one command"},
    {"quit", "quit", "leave the console (also: exit, Ctrl-D)"},
};

std::vector<std::string_view> Words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    if (i >= line.size() || line[i] == '#') break;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    words.push_back(line.substr(i, j - i));
    i = j;
  }
  return words;
}

std::string Format(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// A finite number, or an error naming the argument.
std::optional<double> Number(std::string_view word, std::string_view what, std::string* error) {
  double value = 0.0;
  const char* begin = word.data();
  const char* end = word.data() + word.size();
  if (!word.empty() && word.front() == '+') ++begin;
  const auto result = std::from_chars(begin, end, value);
  if (result.ec != std::errc() || result.ptr != end) {
    *error = std::string(what) + ": '" + std::string(word) + "' is not a number";
    return std::nullopt;
  }
  if (!std::isfinite(value)) {
    *error = std::string(what) + ": " + std::string(word) + " is not finite";
    return std::nullopt;
  }
  return value;
}

std::string CheckRange(double value, double low, double high, std::string_view what,
                       std::string_view limit_field) {
  if (value >= low && value <= high) return {};
  return std::string(what) + " = " + Format(value) + " is outside [" + Format(low) + ", " +
         Format(high) + "] (console." + std::string(limit_field) + ")";
}

std::string CheckLand(double theta_z, const ConsoleLimits& limits) {
  if (theta_z >= 0.0) {
    return "land: theta_z* must be negative (approaching the surface), got " + Format(theta_z) +
           " rad/s";
  }
  if (-theta_z < limits.min_landing_divergence_radps) {
    return "land: theta_z* = " + Format(theta_z) + " rad/s is too slow; use at most " +
           Format(-limits.min_landing_divergence_radps) +
           " rad/s (console.min_landing_divergence_radps)";
  }
  return CheckRange(theta_z, -limits.max_divergence_radps, 0.0, "land: theta_z*",
                    "max_divergence_radps");
}

ParseResult Fail(std::string error) {
  return ParseResult{std::nullopt, std::move(error)};
}

ParseResult Ok(ConsoleCommand command) {
  return ParseResult{std::move(command), {}};
}

std::string ArgumentCount(std::string_view name, std::size_t got) {
  for (const HelpEntry& entry : kHelp) {
    if (entry.name == name) {
      return std::string(name) + ": wrong number of arguments (" + std::to_string(got) +
             "); usage: " + std::string(entry.usage);
    }
  }
  return std::string(name) + ": wrong number of arguments";
}

ParseResult ParseWait(const std::vector<std::string_view>& words, const ConsoleLimits& limits) {
  ConsoleCommand command;
  command.kind = CommandKind::kWait;
  command.timeout_s = limits.default_wait_timeout_s;
  std::vector<std::string_view> rest(words.begin() + 1, words.end());
  if (rest.size() >= 2 && rest[rest.size() - 2] == "timeout") {
    std::string error;
    const std::optional<double> timeout = Number(rest.back(), "wait: timeout", &error);
    if (!timeout) return Fail(error);
    if (*timeout <= 0.0 || *timeout > limits.max_wait_timeout_s) {
      return Fail("wait: timeout = " + Format(*timeout) + " s is outside (0, " +
                  Format(limits.max_wait_timeout_s) + "] (console.max_wait_timeout_s)");
    }
    command.timeout_s = *timeout;
    rest.resize(rest.size() - 2);
  }
  if (rest.empty()) return Fail(ArgumentCount("wait", 0));
  const std::string_view what = rest[0];
  WaitCondition& c = command.condition;
  if (what == "mode") {
    if (rest.size() != 2) return Fail("wait mode: give one mode name, e.g. 'wait mode touchdown'");
    const std::optional<ControllerMode> mode = ParseModeName(rest[1]);
    if (!mode) {
      return Fail("wait mode: unknown mode '" + std::string(rest[1]) +
                  "' (idle, hover, track, land, touchdown, disarmed, failsafe)");
    }
    c.kind = ConditionKind::kMode;
    c.mode = *mode;
  } else if (what == "healthy") {
    if (rest.size() != 2)
      return Fail("wait healthy: give one node name, e.g. 'wait healthy controller'");
    c.kind = ConditionKind::kHealthy;
    c.node = std::string(rest[1]);
  } else {
    if (rest.size() != 1) {
      return Fail("wait: unexpected '" + std::string(rest[1]) + "' after '" + std::string(what) +
                  "' (did you mean 'timeout <s>'?)");
    }
    if (what == "armed")
      c.kind = ConditionKind::kArmed;
    else if (what == "disarmed")
      c.kind = ConditionKind::kDisarmed;
    else if (what == "landed")
      c.kind = ConditionKind::kLanded;
    else if (what == "link")
      c.kind = ConditionKind::kLink;
    else if (what == "setpoint")
      c.kind = ConditionKind::kSetpoint;
    else if (ParseModeName(what)) {  // "wait touchdown" reads naturally too
      c.kind = ConditionKind::kMode;
      c.mode = *ParseModeName(what);
    } else {
      return Fail("wait: unknown condition '" + std::string(what) +
                  "' (mode <name>, armed, disarmed, landed, link, setpoint, healthy <node>)");
    }
  }
  return Ok(command);
}

}  // namespace

std::string_view ModeRequestName(ModeRequest request) {
  switch (request) {
    case ModeRequest::kNone: return "none";
    case ModeRequest::kArm: return "arm";
    case ModeRequest::kDisarm: return "disarm";
    case ModeRequest::kHover: return "hover";
    case ModeRequest::kTrack: return "track";
    case ModeRequest::kLand: return "land";
    case ModeRequest::kAbort: return "abort";
    case ModeRequest::kReset: return "reset";
  }
  return "unknown";
}

void ConsoleLimits::Validate() const {
  const auto require = [](bool ok, const std::string& message) {
    if (!ok) throw std::invalid_argument(message);
  };
  require(
      max_lateral_flow_radps > 0.0 && max_lateral_flow_radps <= 10.0,
      "console.max_lateral_flow_radps must be in (0, 10], got " + Format(max_lateral_flow_radps));
  require(max_divergence_radps > 0.0 && max_divergence_radps <= 5.0,
          "console.max_divergence_radps must be in (0, 5], got " + Format(max_divergence_radps));
  require(
      min_landing_divergence_radps > 0.0 && min_landing_divergence_radps <= max_divergence_radps,
      "console.min_landing_divergence_radps must be in (0, max_divergence_radps = " +
          Format(max_divergence_radps) + "], got " + Format(min_landing_divergence_radps));
  require(default_landing_divergence_radps >= -max_divergence_radps &&
              default_landing_divergence_radps <= -min_landing_divergence_radps,
          "console.default_landing_divergence_radps must be in [" + Format(-max_divergence_radps) +
              ", " + Format(-min_landing_divergence_radps) + "], got " +
              Format(default_landing_divergence_radps));
  require(max_wait_timeout_s > 0.0 && max_wait_timeout_s <= 86400.0,
          "console.max_wait_timeout_s must be in (0, 86400], got " + Format(max_wait_timeout_s));
  require(default_wait_timeout_s > 0.0 && default_wait_timeout_s <= max_wait_timeout_s,
          "console.default_wait_timeout_s must be in (0, max_wait_timeout_s = " +
              Format(max_wait_timeout_s) + "], got " + Format(default_wait_timeout_s));
}

std::string Describe(const WaitCondition& condition) {
  switch (condition.kind) {
    case ConditionKind::kMode: return "mode " + std::string(ModeName(condition.mode));
    case ConditionKind::kArmed: return "armed";
    case ConditionKind::kDisarmed: return "disarmed";
    case ConditionKind::kLanded: return "landed";
    case ConditionKind::kLink: return "link";
    case ConditionKind::kSetpoint: return "setpoint";
    case ConditionKind::kHealthy: return "healthy " + condition.node;
  }
  return "?";
}

std::string CheckSetpoint(const std::array<double, 3>& flow, const ConsoleLimits& limits) {
  static constexpr std::string_view kNames[3] = {"theta_x*", "theta_y*", "theta_z*"};
  for (int i = 0; i < 3; ++i) {
    const bool lateral = i < 2;
    const double limit = lateral ? limits.max_lateral_flow_radps : limits.max_divergence_radps;
    const std::string error =
        CheckRange(flow[static_cast<std::size_t>(i)], -limit, limit, kNames[i],
                   lateral ? "max_lateral_flow_radps" : "max_divergence_radps");
    if (!error.empty()) return error;
  }
  return {};
}

ParseResult ParseCommand(std::string_view line, const ConsoleLimits& limits) {
  const std::vector<std::string_view> words = Words(line);
  ConsoleCommand command;
  if (words.empty()) return Ok(command);
  const std::string_view name = words[0];
  const std::size_t args = words.size() - 1;
  std::string error;
  const auto no_args = [&](CommandKind kind) {
    if (args != 0) return Fail(ArgumentCount(name, args));
    command.kind = kind;
    return Ok(command);
  };
  if (name == "arm") return no_args(CommandKind::kArm);
  if (name == "disarm") return no_args(CommandKind::kDisarm);
  if (name == "hover") return no_args(CommandKind::kHover);
  if (name == "abort") return no_args(CommandKind::kAbort);
  if (name == "reset") return no_args(CommandKind::kReset);
  if (name == "status") return no_args(CommandKind::kStatus);
  if (name == "quit" || name == "exit") return no_args(CommandKind::kQuit);
  if (name == "help") {
    if (args > 1) return Fail(ArgumentCount(name, args));
    command.kind = CommandKind::kHelp;
    if (args == 1) {
      command.help_topic = std::string(words[1]);
      if (HelpText(command.help_topic).empty()) {
        return Fail("help: no command '" + command.help_topic + "'");
      }
    }
    return Ok(command);
  }
  if (name == "land") {
    if (args > 1) return Fail(ArgumentCount(name, args));
    command.kind = CommandKind::kLand;
    double theta_z = limits.default_landing_divergence_radps;
    if (args == 1) {
      const std::optional<double> value = Number(words[1], "land: theta_z*", &error);
      if (!value) return Fail(error);
      theta_z = *value;
    }
    error = CheckLand(theta_z, limits);
    if (!error.empty()) return Fail(error);
    command.flow_radps = {0.0, 0.0, theta_z};
    return Ok(command);
  }
  if (name == "track") {
    if (args != 3) return Fail(ArgumentCount(name, args));
    command.kind = CommandKind::kTrack;
    static constexpr std::string_view kWhat[3] = {"track: theta_x*", "track: theta_y*",
                                                  "track: theta_z*"};
    for (std::size_t i = 0; i < 3; ++i) {
      const std::optional<double> value = Number(words[i + 1], kWhat[i], &error);
      if (!value) return Fail(error);
      command.flow_radps[i] = *value;
    }
    error = CheckSetpoint(command.flow_radps, limits);
    if (!error.empty()) return Fail("track: " + error);
    return Ok(command);
  }
  if (name == "set") {
    if (args != 2) return Fail(ArgumentCount(name, args));
    command.kind = CommandKind::kSet;
    const std::string_view axis = words[1];
    if (axis == "x")
      command.axis = 0;
    else if (axis == "y")
      command.axis = 1;
    else if (axis == "z")
      command.axis = 2;
    else
      return Fail("set: axis must be x, y or z, got '" + std::string(axis) + "'");
    const std::optional<double> value = Number(words[2], "set: value", &error);
    if (!value) return Fail(error);
    command.value = *value;
    std::array<double, 3> probe{};
    probe[static_cast<std::size_t>(command.axis)] = command.value;
    error = CheckSetpoint(probe, limits);
    if (!error.empty()) return Fail("set: " + error);
    return Ok(command);
  }
  if (name == "sleep") {
    if (args != 1) return Fail(ArgumentCount(name, args));
    command.kind = CommandKind::kSleep;
    const std::optional<double> value = Number(words[1], "sleep", &error);
    if (!value) return Fail(error);
    if (*value < 0.0 || *value > limits.max_wait_timeout_s) {
      return Fail("sleep: " + Format(*value) + " s is outside [0, " +
                  Format(limits.max_wait_timeout_s) + "] (console.max_wait_timeout_s)");
    }
    command.value = *value;
    return Ok(command);
  }
  if (name == "wait") return ParseWait(words, limits);
  if (name == "at") {
    if (args < 2) return Fail("at: give a time and a setpoint command, e.g. 'at 0.5 arm'");
    const std::optional<double> t = Number(words[1], "at: time", &error);
    if (!t) return Fail(error);
    if (*t < 0.0 || *t > 86400.0) return Fail("at: " + Format(*t) + " s is outside [0, 86400]");
    const std::string_view rest =
        line.substr(static_cast<std::size_t>(words[2].data() - line.data()));
    ParseResult inner = ParseCommand(rest, limits);
    if (!inner.command) return Fail("at: " + inner.error);
    if (!ToSetpoint(*inner.command, {})) {
      return Fail("at: '" + std::string(words[2]) +
                  "' sends no setpoint; at takes arm, disarm, hover, land, track, set, abort or "
                  "reset");
    }
    if (inner.command->at_s) return Fail("at: one time per command");
    inner.command->at_s = *t;
    return inner;
  }
  return Fail("unknown command '" + std::string(name) + "' (type 'help' for the list)");
}

std::optional<SetpointRequest> ToSetpoint(const ConsoleCommand& command,
                                          const std::array<double, 3>& current) {
  SetpointRequest request;
  request.flow_radps = current;
  switch (command.kind) {
    case CommandKind::kArm: request.mode_request = ModeRequest::kArm; break;
    case CommandKind::kDisarm: request.mode_request = ModeRequest::kDisarm; break;
    case CommandKind::kHover:
      request.mode_request = ModeRequest::kHover;
      request.flow_radps = {0.0, 0.0, 0.0};
      break;
    case CommandKind::kLand:
      request.mode_request = ModeRequest::kLand;
      request.flow_radps[2] = command.flow_radps[2];
      break;
    case CommandKind::kTrack:
      request.mode_request = ModeRequest::kTrack;
      request.flow_radps = command.flow_radps;
      break;
    case CommandKind::kSet:
      request.mode_request = ModeRequest::kNone;
      request.flow_radps[static_cast<std::size_t>(command.axis)] = command.value;
      break;
    case CommandKind::kAbort: request.mode_request = ModeRequest::kAbort; break;
    case CommandKind::kReset:
      request.mode_request = ModeRequest::kReset;
      request.flow_radps = {0.0, 0.0, 0.0};
      break;
    default: return std::nullopt;
  }
  return request;
}

std::string HelpText(std::string_view topic) {
  std::ostringstream out;
  if (topic.empty()) {
    out << "Commands (flows in rad/s, body frame: x forward, y left, z up; theta_z < 0 "
           "approaches):\n";
    for (const HelpEntry& entry : kHelp) {
      out << "  " << entry.usage
          << std::string(38 - std::min<std::size_t>(37, entry.usage.size()), ' ') << entry.text
          << '\n';
    }
    out << "Lines starting with '#' are comments. 'help <command>' for one command.\n";
    return out.str();
  }
  for (const HelpEntry& entry : kHelp) {
    if (entry.name == topic || (topic == "exit" && entry.name == "quit")) {
      out << "usage: " << entry.usage << "\n  " << entry.text << '\n';
      return out.str();
    }
  }
  return {};
}

const std::array<std::string_view, 15>& CommandWords() {
  return kCommandWords;
}

}  // namespace flowindi::ground_station
