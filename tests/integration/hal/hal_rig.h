// What the hal's process tests share: the hal config of a Bebop 2 on a loopback Paparazzi
// endpoint, the stand-in controller process (flowindi_test_commander) and its setpoints.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <thread>

#include "fake_paparazzi.h"
#include "flowindi/hal/pprzlink.h"
#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace flowindi::hal {
namespace {

namespace rt = flowindi::runtime;
using testing::UplinkRecord;

// Failsafe parameters of the hal config below (Bebop 2).
constexpr double kMass = 0.536;
constexpr double kHoverNormalized = 0.52;
constexpr double kDescentRate = 0.5;
constexpr double kSpeedGain = 3.0;
constexpr double kLevelRate = 1.5;
constexpr double kPitch = 0.2;  // the commander's command, FlowINDI frame
constexpr double kRoll = -0.1;

std::string HalConfig(const std::string& vehicle, unsigned domain, std::uint16_t uplink,
                      std::uint16_t listen) {
  return "node { vehicle: \"" + vehicle + "\" domain_id: " + std::to_string(domain) +
         " profile: \"shm_udp\" }\n"
         "camera { source: \"none\" }\n"
         "autopilot { type: \"paparazzi\" paparazzi { autopilot_address: \"127.0.0.1\" "
         "autopilot_port: " +
         std::to_string(uplink) +
         " listen_address: \"127.0.0.1\" "
         "listen_port: " +
         std::to_string(listen) +
         " aircraft_id: 1 } link_timeout_s: 0.5 }\n"
         "failsafe { command_timeout_s: 0.15 descent_rate_mps: 0.5 vertical_speed_gain_per_s: 3 "
         "level_rate_radps: 1.5 mass_kg: 0.536 max_thrust_N: 8.36 }\n"
         "thrust { hover_normalized: 0.52 }\n"
         "control_rate_hz: 200\n"
         "command_deadline_s: 0.1\n";
}

rt::ProcessSpec Commander(const std::string& vehicle, unsigned domain) {
  rt::ProcessSpec spec;
  spec.executable = flowindi::testing::Binary("flowindi_test_commander");
  spec.args = {"--vehicle", vehicle,
               "--domain",  std::to_string(domain),
               "--profile", "udp",
               "--rate",    "100",
               "--pitch",   std::to_string(kPitch),
               "--roll",    std::to_string(kRoll),
               "--thrust",  "5.0",
               "--mode",    "1",
               "--armed",   "1"};
  return spec;
}

bool IsCommanderSetpoint(const UplinkRecord& r) {
  // The aerospace-frame DESIRED_SETPOINT of the commander: ux = roll, uy = -pitch.
  return r.message_id == pprz::kMsgDesiredSetpoint &&
         std::abs(r.setpoint.ux - static_cast<float>(kRoll)) < 1e-6F &&
         std::abs(r.setpoint.uy + static_cast<float>(kPitch)) < 1e-6F;
}

template <class Pred>
bool WaitFor(Pred done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return done();
}

}  // namespace
}  // namespace flowindi::hal
