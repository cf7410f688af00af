#include "flowindi/hal/paparazzi_link.h"

#include <errno.h>
#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <arpa/inet.h>
#include <sys/socket.h>

namespace flowindi::hal {
namespace {

// Bounds of usable telemetry: beyond them a sensor or the link is broken.
constexpr double kMaxAngle_rad = 2.0 * 3.14159265358979323846;  // [rad] Euler angles
constexpr double kMaxRate_radps = 50.0;                         // [rad/s]
constexpr double kMaxVoltage_V = 100.0;                         // [V]

bool Within(float value, double bound) {
  return std::isfinite(value) && std::fabs(static_cast<double>(value)) <= bound;
}

sockaddr_in MakeAddress(const std::string& address, std::uint16_t port, const char* what) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1) {
    throw std::invalid_argument(std::string("paparazzi.") + what + " '" + address +
                                "' is not an IPv4 address");
  }
  return a;
}

}  // namespace

AttitudeFrd ToFrd(double roll_rad, double pitch_rad, double yaw_rad) noexcept {
  return {roll_rad, -pitch_rad, -yaw_rad};
}

void FromFrd(const AttitudeFrd& frd, double* roll_rad, double* pitch_rad,
             double* yaw_rad) noexcept {
  *roll_rad = frd.phi_rad;
  *pitch_rad = -frd.theta_rad;
  *yaw_rad = -frd.psi_rad;
}

PaparazziLink::PaparazziLink(const PaparazziOptions& options) : options_(options) {
  autopilot_ =
      MakeAddress(options_.autopilot_address, options_.autopilot_port, "autopilot_address");
  const sockaddr_in local =
      MakeAddress(options_.listen_address, options_.listen_port, "listen_address");
  socket_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (socket_ < 0) throw std::runtime_error(std::string("UDP socket: ") + std::strerror(errno));
  const int on = 1;
  ::setsockopt(socket_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof(on));
  ::setsockopt(socket_, SOL_SOCKET, SO_BROADCAST, &on, sizeof(on));  // Paparazzi broadcasts
  if (::bind(socket_, reinterpret_cast<const sockaddr*>(&local), sizeof(local)) != 0) {
    const std::string why = std::strerror(errno);
    ::close(socket_);
    throw std::runtime_error("cannot listen for Paparazzi telemetry on " + options_.listen_address +
                             ":" + std::to_string(options_.listen_port) + ": " + why);
  }
  sockaddr_in bound{};
  socklen_t length = sizeof(bound);
  ::getsockname(socket_, reinterpret_cast<sockaddr*>(&bound), &length);
  bound_port_ = ntohs(bound.sin_port);
}

PaparazziLink::~PaparazziLink() {
  if (socket_ >= 0) ::close(socket_);
}

std::string PaparazziLink::Describe() const {
  return "paparazzi pprzlink2/udp ac_id " + std::to_string(options_.aircraft_id) + " uplink " +
         options_.autopilot_address + ":" + std::to_string(options_.autopilot_port) +
         " telemetry on :" + std::to_string(bound_port_);
}

std::uint8_t PaparazziLink::status_source() const {
  return kStatusSourcePaparazzi;
}

void PaparazziLink::Poll(std::int64_t now_ns) {
  for (;;) {
    const ssize_t n = ::recv(socket_, datagram_.data(), datagram_.size(), 0);
    if (n <= 0) break;
    Receive(std::span<const std::uint8_t>(datagram_.data(), static_cast<std::size_t>(n)), now_ns);
  }
}

void PaparazziLink::Receive(std::span<const std::uint8_t> datagram, std::int64_t now_ns) {
  const std::uint64_t framing_errors_before = parser_.checksum_errors() + parser_.length_errors();
  for (const std::uint8_t byte : datagram) {
    if (parser_.Push(byte)) Handle(parser_.frame(), now_ns);
  }
  const std::uint64_t framing_errors = parser_.checksum_errors() + parser_.length_errors();
  std::lock_guard<std::mutex> lock(mutex_);
  counters_.receive_errors += framing_errors - framing_errors_before;
}

