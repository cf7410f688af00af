// What the console knows about the vehicle, fed from control/telemetry, vehicle/status,
// flow/state, health and control/setpoint; the live status line and the wait conditions are
// computed from it. Thread-safe: DDS callbacks feed it while the console thread reads it.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "flowindi/ground_station/console_commands.h"

namespace flowindi::ground_station {

// The parts of control/telemetry the console shows (Telemetry.idl).
struct TelemetryView {
  ControllerMode mode = ControllerMode::kIdle;
  std::array<double, 3> flow_radps{};
  std::array<double, 3> setpoint_radps{};
  std::array<double, 9> effectiveness_inverse{};  // the matrix applied: G-dagger or inv(G)
  std::uint32_t fault_flags = 0;
  std::uint8_t dims = 3;
  std::uint8_t estimator = 0;  // ESTIMATOR_*: 1 G-dagger, 2 conventional G
  bool armed = false;          // the controller accepted ARM (not the autopilot's motors)
};

struct VehicleView {
  bool armed = false;
  bool landed = false;
  bool failsafe = false;
  bool link_ok = false;
  bool crashed = false;
  double impact_speed_mps = 0.0;
  double sonar_height_m = -1.0;
};

struct FlowView {
  std::array<double, 3> flow_radps{};
  bool valid = false;
};

struct HealthView {
  std::uint8_t state = 0;  // HEALTH_*
  std::string detail;
};

class ConsoleStatus {
 public:
  explicit ConsoleStatus(double link_timeout_s);

  // Each update carries the console's monotonic time of arrival [ns].
  void OnTelemetry(const TelemetryView& telemetry, std::int64_t now_ns);
  void OnVehicle(const VehicleView& vehicle, std::int64_t now_ns);
  void OnFlow(const FlowView& flow, std::int64_t now_ns);
  void OnHealth(const std::string& node, const HealthView& health, std::int64_t now_ns);
  // A setpoint seen on the bus (this console's own or another's).
  void OnBusSetpoint(const std::array<double, 3>& flow_radps, std::int64_t now_ns);
  // The console whose setpoints the vehicle takes (control/setpoint's owner), by its id.
  void OnHolder(const std::string& console_id);
  // What this console last sent.
  void OnSent(const std::array<double, 3>& flow_radps);

  // theta* in force: the newest seen on the bus or sent, [0, 0, 0] before any.
  std::array<double, 3> CurrentSetpoint() const;

  bool Satisfied(const WaitCondition& condition, std::int64_t now_ns) const;

  // Whether the controller's telemetry has been heard within the link timeout.
  bool TelemetryFresh(std::int64_t now_ns) const;
  // "controller mode <mode>" if fresh telemetry shows a flight in progress (hover, track, land
  // or failsafe), else empty: a mission's script must not be replayed into it.
  std::string FlightInProgress(std::int64_t now_ns) const;

  // One line: mode, theta against theta*, diag(G-dagger), link health, and each node whose
  // health is ERROR with its detail.
  std::string StatusLine(std::int64_t now_ns) const;
  // "<node>: <detail>" for each node whose health turned ERROR (or changed its ERROR detail)
  // since the last call: what the console prints as it happens (a wrong time base, say).
  std::vector<std::string> TakeHealthAlerts();
  // Several lines with everything known, for `status`.
  std::string StatusReport(std::int64_t now_ns) const;

 private:
  bool Fresh(std::int64_t stamp_ns, std::int64_t now_ns) const;

  mutable std::mutex mutex_;
  std::int64_t link_timeout_ns_;
  TelemetryView telemetry_;
  std::int64_t telemetry_ns_ = -1;
  VehicleView vehicle_;
  std::int64_t vehicle_ns_ = -1;
  FlowView flow_;
  std::int64_t flow_ns_ = -1;
  std::map<std::string, std::pair<HealthView, std::int64_t>> health_;
  std::string holder_;
  std::map<std::string, std::string> alerted_;  // node -> the ERROR detail last alerted
  std::vector<std::string> alerts_;
  std::array<double, 3> current_setpoint_{};
  std::array<double, 3> last_sent_{};
  bool sent_any_ = false;
};

}  // namespace flowindi::ground_station
