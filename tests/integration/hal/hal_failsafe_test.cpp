// The hal's failsafe across processes: a controller process (flowindi_test_commander, standing
// in for flowindi_controller) commands the real flowindi_hal over DDS, the hal talks PPRZLINK v2
// over UDP to a loopback Paparazzi endpoint in this test, which decodes every uplink frame.
// GIVEN commands flowing, WHEN the controller process is killed (SIGKILL: no goodbye on DDS),
// THEN within 200 ms the hal enters failsafe, reports it on vehicle/status, and sends level
// attitude and bounded-descent thrust; it hands back only on an explicit MODE_REQUEST_RESET.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "fake_paparazzi.h"
#include "hal_rig.h"
#include "flowindi/hal/thrust_calibration.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/VehicleStatusPubSubTypes.h"
#include "test_support.h"

namespace flowindi::hal {
namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
using testing::FakePaparazzi;
using testing::UplinkRecord;

TEST(HalFailsafe, KilledControllerEngagesFailsafeWithin200msAndOnlyAResetHandsBack) {
  const std::string vehicle = flowindi::testing::UniqueVehicle("halfs");
  const unsigned domain = flowindi::testing::UniqueDomain();
  const std::uint16_t hal_port = testing::FreeUdpPort();
  FakePaparazzi paparazzi(hal_port, 100.0);
  flowindi::testing::TempDir dir;
  const std::string config =
      dir.WriteFile("hal.pbtxt", HalConfig(vehicle, domain, paparazzi.uplink_port(), hal_port));

  // The test's own participant: watches vehicle/status, issues the hand-back setpoint.
  config::NodeOptions options = flowindi::testing::TestNodeOptions("halfs");
  options.set_vehicle(vehicle);
  options.set_domain_id(domain);
  rt::Node node("hal_test", options);
  std::mutex status_mutex;
  std::vector<msg::VehicleStatus> statuses;
  auto status_sub = node.Subscribe<msg::VehicleStatusPubSubType>(
      rt::topic::kVehicleStatus, [&](const msg::VehicleStatus& s, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(status_mutex);
        statuses.push_back(s);
      });
  auto setpoint_pub = node.Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint);

  rt::ProcessSpec hal_spec;
  hal_spec.executable = flowindi::testing::Binary("flowindi_hal");
  hal_spec.args = {"--config", config};
  rt::Subprocess hal(hal_spec);
  auto commander = std::make_unique<rt::Subprocess>(Commander(vehicle, domain));

  // GIVEN the commander's setpoints reaching the autopilot endpoint
  ASSERT_TRUE(WaitFor(
      [&] {
        const auto r = paparazzi.Records();
        return std::any_of(r.begin(), r.end(), IsCommanderSetpoint);
      },
      20.0))
      << "the hal never forwarded the commander's setpoints";
  std::uint64_t reset_sequence = 0;
  auto request_reset = [&] {
    msg::Setpoint reset;
    reset.stamp_ns(MonotonicNowNs());
    reset.sequence_number(++reset_sequence);
    reset.mode_request(7);  // MODE_REQUEST_RESET
    return setpoint_pub->Publish(reset);
  };
  auto status_is = [&](std::uint8_t failsafe) {
    std::lock_guard<std::mutex> lock(status_mutex);
    return !statuses.empty() && statuses.back().link_ok() == 1 &&
           statuses.back().failsafe() == failsafe && statuses.back().armed() == 1;
  };
  ASSERT_TRUE(setpoint_pub->WaitForReaders(1, 5.0));
  // On a loaded 2-core machine a command can be late by more than the 100 ms deadline; the hal
  // then rightly engages the failsafe. Reset (as an operator would) until the stream is steady.
  int spurious = 0;
  while (!WaitFor([&] { return status_is(0); }, 1.0)) {
    ASSERT_LT(++spurious, 10) << "the hal never reached steady forwarding";
    request_reset();
  }
  std::printf("failsafes before the kill (late commands under load): %d\n", spurious);
  // AND flowing steadily: the last 50 uplink frames are all the commander's
  ASSERT_TRUE(WaitFor(
      [&] {
        const auto r = paparazzi.Records();
        return r.size() >= 50 && std::all_of(r.end() - 50, r.end(), IsCommanderSetpoint) &&
               status_is(0);
      },
      10.0));

