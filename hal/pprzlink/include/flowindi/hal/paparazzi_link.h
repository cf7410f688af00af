// The Paparazzi autopilot of the Bebop 2 (the paper's platform) over its datalink: PPRZLINK v2
// frames in UDP datagrams. Setpoints go up as DESIRED_SETPOINT (attitude + normalised thrust)
// and EMERGENCY_CMD (motors off); ATTITUDE, BODY_RATES_ACCEL, ROTORCRAFT_FP and ENERGY come
// down. On the Bebop the hal runs next to Paparazzi, so both ends are on the vehicle: Paparazzi's
// UDP datalink sends telemetry to port 4242 and listens on 4243 by default.
//
// Telemetry carries no sample time, so samples are stamped when their datagram is read (the
// vehicle clock); over loopback UDP that is well under a millisecond after Paparazzi sent them.
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <string>

#include <netinet/in.h>

#include "flowindi/hal/interfaces.h"
#include "flowindi/hal/pprzlink.h"

namespace flowindi::hal {

struct PaparazziOptions {
  std::string autopilot_address = "127.0.0.1";  // where Paparazzi's datalink listens
  std::uint16_t autopilot_port = 4243;          // its uplink port
  std::string listen_address = "0.0.0.0";       // where its telemetry arrives
  std::uint16_t listen_port = 4242;             // its downlink port
  std::uint8_t aircraft_id = 1;                 // AC_ID of the vehicle
  std::uint8_t sender_id = pprz::kGroundId;     // our SOURCE id in uplink frames
  double link_timeout_s = 0.5;                  // [s] telemetry older than this: link lost
};

// Aerospace body frame (X forward, Y right, Z down) <-> FlowINDI's (X forward, Y left, Z up).
// Roll keeps its sign (both tilt thrust to the right for + roll); pitch and yaw change sign.
struct AttitudeFrd {
  double phi_rad = 0.0;
  double theta_rad = 0.0;
  double psi_rad = 0.0;
};
AttitudeFrd ToFrd(double roll_rad, double pitch_rad, double yaw_rad) noexcept;
void FromFrd(const AttitudeFrd& frd, double* roll_rad, double* pitch_rad, double* yaw_rad) noexcept;

class PaparazziLink final : public AutopilotLink, public ImuSource {
 public:
  // Opens and binds the UDP socket; throws std::runtime_error naming the address on failure.
  explicit PaparazziLink(const PaparazziOptions& options);
  ~PaparazziLink() override;
  PaparazziLink(const PaparazziLink&) = delete;
  PaparazziLink& operator=(const PaparazziLink&) = delete;

  std::string Describe() const override;
  std::uint8_t status_source() const override;
  void Poll(std::int64_t now_ns) override;
  AutopilotState State(std::int64_t now_ns) const override;
  bool SendAttitudeThrust(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns) override;
  bool SendMotorsOff(std::int64_t now_ns) override;
  void Release(std::int64_t now_ns) override;
  LinkCounters counters() const override;
  std::size_t TakeImu(std::span<ImuSample> out) override;

  // Decodes one datagram of telemetry as Poll() does with what it reads from the socket (the
  // fuzzer and the tests feed bytes here directly).
  void Receive(std::span<const std::uint8_t> datagram, std::int64_t now_ns);

  // The port actually bound (useful with listen_port 0).
  std::uint16_t bound_port() const { return bound_port_; }

 private:
  bool SendFrame(std::uint8_t class_id, std::uint8_t message_id,
                 std::span<const std::uint8_t> payload);
  void Handle(const pprz::Frame& frame, std::int64_t now_ns);

  PaparazziOptions options_;
  int socket_ = -1;
  sockaddr_in autopilot_{};
  std::uint16_t bound_port_ = 0;
  pprz::Parser parser_;
  std::array<std::uint8_t, 2048> datagram_{};

  mutable std::mutex mutex_;
  LinkCounters counters_;
  std::int64_t last_telemetry_ns_ = -1;
  double attitude_rad_[3] = {0, 0, 0};  // FlowINDI roll, pitch, yaw
  AutopilotState state_;
  bool commanding_ = false;  // last action flew the vehicle (armed as far as we command)
  static constexpr std::size_t kQueue = 64;
  std::array<ImuSample, kQueue> imu_queue_{};
  std::size_t imu_head_ = 0;
  std::size_t imu_count_ = 0;
  std::uint64_t imu_dropped_ = 0;
};

}  // namespace flowindi::hal
