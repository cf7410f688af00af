// flowindi_console as a separate process, with this test process in the controller's seat on
// the same DDS domain: invalid input is rejected with a message and nothing reaches the bus;
// scripted waits end on the controller's telemetry; several consoles at once leave exactly one
// current setpoint, which a controller that starts late receives.
#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/config/ground_station.pb.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/TelemetryPubSubTypes.h"
#include "test_support.h"

namespace rt = flowindi::runtime;
namespace msgs = flowindi_msgs::msg;
using flowindi::testing::Binary;
using flowindi::testing::RunCommand;

namespace {

// The controller's side of control/setpoint: every sample received, in order.
class SetpointListener {
 public:
  explicit SetpointListener(rt::Node* node)
      : subscription_(node->Subscribe<msgs::SetpointPubSubType>(
            rt::topic::kControlSetpoint, [this](const msgs::Setpoint& s, const rt::SampleMeta&) {
              std::lock_guard<std::mutex> lock(mutex_);
              samples_.push_back(s);
            })) {}
  std::vector<msgs::Setpoint> samples() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return samples_;
  }
  bool WaitForCount(std::size_t count, double timeout_s) const {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < deadline) {
      if (samples().size() >= count) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return samples().size() >= count;
  }

 private:
  mutable std::mutex mutex_;
  std::vector<msgs::Setpoint> samples_;
  std::unique_ptr<rt::Subscription<msgs::SetpointPubSubType>> subscription_;
};

class ConsoleProcess : public ::testing::Test {
 protected:
  ConsoleProcess()
      : options_(flowindi::testing::TestNodeOptions("gscon")), node_("controller", options_) {}

  std::vector<std::string> Args(std::vector<std::string> extra) const {
    std::vector<std::string> args = {"--vehicle",   options_.vehicle(),
                                     "--domain",    std::to_string(options_.domain_id()),
                                     "--log-level", "warn"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }

  flowindi::config::NodeOptions options_;
  rt::Node node_;
};

}  // namespace

TEST_F(ConsoleProcess, InvalidInputIsRejectedWithAMessageAndNothingIsSent) {
  // GIVEN a controller-side reader matched with consoles on the bus
  SetpointListener listener(&node_);
  // WHEN scripted consoles are given invalid values
  const auto out_of_range = RunCommand(Binary("flowindi_console"), Args({"-e", "track 5 0 0"}), 60);
  const auto positive = RunCommand(Binary("flowindi_console"), Args({"-e", "land 0.2"}), 60);
  const auto not_a_number =
      RunCommand(Binary("flowindi_console"), Args({"-e", "hover", "-e", "set z abc"}), 60);
  // AND an interactive console (stdin a pipe) gets invalid lines, then one valid line
  const auto piped = RunCommand(
      "/bin/sh",
      {"-c", "printf 'land nan\\ntrack 0 0\\nset x 9\\nflyaway\\nhover\\n' | " +
                 Binary("flowindi_console") + " --vehicle " + options_.vehicle() + " --domain " +
                 std::to_string(options_.domain_id()) + " --log-level warn"},
      60);
  // THEN each invalid script fails with exit 1 and a message, and sends nothing
  EXPECT_EQ(out_of_range.exit_status, 1);
  EXPECT_NE(out_of_range.err.find("track: theta_x* = 5 is outside [-1.5, 1.5] "
                                  "(console.max_lateral_flow_radps)"),
            std::string::npos)
      << out_of_range.err;
  EXPECT_EQ(positive.exit_status, 1);
  EXPECT_NE(positive.err.find("land: theta_z* must be negative"), std::string::npos)
      << positive.err;
  EXPECT_EQ(not_a_number.exit_status, 1);  // the valid 'hover' before it was not sent either
  EXPECT_NE(not_a_number.err.find("--execute:2: set: value: 'abc' is not a number"),
            std::string::npos)
      << not_a_number.err;
  EXPECT_NE(not_a_number.err.find("script rejected, nothing sent"), std::string::npos);
  // AND the piped console reported all four bad lines and sent only the valid one
  EXPECT_EQ(piped.exit_status, 1) << piped.out << piped.err;
  EXPECT_NE(piped.err.find("land: theta_z*: nan is not finite (nothing sent)"), std::string::npos)
      << piped.err;
  EXPECT_NE(piped.err.find("track: wrong number of arguments (2)"), std::string::npos);
  EXPECT_NE(piped.err.find("set: theta_x* = 9 is outside"), std::string::npos);
  EXPECT_NE(piped.err.find("unknown command 'flyaway'"), std::string::npos);
  ASSERT_TRUE(listener.WaitForCount(1, 10.0)) << piped.out << piped.err;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto samples = listener.samples();
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0].mode_request(), msgs::MODE_REQUEST_HOVER);
}