  // WHEN the controller process is killed
  const std::int64_t killed_ns = MonotonicNowNs();
  commander->Signal(SIGKILL);
  commander->Wait(std::chrono::seconds(5));

  // THEN the setpoints turn into the failsafe's ramp to level within 200 ms
  std::int64_t first_failsafe_ns = -1;
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const UplinkRecord& r : paparazzi.Records()) {
          if (r.received_ns > killed_ns && r.message_id == pprz::kMsgDesiredSetpoint &&
              !IsCommanderSetpoint(r)) {
            first_failsafe_ns = r.received_ns;
            return true;
          }
        }
        return false;
      },
      2.0))
      << "no failsafe setpoint after the kill";
  const double reaction_s = static_cast<double>(first_failsafe_ns - killed_ns) * 1e-9;
  std::printf("failsafe reaction after SIGKILL: %.1f ms\n", reaction_s * 1e3);
  EXPECT_LT(reaction_s, 0.200);

  // AND vehicle/status reports it, reason command timeout, also within 200 ms
  std::int64_t status_failsafe_ns = -1;
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(status_mutex);
        for (const auto& s : statuses) {
          if (s.failsafe() == 1) {
            status_failsafe_ns = s.stamp_ns();
            EXPECT_EQ(s.failsafe_reason(), 1);  // FAILSAFE_COMMAND_TIMEOUT
            return true;
          }
        }
        return false;
      },
      2.0));
  std::printf("vehicle/status failsafe stamp after SIGKILL: %.1f ms\n",
              static_cast<double>(status_failsafe_ns - killed_ns) * 1e-9 * 1e3);
  EXPECT_LT(static_cast<double>(status_failsafe_ns - killed_ns) * 1e-9, 0.200);

  // AND the attitude goes level no faster than the level rate, then stays level; with the
  // telemetry's vertical speed 0 the thrust is below hover by the speed loop's demand
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  const double hover_N = kMass * 9.81;
  ThrustCalibration thrust;
  thrust.hover_thrust_N = hover_N;
  thrust.hover_normalized = kHoverNormalized;
  const double descend_from_rest =
      thrust.ToNormalized(hover_N + kMass * kSpeedGain * (-kDescentRate - 0.0));
  {
    const auto records = paparazzi.Records();
    double previous_uy = -kPitch;
    std::int64_t previous_ns = first_failsafe_ns;
    int level = 0;
    for (const UplinkRecord& r : records) {
      if (r.received_ns < first_failsafe_ns || r.message_id != pprz::kMsgDesiredSetpoint) continue;
      const double dt = static_cast<double>(r.received_ns - previous_ns) * 1e-9;
      // the slope is bounded by the level rate (with margin for UDP arrival jitter)
      EXPECT_LE(std::abs(static_cast<double>(r.setpoint.uy) - previous_uy), kLevelRate * dt + 0.02);
      previous_uy = r.setpoint.uy;
      previous_ns = r.received_ns;
      if (r.received_ns > first_failsafe_ns + 300'000'000) {
        ++level;
        EXPECT_EQ(r.setpoint.ux, 0.0F);
        EXPECT_EQ(r.setpoint.uy, 0.0F);
        EXPECT_NEAR(r.setpoint.uz, descend_from_rest, 1e-5);
      }
    }
    EXPECT_GT(level, 20);
    std::printf("level failsafe setpoints: %d, thrust %.4f (hover %.2f)\n", level,
                descend_from_rest, kHoverNormalized);
  }

  // AND the descent is bounded: at the bound the thrust is hover, faster it brakes
  paparazzi.set_vertical_speed(-kDescentRate);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  float at_bound = paparazzi.Records().back().setpoint.uz;
  EXPECT_NEAR(at_bound, kHoverNormalized, 1e-4);
  paparazzi.set_vertical_speed(-0.8);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const float too_fast = paparazzi.Records().back().setpoint.uz;
  EXPECT_NEAR(too_fast, thrust.ToNormalized(hover_N + kMass * kSpeedGain * 0.3), 1e-4);
  EXPECT_GT(too_fast, kHoverNormalized);
  paparazzi.set_vertical_speed(-kDescentRate);

  // AND a restarted controller alone does not end the failsafe ...
  const auto restarted = std::chrono::steady_clock::now();
  commander = std::make_unique<rt::Subprocess>(Commander(vehicle, domain));
  // (vehicle/status carries the age of the last command the hal accepted)
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(status_mutex);
        return statuses.back().command_age_s() >= 0.0 && statuses.back().command_age_s() < 0.05;
      },
      15.0))
      << "the restarted controller's commands never reached the hal";
  std::printf("restarted controller's commands reach the hal after %.2f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - restarted).count());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto before_reset = paparazzi.Records();
  EXPECT_FALSE(IsCommanderSetpoint(before_reset.back()));
  {
    std::lock_guard<std::mutex> lock(status_mutex);
    EXPECT_EQ(statuses.back().failsafe(), 1);
  }
  // ... only the explicit reset request does (repeated while a late command makes the hal
  // refuse it, as it must: it hands back only while fresh commands flow)
  int attempts = 0;
  bool handed_back = false;
  while (!handed_back && attempts < 10) {
    ++attempts;
    ASSERT_TRUE(request_reset());
    handed_back = WaitFor([&] { return IsCommanderSetpoint(paparazzi.Records().back()); }, 0.5);
  }
  ASSERT_TRUE(handed_back) << "the reset did not hand control back";
  std::printf("handed back after %d reset request(s)\n", attempts);
  EXPECT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(status_mutex);
        return statuses.back().failsafe() == 0;
      },
      2.0));
  EXPECT_EQ(paparazzi.checksum_errors(), 0U);

  commander->Stop();
  EXPECT_EQ(hal.Stop(std::chrono::seconds(5)), 0);
}

