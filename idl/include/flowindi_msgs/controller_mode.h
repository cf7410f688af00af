// The controller's modes, once for every C++ component: the values of CONTROLLER_MODE_* in
// Telemetry.idl (control/command and control/telemetry carry them as uint8), their names as the
// logs, the console's `wait mode <name>` and the reports spell them. Header only and without
// Fast DDS, so the cores (controller, simulator, hal, console) build without it; the DDS side
// checks the values against the generated constants (controller_messages.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace flowindi {

enum class ControllerMode : std::uint8_t {
  kIdle = 0,       // not in control: the autopilot holds level, zero vertical speed
  kHover = 1,      // theta* = 0
  kTrack = 2,      // any theta*
  kLand = 3,       // theta_z* < 0
  kTouchdown = 4,  // landed or low-height shutdown: motors off
  kDisarmed = 5,   // motors off
  kFailsafe = 6,   // the autopilot's own failsafe has control (level, bounded descent)
};

inline constexpr std::array<const char*, 7> kControllerModeNames = {
    "idle", "hover", "track", "land", "touchdown", "disarmed", "failsafe"};

// True in the modes where the controller flies the vehicle.
constexpr bool IsEngaged(ControllerMode mode) {
  return mode == ControllerMode::kHover || mode == ControllerMode::kTrack ||
         mode == ControllerMode::kLand;
}

// "idle" ... "failsafe"; "unknown" for a value off the table (a byte from the wire).
constexpr const char* ModeName(ControllerMode mode) {
  const auto index = static_cast<std::size_t>(mode);
  return index < kControllerModeNames.size() ? kControllerModeNames[index] : "unknown";
}

constexpr std::optional<ControllerMode> ParseModeName(std::string_view name) {
  for (std::size_t i = 0; i < kControllerModeNames.size(); ++i) {
    if (name == kControllerModeNames[i]) return static_cast<ControllerMode>(i);
  }
  return std::nullopt;
}

}  // namespace flowindi
