#include "flowindi/ground_station/console_status.h"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace flowindi::ground_station {
namespace {

std::string Vec(const std::array<double, 3>& v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "[%+.3f %+.3f %+.3f]", v[0], v[1], v[2]);
  return buffer;
}

std::string Age(std::int64_t stamp_ns, std::int64_t now_ns) {
  if (stamp_ns < 0) return "never";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.0fms", static_cast<double>(now_ns - stamp_ns) * 1e-6);
  return buffer;
}

constexpr std::uint8_t kHealthError = 3;  // Health.idl HEALTH_ERROR

std::string_view HealthName(std::uint8_t state) {
  switch (state) {
    case 0: return "starting";
    case 1: return "ok";
    case 2: return "degraded";
    case 3: return "error";
    case 4: return "stopping";
    default: return "unknown";
  }
}

std::array<double, 3> Diagonal(const TelemetryView& t) {
  if (t.dims == 1) return {0.0, 0.0, t.effectiveness_inverse[8]};
  return {t.effectiveness_inverse[0], t.effectiveness_inverse[4], t.effectiveness_inverse[8]};
}

}  // namespace

ConsoleStatus::ConsoleStatus(double link_timeout_s)
    : link_timeout_ns_(static_cast<std::int64_t>(link_timeout_s * 1e9)) {}

void ConsoleStatus::OnTelemetry(const TelemetryView& telemetry, std::int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  telemetry_ = telemetry;
  telemetry_ns_ = now_ns;
}

void ConsoleStatus::OnVehicle(const VehicleView& vehicle, std::int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  vehicle_ = vehicle;
  vehicle_ns_ = now_ns;
}

void ConsoleStatus::OnFlow(const FlowView& flow, std::int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  flow_ = flow;
  flow_ns_ = now_ns;
}

void ConsoleStatus::OnHealth(const std::string& node, const HealthView& health,
                             std::int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  health_[node] = {health, now_ns};
  if (health.state == kHealthError && alerted_[node] != health.detail) {
    alerted_[node] = health.detail;
    alerts_.push_back(node + ": " + health.detail);
  }
}

std::vector<std::string> ConsoleStatus::TakeHealthAlerts() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out;
  out.swap(alerts_);
  return out;
}

void ConsoleStatus::OnBusSetpoint(const std::array<double, 3>& flow_radps, std::int64_t) {
  std::lock_guard<std::mutex> lock(mutex_);
  current_setpoint_ = flow_radps;
}

void ConsoleStatus::OnHolder(const std::string& console_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  holder_ = console_id;
}

void ConsoleStatus::OnSent(const std::array<double, 3>& flow_radps) {
  std::lock_guard<std::mutex> lock(mutex_);
  current_setpoint_ = flow_radps;
  last_sent_ = flow_radps;
  sent_any_ = true;
}

std::array<double, 3> ConsoleStatus::CurrentSetpoint() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return current_setpoint_;
}

bool ConsoleStatus::Fresh(std::int64_t stamp_ns, std::int64_t now_ns) const {
  return stamp_ns >= 0 && now_ns - stamp_ns <= link_timeout_ns_;
}

bool ConsoleStatus::Satisfied(const WaitCondition& condition, std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  switch (condition.kind) {
    case ConditionKind::kMode:
      return Fresh(telemetry_ns_, now_ns) && telemetry_.mode == condition.mode;
    // The controller's acknowledgement, not the autopilot's motors: a simulated or real
    // autopilot holding hover has its motors armed before the controller ever is, and a LAND
    // sent before the controller took the ARM would be refused.
    case ConditionKind::kArmed: return Fresh(telemetry_ns_, now_ns) && telemetry_.armed;
    case ConditionKind::kDisarmed: return Fresh(telemetry_ns_, now_ns) && !telemetry_.armed;
    case ConditionKind::kLanded: return vehicle_ns_ >= 0 && vehicle_.landed;
    case ConditionKind::kLink: return Fresh(telemetry_ns_, now_ns);
    case ConditionKind::kSetpoint: {
      if (!sent_any_ || !Fresh(telemetry_ns_, now_ns)) return false;
      for (std::size_t i = 0; i < 3; ++i) {
        if (std::abs(telemetry_.setpoint_radps[i] - last_sent_[i]) > 1e-9) return false;
      }
      return true;
    }
    case ConditionKind::kHealthy: {
      const auto it = health_.find(condition.node);
      return it != health_.end() && it->second.first.state == 1 &&
             now_ns - it->second.second <= 3 * link_timeout_ns_;
    }
  }
  return false;
}