// The same with the real flowindi_controller: it flies on a flow state held at hover (a stand-in
// estimator in this test publishes it), is killed, and the hal takes over. When the operator's
// reset follows, the controller leaves the failsafe it entered from vehicle/status, and the hal
// hands the vehicle back to the autopilot's own mode (the controller is idle after a reset).
TEST(HalFailsafe, KilledRealControllerEngagesFailsafeWithin200msAndTheResetReleases) {
  const std::string controller_binary = flowindi::testing::Binary("flowindi_controller");
  ASSERT_TRUE(std::filesystem::exists(controller_binary)) << controller_binary;
  const std::string vehicle = flowindi::testing::UniqueVehicle("halctl");
  const unsigned domain = flowindi::testing::UniqueDomain();
  const std::uint16_t hal_port = testing::FreeUdpPort();
  FakePaparazzi paparazzi(hal_port, 100.0);
  flowindi::testing::TempDir dir;
  // The 1.2 kg vehicle of deploy/config/controller.pbtxt: hover 11.77 N at normalised 0.5.
  std::string text = HalConfig(vehicle, domain, paparazzi.uplink_port(), hal_port);
  text.replace(text.find("mass_kg: 0.536 max_thrust_N: 8.36"), 34,
               "mass_kg: 1.2 max_thrust_N: 23.5");
  text.replace(text.find("hover_normalized: 0.52"), 22, "hover_normalized: 0.5");
  const std::string config = dir.WriteFile("hal.pbtxt", text);

  config::NodeOptions options = flowindi::testing::TestNodeOptions("halctl");
  options.set_vehicle(vehicle);
  options.set_domain_id(domain);
  rt::Node node("hal_ctl_test", options);
  std::mutex status_mutex;
  msg::VehicleStatus last_status;
  std::int64_t status_failsafe_ns = -1;
  auto status_sub = node.Subscribe<msg::VehicleStatusPubSubType>(
      rt::topic::kVehicleStatus, [&](const msg::VehicleStatus& s, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(status_mutex);
        last_status = s;
        if (s.failsafe() == 1 && status_failsafe_ns < 0) status_failsafe_ns = s.stamp_ns();
      });
  std::atomic<std::uint8_t> controller_mode{255};
  auto command_sub = node.Subscribe<msg::CommandPubSubType>(
      rt::topic::kControlCommand,
      [&](const msg::Command& c, const rt::SampleMeta&) { controller_mode.store(c.mode()); });
  auto setpoint_pub = node.Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint);
  auto flow_pub = node.Advertise<msg::FlowStatePubSubType>(rt::topic::kFlowState);
  std::atomic<bool> stop_flow{false};
  std::thread estimator;
  struct JoinOnExit {
    std::atomic<bool>* stop;
    std::thread* thread;
    ~JoinOnExit() {
      stop->store(true);
      if (thread->joinable()) thread->join();
    }
  } join_estimator{&stop_flow, &estimator};
  estimator = std::thread([&] {  // flow state at hover, stamped on the vehicle clock, 100 Hz
    std::uint64_t seq = 0;
    auto next = std::chrono::steady_clock::now();
    while (!stop_flow.load()) {
      msg::FlowState f;
      f.stamp_ns(MonotonicNowNs());
      f.source_stamp_ns(f.stamp_ns());
      f.sequence_number(seq++);
      f.valid(1);
      flow_pub->Publish(f);
      next += std::chrono::milliseconds(10);
      std::this_thread::sleep_until(next);
    }
  });
  std::uint64_t setpoint_sequence = 0;
  auto request = [&](std::uint8_t mode_request) {
    msg::Setpoint sp;
    sp.stamp_ns(MonotonicNowNs());
    sp.sequence_number(++setpoint_sequence);
    sp.mode_request(mode_request);
    return setpoint_pub->Publish(sp);
  };

  rt::ProcessSpec hal_spec;
  hal_spec.executable = flowindi::testing::Binary("flowindi_hal");
  hal_spec.args = {"--config", config};
  rt::Subprocess hal(hal_spec);
  rt::ProcessSpec controller_spec;
  controller_spec.executable = controller_binary;
  controller_spec.args = {
      "--config",  flowindi::testing::SourceDir() + "/deploy/config/controller.pbtxt",
      "--vehicle", vehicle,
      "--domain",  std::to_string(domain),
      "--profile", "udp"};
  auto controller = std::make_unique<rt::Subprocess>(controller_spec);

  // GIVEN the controller armed and hovering, its commands reaching the autopilot endpoint
  ASSERT_TRUE(setpoint_pub->WaitForReaders(2, 20.0)) << "hal and controller never subscribed";
  const auto hovering = [&] { return controller_mode.load() == 1; };  // CONTROLLER_MODE_HOVER
  int attempts = 0;
  while (!WaitFor(hovering, 1.0)) {
    ASSERT_LT(++attempts, 20) << "the controller never hovered (mode "
                              << int(controller_mode.load()) << ")";
    if (controller_mode.load() == 6) request(7);  // failsafe (late input under load): reset
    request(1);                                   // MODE_REQUEST_ARM
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    request(3);  // MODE_REQUEST_HOVER
  }
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(status_mutex);
        if (last_status.failsafe() == 1) request(7);
        const auto r = paparazzi.Records();
        return last_status.failsafe() == 0 && r.size() >= 20 &&
               std::all_of(r.end() - 20, r.end(), [](const UplinkRecord& u) {
                 return u.message_id == pprz::kMsgDesiredSetpoint && u.setpoint.uz > 0.45F;
               });
      },
      10.0))
      << "the controller's hover commands never reached the autopilot steadily (last uz "
      << (paparazzi.Records().empty() ? -1.0F : paparazzi.Records().back().setpoint.uz) << ")";
  {
    std::lock_guard<std::mutex> lock(status_mutex);
    status_failsafe_ns = -1;
  }

  // WHEN the controller process is killed
  const std::int64_t killed_ns = MonotonicNowNs();
  controller->Signal(SIGKILL);
  controller->Wait(std::chrono::seconds(5));

  // THEN within 200 ms the setpoints become the failsafe's: thrust for the bounded descent from
  // rest, (11.77 - 1.2 * 3 * 0.5) / 11.77 * 0.5 = 0.4235, attitude ramping to level
  const float failsafe_uz = static_cast<float>((1.2 * 9.81 - 1.2 * 3.0 * 0.5) / (1.2 * 9.81) * 0.5);
  std::int64_t first_failsafe_ns = -1;
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const UplinkRecord& r : paparazzi.Records()) {
          if (r.received_ns > killed_ns && r.message_id == pprz::kMsgDesiredSetpoint &&
              std::abs(r.setpoint.uz - failsafe_uz) < 1e-4F) {
            first_failsafe_ns = r.received_ns;
            return true;
          }
        }
        return false;
      },
      2.0));
  const double reaction_s = static_cast<double>(first_failsafe_ns - killed_ns) * 1e-9;
  std::printf("real controller killed: failsafe setpoint after %.1f ms\n", reaction_s * 1e3);
  EXPECT_LT(reaction_s, 0.200);
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(status_mutex);
        return status_failsafe_ns > 0;
      },
      2.0));
  {
    std::lock_guard<std::mutex> lock(status_mutex);
    EXPECT_LT(static_cast<double>(status_failsafe_ns - killed_ns) * 1e-9, 0.200);
    EXPECT_EQ(last_status.failsafe_reason(), 1);  // FAILSAFE_COMMAND_TIMEOUT
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const UplinkRecord level = paparazzi.Records().back();
  EXPECT_EQ(level.setpoint.ux, 0.0F);
  EXPECT_EQ(level.setpoint.uy, 0.0F);
  EXPECT_NEAR(level.setpoint.uz, failsafe_uz, 1e-4F);

  // WHEN a new controller starts (disarmed: idle, or its own failsafe from vehicle/status) the
  // hal stays in failsafe, until the operator resets
  controller_mode.store(255);
  controller = std::make_unique<rt::Subprocess>(controller_spec);
  ASSERT_TRUE(WaitFor([&] { return controller_mode.load() != 255; }, 20.0))
      << "the restarted controller sent no command";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  {
    std::lock_guard<std::mutex> lock(status_mutex);
    EXPECT_EQ(last_status.failsafe(), 1);
  }
  std::printf("restarted controller in mode %d; the hal still in failsafe\n",
              static_cast<int>(controller_mode.load()));
  bool released = false;
  for (int k = 0; k < 10 && !released; ++k) {
    request(7);  // MODE_REQUEST_RESET
    released = WaitFor(
        [&] {
          std::lock_guard<std::mutex> lock(status_mutex);
          return last_status.failsafe() == 0;
        },
        0.5);
  }
  // THEN the failsafe ends and the autopilot is released: no more setpoints are sent
  ASSERT_TRUE(released) << "the reset never handed back";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::size_t sent = paparazzi.Records().size();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(paparazzi.Records().size(), sent) << "setpoints still sent after the hand-back";
  EXPECT_EQ(controller_mode.load(), 0);  // CONTROLLER_MODE_IDLE

  controller->Stop();
  EXPECT_EQ(hal.Stop(std::chrono::seconds(5)), 0);
}

}  // namespace
}  // namespace flowindi::hal
