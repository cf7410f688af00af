// Fault campaign (issue 19): the controller process frozen (SIGSTOP) for 0.5 s and for 3 s in
// flight, against the real flowindi_hal over DDS and a loopback Paparazzi endpoint. A frozen
// process says nothing on DDS, like a dead one, and then wakes up with old state. GIVEN commands
// flowing, WHEN the commander stops, THEN within 200 ms the hal flies the failsafe; WHEN it
// resumes, its commands reach the hal again, yet the hal keeps the failsafe (no stale or resumed
// setpoint is applied) until the operator's explicit reset hands control back.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "fake_paparazzi.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/VehicleStatusPubSubTypes.h"
#include "hal_rig.h"
#include "test_support.h"

namespace flowindi::hal {
namespace {

namespace msg = flowindi_msgs::msg;
using testing::FakePaparazzi;

class FrozenController : public ::testing::TestWithParam<double> {};

TEST_P(FrozenController, FailsafeWithin200msAndTheResumedControllerIsNotObeyedUntilReset) {
  const double freeze_s = GetParam();
  const std::string vehicle = flowindi::testing::UniqueVehicle("halfreeze");
  const unsigned domain = flowindi::testing::UniqueDomain();
  const std::uint16_t hal_port = testing::FreeUdpPort();
  FakePaparazzi paparazzi(hal_port, 100.0);
  flowindi::testing::TempDir dir;
  const std::string config =
      dir.WriteFile("hal.pbtxt", HalConfig(vehicle, domain, paparazzi.uplink_port(), hal_port));
  config::NodeOptions options = flowindi::testing::TestNodeOptions("halfreeze");
  options.set_vehicle(vehicle);
  options.set_domain_id(domain);
  rt::Node node("hal_freeze_test", options);
  std::mutex status_mutex;
  msg::VehicleStatus last_status;
  auto status_sub = node.Subscribe<msg::VehicleStatusPubSubType>(
      rt::topic::kVehicleStatus, [&](const msg::VehicleStatus& s, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(status_mutex);
        last_status = s;
      });
  auto setpoint_pub = node.Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint);
  std::uint64_t reset_sequence = 0;
  auto request_reset = [&] {
    msg::Setpoint reset;
    reset.stamp_ns(MonotonicNowNs());
    reset.sequence_number(++reset_sequence);
    reset.mode_request(7);  // MODE_REQUEST_RESET
    return setpoint_pub->Publish(reset);
  };
  auto status = [&] {
    std::lock_guard<std::mutex> lock(status_mutex);
    return last_status;
  };

  rt::ProcessSpec hal_spec;
  hal_spec.executable = flowindi::testing::Binary("flowindi_hal");
  hal_spec.args = {"--config", config};
  rt::Subprocess hal(hal_spec);
  rt::Subprocess commander(Commander(vehicle, domain));

  // GIVEN the commander's setpoints flowing steadily to the autopilot (reset while a late
  // command under load trips the failsafe before the test starts)
  ASSERT_TRUE(setpoint_pub->WaitForReaders(1, 20.0));
  int attempts = 0;
  while (!WaitFor(
      [&] {
        const auto r = paparazzi.Records();
        return r.size() >= 50 && std::all_of(r.end() - 50, r.end(), IsCommanderSetpoint) &&
               status().failsafe() == 0;
      },
      1.0)) {
    ASSERT_LT(++attempts, 20) << "the hal never reached steady forwarding";
    request_reset();
  }

  // WHEN the commander is frozen
  const std::int64_t frozen_ns = MonotonicNowNs();
  commander.Signal(SIGSTOP);
  // THEN within 200 ms the uplink carries the failsafe's setpoints, not the commander's
  std::int64_t first_failsafe_ns = -1;
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const UplinkRecord& r : paparazzi.Records()) {
          if (r.received_ns > frozen_ns && r.message_id == pprz::kMsgDesiredSetpoint &&
              !IsCommanderSetpoint(r)) {
            first_failsafe_ns = r.received_ns;
            return true;
          }
        }
        return false;
      },
      2.0));
  const double reaction_s = static_cast<double>(first_failsafe_ns - frozen_ns) * 1e-9;
  std::printf("freeze %.1f s: failsafe after %.1f ms\n", freeze_s, reaction_s * 1e3);
  EXPECT_LT(reaction_s, 0.200);

  // WHEN it wakes up after freeze_s
  std::this_thread::sleep_until(
      std::chrono::steady_clock::now() +
      std::chrono::duration<double>(freeze_s -
                                    static_cast<double>(MonotonicNowNs() - frozen_ns) * 1e-9));
  commander.Signal(SIGCONT);
  const std::int64_t resumed_ns = MonotonicNowNs();
  // THEN its commands reach the hal again (vehicle/status: the last command is fresh) ...
  ASSERT_TRUE(WaitFor(
      [&] {
        const msg::VehicleStatus s = status();
        return s.stamp_ns() > resumed_ns && s.command_age_s() >= 0.0 && s.command_age_s() < 0.05;
      },
      10.0))
      << "the resumed commander's commands never reached the hal";
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // ... but not one of them went up to the autopilot: the hal still flies the failsafe
  std::size_t obeyed_after_resume = 0;
  for (const UplinkRecord& r : paparazzi.Records()) {
    if (r.received_ns > first_failsafe_ns && IsCommanderSetpoint(r)) ++obeyed_after_resume;
  }
  EXPECT_EQ(obeyed_after_resume, 0u);
  EXPECT_EQ(status().failsafe(), 1);

  // AND only the operator's reset hands control back to the controller
  bool handed_back = false;
  for (int i = 0; i < 10 && !handed_back; ++i) {
    ASSERT_TRUE(request_reset());
    handed_back = WaitFor([&] { return IsCommanderSetpoint(paparazzi.Records().back()); }, 0.5);
  }
  EXPECT_TRUE(handed_back) << "the reset did not hand control back";
  EXPECT_EQ(paparazzi.checksum_errors(), 0U);
  commander.Stop();
  EXPECT_EQ(hal.Stop(std::chrono::seconds(5)), 0);
}

std::string FreezeName(const ::testing::TestParamInfo<double>& freeze) {
  return freeze.param < 1.0 ? "HalfASecond" : "ThreeSeconds";
}

INSTANTIATE_TEST_SUITE_P(Freeze, FrozenController, ::testing::Values(0.5, 3.0), FreezeName);

}  // namespace
}  // namespace flowindi::hal
