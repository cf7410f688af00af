// Fault campaign (issue 19): a console restarted in flight. A console's script is a mission from
// its start (missions arm first, then send their setpoints); restarted by the launcher in the
// middle of a flight it used to replay it: arm again, and send the mission's first setpoints,
// which are stale by then (a mission that hovers first would stop a landing). Now a script whose
// first setpoint arms is not run into a flight in progress: the console hears the controller's
// telemetry first, and if it shows the vehicle hovering, tracking, landing or in failsafe it
// sends nothing and exits 1. This test is the controller's side of the bus: a mission run into
// a landing sends nothing; the same mission run into an idle controller flies as before.
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/TelemetryPubSubTypes.h"
#include "test_support.h"

namespace {

namespace rt = flowindi::runtime;
namespace msgs = flowindi_msgs::msg;
using flowindi::testing::Binary;
using flowindi::testing::RunCommand;

// The controller's seat: receives control/setpoint and publishes telemetry at 90 Hz in `mode`.
class ControllerSeat {
 public:
  ControllerSeat(rt::Node* node, std::uint8_t mode)
      : setpoints_(node->Subscribe<msgs::SetpointPubSubType>(
            rt::topic::kControlSetpoint,
            [this](const msgs::Setpoint& s, const rt::SampleMeta&) {
              std::lock_guard<std::mutex> lock(mutex_);
              received_.push_back(s);
            })),
        telemetry_(node->Advertise<msgs::TelemetryPubSubType>(rt::topic::kControlTelemetry)),
        publisher_([this, mode] {
          while (!stop_) {
            msgs::Telemetry t;
            t.mode(mode);
            telemetry_->Publish(t);
            std::this_thread::sleep_for(std::chrono::milliseconds(11));  // the camera's rate
          }
        }) {}
  ~ControllerSeat() {
    stop_ = true;
    publisher_.join();
  }
  std::vector<msgs::Setpoint> received() {
    std::lock_guard<std::mutex> lock(mutex_);
    return received_;
  }

 private:
  std::mutex mutex_;
  std::vector<msgs::Setpoint> received_;
  std::unique_ptr<rt::Subscription<msgs::SetpointPubSubType>> setpoints_;
  std::unique_ptr<rt::Publisher<msgs::TelemetryPubSubType>> telemetry_;
  std::atomic<bool> stop_{false};
  std::thread publisher_;
};

class RestartedConsole : public ::testing::Test {
 protected:
  RestartedConsole()
      : options_(flowindi::testing::TestNodeOptions("fconsole")), node_("controller", options_) {}
  flowindi::testing::CommandResult RunMission() {
    return RunCommand(
        Binary("flowindi_console"),
        {"--vehicle", options_.vehicle(), "--domain", std::to_string(options_.domain_id()),
         "--log-level", "warn", "--script", mission_, "--deliver-timeout", "10"},
        90);
  }
  flowindi::config::NodeOptions options_;
  rt::Node node_;
  flowindi::testing::TempDir dir_{"faults_console"};
  // The first lines of deploy/missions/static_landing_020.console, on the console's own clock.
  const std::string mission_ =
      dir_.WriteFile("mission.console", "at 0.10 arm\nat 0.15 land -0.2\n");
};

TEST_F(RestartedConsole, AMissionIsNotReplayedIntoALandingInProgress) {
  // GIVEN a controller landing (its telemetry says so, as every frame's does)
  ControllerSeat controller(&node_, msgs::CONTROLLER_MODE_LAND);
  // WHEN a console (restarted in flight) starts the mission's script
  const auto run = RunMission();
  // THEN it fails, saying why, and sent nothing: neither the arm nor the stale setpoint
  EXPECT_EQ(run.exit_status, 1) << run.out << run.err;
  EXPECT_NE(run.err.find("the vehicle is already in flight (controller mode land)"),
            std::string::npos)
      << run.err;
  EXPECT_EQ(run.out.find("sent "), std::string::npos) << run.out;
  EXPECT_TRUE(controller.received().empty()) << controller.received().size() << " setpoints";
}

TEST_F(RestartedConsole, TheSameMissionFliesFromAnIdleController) {
  // GIVEN an idle controller
  ControllerSeat controller(&node_, msgs::CONTROLLER_MODE_IDLE);
  // WHEN the console starts the mission's script
  const auto run = RunMission();
  // THEN it arms and lands as before: both setpoints reach the controller, in order (the
  // console waits until they are acknowledged before it exits)
  EXPECT_EQ(run.exit_status, 0) << run.out << run.err;
  const auto received = controller.received();
  ASSERT_EQ(received.size(), 2u) << run.out << run.err;
  EXPECT_EQ(received[0].mode_request(), msgs::MODE_REQUEST_ARM);
  EXPECT_EQ(received[1].mode_request(), msgs::MODE_REQUEST_LAND);
  EXPECT_EQ(received[1].flow_radps()[2], -0.2);
}

}  // namespace