TEST_F(ConsoleProcess, ScriptedWaitEndsOnTheControllersTelemetry) {
  // GIVEN this process acting as the controller: it echoes the setpoint and reports land, then
  // touchdown 2 s after the landing request
  SetpointListener listener(&node_);
  auto telemetry = node_.Advertise<msgs::TelemetryPubSubType>(rt::topic::kControlTelemetry);
  std::atomic<bool> stop{false};
  std::thread controller([&] {
    std::optional<std::chrono::steady_clock::time_point> landing_since;
    while (!stop) {
      const auto samples = listener.samples();
      msgs::Telemetry t;
      t.mode(msgs::CONTROLLER_MODE_HOVER);
      if (!samples.empty()) {
        t.setpoint_radps(samples.back().flow_radps());
        if (samples.back().mode_request() == msgs::MODE_REQUEST_LAND) {
          if (!landing_since) landing_since = std::chrono::steady_clock::now();
          t.mode(std::chrono::steady_clock::now() - *landing_since > std::chrono::seconds(2)
                     ? msgs::CONTROLLER_MODE_TOUCHDOWN
                     : msgs::CONTROLLER_MODE_LAND);
        }
      }
      telemetry->Publish(t);
      std::this_thread::sleep_for(std::chrono::milliseconds(11));
    }
  });
  // WHEN a script lands and waits for touchdown
  const auto landed = RunCommand(
      Binary("flowindi_console"),
      Args({"-e", "wait link timeout 20", "-e", "land -0.2", "-e", "wait setpoint timeout 10", "-e",
            "wait mode land timeout 10", "-e", "wait mode touchdown timeout 10"}),
      90);
  // AND another waits for a mode that never comes
  const auto stuck =
      RunCommand(Binary("flowindi_console"),
                 Args({"-e", "wait link timeout 20", "-e", "wait mode failsafe timeout 1.5"}), 90);
  stop = true;
  controller.join();
  // THEN the first succeeds after about 2 s of landing, the second fails at its timeout
  EXPECT_EQ(landed.exit_status, 0) << landed.out << landed.err;
  EXPECT_NE(landed.out.find("wait mode touchdown: reached after"), std::string::npos) << landed.out;
  EXPECT_EQ(stuck.exit_status, 1) << stuck.out << stuck.err;
  EXPECT_NE(stuck.err.find(
                "--execute:2: wait mode failsafe: timed out after 1.5 s; status: mode touchdown"),
            std::string::npos)
      << stuck.err;
}

TEST_F(ConsoleProcess, ThePrimaryConsoleHoldsTheVehicleOverABackup) {
  // GIVEN primary console A sends hover, and 1.5 s later backup console B sends land -0.2,
  // with a stamp newer than A's; both stay up
  SetpointListener early(&node_);
  rt::ProcessSpec a;
  a.executable = Binary("flowindi_console");
  a.args = Args({"--console-id", "alpha", "-e", "hover", "-e", "sleep 7"});
  rt::ProcessSpec b;
  b.executable = Binary("flowindi_console");
  b.args = Args({"--console-id", "bravo", "--backup", "-e", "sleep 1.5", "-e", "land -0.2", "-e",
                 "sleep 5.5"});
  std::mutex mutex;
  std::string b_log;
  rt::Subprocess console_a(a, [](const std::string&, bool) {});
  rt::Subprocess console_b(b, [&](const std::string& line, bool) {
    std::lock_guard<std::mutex> lock(mutex);
    b_log += line + "\n";
  });
  // WHEN a controller starts late, after both have sent
  ASSERT_TRUE(early.WaitForCount(1, 20.0)) << early.samples().size();
  std::this_thread::sleep_for(std::chrono::milliseconds(2300));
  rt::Node late_node("controller_late", options_);
  SetpointListener late(&late_node);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  // THEN a reader present throughout took A's hover only: B's newer landing never held
  const auto seen = early.samples();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].mode_request(), msgs::MODE_REQUEST_HOVER);
  EXPECT_EQ(std::string(seen[0].source().data()), "alpha");
  // AND the late controller holds A's hover as the current setpoint
  const auto current = late.samples();
  ASSERT_GE(current.size(), 1u);
  EXPECT_EQ(current.back().mode_request(), msgs::MODE_REQUEST_HOVER);
  EXPECT_EQ(std::string(current.back().source().data()), "alpha");
  EXPECT_EQ(console_a.Wait(std::chrono::seconds(20)).value_or(-1), 0);
  EXPECT_EQ(console_b.Wait(std::chrono::seconds(20)).value_or(-1), 0);
  // AND the backup said who holds the vehicle
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_NE(b_log.find("console 'alpha' holds the vehicle"), std::string::npos) << b_log;
}