void PaparazziLink::Handle(const pprz::Frame& frame, std::int64_t now_ns) {
  if (frame.header.class_id != pprz::kClassTelemetry ||
      frame.header.source != options_.aircraft_id) {
    return;  // another aircraft, or uplink echoed back
  }
  std::lock_guard<std::mutex> lock(mutex_);
  bool decoded = false;
  bool usable = true;  // false: decoded, but a value is NaN, infinite or out of range
  switch (frame.header.message_id) {
    case pprz::kMsgAttitude: {
      pprz::Attitude m;
      if ((decoded = pprz::Parse(frame.payload, &m))) {
        usable = Within(m.phi_rad, kMaxAngle_rad) && Within(m.theta_rad, kMaxAngle_rad) &&
                 Within(m.psi_rad, kMaxAngle_rad);
        if (usable) {
          FromFrd({m.phi_rad, m.theta_rad, m.psi_rad}, &attitude_rad_[0], &attitude_rad_[1],
                  &attitude_rad_[2]);
        }
      }
      break;
    }
    case pprz::kMsgBodyRatesAccel: {
      pprz::BodyRatesAccel m;
      if ((decoded = pprz::Parse(frame.payload, &m))) {
        usable = Within(m.p_radps, kMaxRate_radps) && Within(m.q_radps, kMaxRate_radps) &&
                 Within(m.r_radps, kMaxRate_radps);
      }
      if (usable) {
        ImuSample s;
        s.stamp_ns = now_ns;
        s.gyro_radps[0] = m.p_radps;
        s.gyro_radps[1] = -m.q_radps;
        s.gyro_radps[2] = -m.r_radps;
        s.accel_mps2[0] = m.ax * pprz::kAccelLsb_mps2;
        s.accel_mps2[1] = -m.ay * pprz::kAccelLsb_mps2;
        s.accel_mps2[2] = -m.az * pprz::kAccelLsb_mps2;
        for (int k = 0; k < 3; ++k) s.attitude_rad[k] = attitude_rad_[k];
        if (imu_count_ == kQueue) {  // the consumer fell behind: drop the oldest, count it
          imu_head_ = (imu_head_ + 1) % kQueue;
          --imu_count_;
          ++imu_dropped_;
        }
        imu_queue_[(imu_head_ + imu_count_) % kQueue] = s;
        ++imu_count_;
      }
      break;
    }
    case pprz::kMsgRotorcraftFp: {
      pprz::RotorcraftFp m;
      if ((decoded = pprz::Parse(frame.payload, &m))) {
        state_.height_m = m.up * pprz::kPositionLsb_m;  // integers: any value is in range
        state_.vertical_speed_mps = m.vup * pprz::kSpeedLsb_mps;
      }
      break;
    }
    case pprz::kMsgEnergy: {
      pprz::Energy m;
      if ((decoded = pprz::Parse(frame.payload, &m))) {
        usable = std::isfinite(m.voltage_V) && m.voltage_V >= 0.0F &&
                 static_cast<double>(m.voltage_V) <= kMaxVoltage_V;
        if (usable) state_.battery_V = m.voltage_V;
      }
      break;
    }
    default: return;  // telemetry we do not use
  }
  if (decoded && !usable) {
    ++counters_.rejected;
  } else if (decoded) {
    ++counters_.received;
    last_telemetry_ns_ = now_ns;
  } else {
    ++counters_.receive_errors;
  }
}

AutopilotState PaparazziLink::State(std::int64_t now_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AutopilotState s = state_;
  s.link_age_s = last_telemetry_ns_ < 0 ? std::numeric_limits<double>::infinity()
                                        : static_cast<double>(now_ns - last_telemetry_ns_) * 1e-9;
  s.link_ok = s.link_age_s <= options_.link_timeout_s;
  s.armed = commanding_;
  return s;
}

bool PaparazziLink::SendFrame(std::uint8_t class_id, std::uint8_t message_id,
                              std::span<const std::uint8_t> payload) {
  pprz::Header h;
  h.source = options_.sender_id;
  h.destination = options_.aircraft_id;
  h.class_id = class_id;
  h.message_id = message_id;
  std::array<std::uint8_t, pprz::kMaxFrame> frame{};
  const std::size_t length = pprz::EncodeFrame(h, payload, frame);
  const ssize_t sent =
      length == 0 ? -1
                  : ::sendto(socket_, frame.data(), length, 0,
                             reinterpret_cast<const sockaddr*>(&autopilot_), sizeof(autopilot_));
  std::lock_guard<std::mutex> lock(mutex_);
  if (sent == static_cast<ssize_t>(length)) {
    ++counters_.sent;
    return true;
  }
  ++counters_.send_errors;
  return false;
}

bool PaparazziLink::SendAttitudeThrust(const AttitudeThrustSetpoint& setpoint, std::int64_t) {
  const AttitudeFrd frd = ToFrd(setpoint.roll_rad, setpoint.pitch_rad, 0.0);
  pprz::DesiredSetpoint m;
  m.ac_id = options_.aircraft_id;
  m.flag = pprz::kSetpointAttitudeThrust;
  m.ux = static_cast<float>(frd.phi_rad);
  m.uy = static_cast<float>(frd.theta_rad);
  m.uz = static_cast<float>(setpoint.thrust_normalized);
  std::array<std::uint8_t, pprz::kDesiredSetpointSize> payload{};
  pprz::Serialize(m, payload);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    commanding_ = true;
  }
  return SendFrame(pprz::kClassDatalink, pprz::kMsgDesiredSetpoint, payload);
}

bool PaparazziLink::SendMotorsOff(std::int64_t) {
  pprz::EmergencyCmd m;
  m.ac_id = options_.aircraft_id;
  m.cmd = pprz::kEmergencyKill;
  std::array<std::uint8_t, pprz::kEmergencyCmdSize> payload{};
  pprz::Serialize(m, payload);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    commanding_ = false;
  }
  return SendFrame(pprz::kClassDatalink, pprz::kMsgEmergencyCmd, payload);
}

void PaparazziLink::Release(std::int64_t) {
  // Nothing to send: FlowINDI's Paparazzi module drops back to the autopilot's own mode when
  // setpoints stop arriving.
  std::lock_guard<std::mutex> lock(mutex_);
  commanding_ = false;
}

LinkCounters PaparazziLink::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

std::size_t PaparazziLink::TakeImu(std::span<ImuSample> out) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t n = 0;
  while (n < out.size() && imu_count_ > 0) {
    out[n++] = imu_queue_[imu_head_];
    imu_head_ = (imu_head_ + 1) % kQueue;
    --imu_count_;
  }
  return n;
}

}  // namespace flowindi::hal