std::string ConsoleStatus::StatusLine(std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::ostringstream line;
  const bool link = Fresh(telemetry_ns_, now_ns);
  if (telemetry_ns_ < 0) {
    line << "mode ?        | no telemetry yet";
  } else {
    char mode[16];
    std::snprintf(mode, sizeof(mode), "%-9s", std::string(ModeName(telemetry_.mode)).c_str());
    line << "mode " << mode << " | theta " << Vec(telemetry_.flow_radps) << " vs theta* "
         << Vec(telemetry_.setpoint_radps) << " | diag("
         << (telemetry_.estimator == 2 ? "inv G" : "G+") << ") " << Vec(Diagonal(telemetry_));
    if (telemetry_.fault_flags != 0)
      line << " | faults 0x" << std::hex << telemetry_.fault_flags << std::dec;
  }
  line << " | link ctrl " << (link ? "ok " : "LOST ") << Age(telemetry_ns_, now_ns);
  if (vehicle_ns_ >= 0) {
    line << ", vehicle " << (vehicle_.link_ok ? "ok" : "LOST")
         << (vehicle_.armed ? " armed" : " disarmed") << (vehicle_.landed ? " landed" : "")
         << (vehicle_.failsafe ? " FAILSAFE" : "") << (vehicle_.crashed ? " CRASHED" : "");
  } else {
    line << ", vehicle ?";
  }
  if (!holder_.empty()) line << " | held by " << holder_;
  for (const auto& [node, entry] : health_) {
    if (entry.first.state == kHealthError && now_ns - entry.second <= 3 * link_timeout_ns_)
      line << " | " << node << " ERROR: " << entry.first.detail;
  }
  return line.str();
}

std::string ConsoleStatus::StatusReport(std::int64_t now_ns) const {
  std::ostringstream out;
  out << StatusLine(now_ns) << '\n';
  std::lock_guard<std::mutex> lock(mutex_);
  out << "  setpoint in force  " << Vec(current_setpoint_) << " rad/s\n";
  if (flow_ns_ >= 0) {
    out << "  flow/state         " << Vec(flow_.flow_radps) << " rad/s "
        << (flow_.valid ? "valid" : "INVALID") << ", age " << Age(flow_ns_, now_ns) << '\n';
  }
  if (telemetry_ns_ >= 0) {
    out << "  effectiveness used [";
    for (std::size_t i = 0; i < 9; ++i) {
      char cell[24];
      std::snprintf(cell, sizeof(cell), "%s%.4g", i == 0 ? "" : (i % 3 == 0 ? "; " : " "),
                    telemetry_.effectiveness_inverse[i]);
      out << cell;
    }
    out << "]\n";
  }
  if (vehicle_ns_ >= 0) {
    out << "  vehicle            sonar " << vehicle_.sonar_height_m << " m, impact "
        << vehicle_.impact_speed_mps << " m/s, age " << Age(vehicle_ns_, now_ns) << '\n';
  }
  for (const auto& [node, entry] : health_) {
    out << "  node " << node << ": " << HealthName(entry.first.state) << " \"" << entry.first.detail
        << "\" (" << Age(entry.second, now_ns) << " ago)\n";
  }
  return out.str();
}

bool ConsoleStatus::TelemetryFresh(std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return Fresh(telemetry_ns_, now_ns);
}

std::string ConsoleStatus::FlightInProgress(std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!Fresh(telemetry_ns_, now_ns)) return "";
  const ControllerMode mode = telemetry_.mode;
  if (!IsEngaged(mode) && mode != ControllerMode::kFailsafe) return "";
  return std::string("controller mode ") + ModeName(mode);
}

}  // namespace flowindi::ground_station
