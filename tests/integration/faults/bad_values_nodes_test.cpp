// Bad values at run time through the real nodes (issue 19): the vision, the estimator and the
// controller each run as a process over DDS, this test the only other participant, feeding them
// good samples and bad ones. Each bad sample is counted on the node's health (Health.faults, the
// exact number) and in its final log, gets the answer its node's core gives (an invalid flow, a
// held command) or none where an answer would be out of order, and no output carries a
// non-finite value. (The cores' own tests, *_bad_values_test, check every kind of bad value and
// that the good outputs equal those of a run without the bad ones.)
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/ClockPubSubTypes.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/Telemetry.h"
#include "flowindi_msgs/msg/VehicleStatusPubSubTypes.h"
#include "test_support.h"

namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
using namespace std::chrono_literals;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::int64_t kFrameNs = 11'111'111;  // 90 fps

// The samples of one topic as they arrive, for waiting on.
template <class T>
class Inbox {
 public:
  void Add(const T& sample) {
    std::lock_guard<std::mutex> lock(mutex_);
    samples_.push_back(sample);
    arrived_.notify_all();
  }
  // The first sample (from `from` on) that satisfies `match`, waiting up to `timeout`.
  std::optional<T> WaitFor(const std::function<bool(const T&)>& match,
                           std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    std::optional<T> found;
    arrived_.wait_for(lock, timeout, [&] {
      for (const T& s : samples_) {
        if (match(s)) {
          found = s;
          return true;
        }
      }
      return false;
    });
    return found;
  }
  std::vector<T> All() {
    std::lock_guard<std::mutex> lock(mutex_);
    return {samples_.begin(), samples_.end()};
  }

 private:
  std::mutex mutex_;
  std::condition_variable arrived_;
  std::deque<T> samples_;
};

std::string NodeName(const msg::Health& health) {
  return std::string(health.node().data(), strnlen(health.node().data(), health.node().size()));
}

// A node under test as its own process; its output kept for its final counters.
class NodeProcess {
 public:
  NodeProcess(const std::string& binary, std::vector<std::string> args) {
    rt::ProcessSpec spec;
    spec.executable = flowindi::testing::Binary(binary);
    spec.args = std::move(args);
    process_ = std::make_unique<rt::Subprocess>(spec, [this](const std::string& line, bool) {
      std::lock_guard<std::mutex> lock(mutex_);
      output_ += line + "\n";
    });
  }
  // Stops it (SIGTERM) and returns its output; its exit status must be 0.
  std::string Stop() {
    EXPECT_EQ(process_->Stop(10s), 0);
    std::lock_guard<std::mutex> lock(mutex_);
    return output_;
  }

 private:
  std::mutex mutex_;
  std::string output_;
  std::unique_ptr<rt::Subprocess> process_;
};

// The n after "key=" in a node's log, or -1.
long LogCount(const std::string& log, const std::string& key) {
  const std::size_t at = log.find(" " + key + "=");
  return at == std::string::npos ? -1 : std::stol(log.substr(at + key.size() + 2));
}

// This test's participant, with the health of every node.
class Peer {
 public:
  explicit Peer(const flowindi::config::NodeOptions& options)
      : options_(options),
        node_("faults_peer", options),
        health_(node_.Subscribe<msg::HealthPubSubType>(
            rt::topic::kHealth,
            [this](const msg::Health& h, const rt::SampleMeta&) { health_inbox_.Add(h); })) {}
  rt::Node& node() { return node_; }
  std::vector<std::string> NodeArgs() const {
    return {"--vehicle",   options_.vehicle(),
            "--domain",    std::to_string(options_.domain_id()),
            "--log-level", "info"};
  }
  // Waits until `name`'s health reports `faults` faults; returns the number last reported.
  std::uint64_t WaitForFaults(const std::string& name, std::uint64_t faults) {
    const auto reached = health_inbox_.WaitFor(
        [&](const msg::Health& h) { return NodeName(h) == name && h.faults() >= faults; }, 20s);
    if (reached) return reached->faults();
    std::uint64_t last = 0;
    for (const msg::Health& s : health_inbox_.All()) {
      if (NodeName(s) == name) last = s.faults();
    }
    return last;
  }

 private:
  flowindi::config::NodeOptions options_;
  rt::Node node_;
  Inbox<msg::Health> health_inbox_;
  std::unique_ptr<rt::Subscription<msg::HealthPubSubType>> health_;
};

// Publishes `send` and waits for the answer `answers` accepts; sends it again (the same sample)
// if none comes: the topics are best effort.
template <class T>
std::optional<T> Exchange(const std::function<void()>& send, Inbox<T>& inbox,
                          const std::function<bool(const T&)>& answers) {
  for (int attempt = 0; attempt < 10; ++attempt) {
    send();
    if (auto answer = inbox.WaitFor(answers, attempt == 0 ? 2000ms : 500ms)) return answer;
  }
  return std::nullopt;
}

TEST(BadValuesThroughTheNodes, TheEstimatorCountsRefusesAndAnswersInOrder) {
  // GIVEN the estimator as a process, and this test publishing flow/raw and reading flow/state
  const auto options = flowindi::testing::TestNodeOptions("bad_est");
  Peer peer(options);
  auto raw_pub = peer.node().Advertise<msg::FlowRawPubSubType>(rt::topic::kFlowRaw);
  Inbox<msg::FlowState> states;
  auto state_sub = peer.node().Subscribe<msg::FlowStatePubSubType>(
      rt::topic::kFlowState,
      [&](const msg::FlowState& s, const rt::SampleMeta&) { states.Add(s); });
  NodeProcess estimator("flowindi_estimator", peer.NodeArgs());
  ASSERT_TRUE(raw_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(state_sub->WaitForWriters(1, 20.0));

  const auto raw = [](int k, double theta_z) {
    msg::FlowRaw r;
    r.stamp_ns((k + 1) * kFrameNs);
    r.source_stamp_ns((k + 1) * kFrameNs);
    r.sequence_number(static_cast<std::uint64_t>(k));
    r.flow_radps({0.05, 0.0, theta_z});
    r.valid(1);
    return r;
  };
  const auto answer = [&](const msg::FlowRaw& r) {
    return Exchange<msg::FlowState>(
        [&] { raw_pub->Publish(r); }, states,
        [&](const msg::FlowState& s) { return s.source_stamp_ns() == r.source_stamp_ns(); });
  };
  // WHEN 30 good samples go in, then one flagged valid with a NaN divergence, one with
  // 10^6 rad/s, one stamped before the last (reordered), then good ones again
  for (int k = 0; k < 30; ++k) ASSERT_TRUE(answer(raw(k, -0.2))) << k;
  const auto nan_state = answer(raw(30, kNaN));
  const auto huge_state = answer(raw(31, 1e6));
  raw_pub->Publish(raw(20, -0.2));
  std::optional<msg::FlowState> after;
  for (int k = 32; k < 40; ++k) after = answer(raw(k, -0.2));

  // THEN the broken ones are answered with the filter's own bridged estimate, finite
  ASSERT_TRUE(nan_state && huge_state && after);
  for (const auto& s : {*nan_state, *huge_state}) {
    EXPECT_TRUE(std::isfinite(s.flow_radps()[2]) && std::isfinite(s.flow_rate_radps2()[2]));
    EXPECT_NEAR(s.flow_radps()[2], -0.2, 0.05);
  }
  // AND the filter goes on as before them
  EXPECT_EQ(after->valid(), 1);
  EXPECT_NEAR(after->flow_radps()[2], -0.2, 1e-3);
  // AND the reordered one got no answer: every flow/state came in the order of its frames
  std::int64_t last = 0;
  for (const msg::FlowState& s : states.All()) {
    EXPECT_GE(s.source_stamp_ns(), last);
    last = s.source_stamp_ns();
    EXPECT_TRUE(std::isfinite(s.flow_radps()[0]) && std::isfinite(s.flow_radps()[2]));
  }
  // AND all three are faults on its health, and in its counters
  EXPECT_EQ(peer.WaitForFaults("estimator", 3), 3u);
  const std::string log = estimator.Stop();
  EXPECT_EQ(LogCount(log, "refused"), 3) << log;
  EXPECT_EQ(LogCount(log, "out_of_order"), 1) << log;
}

TEST(BadValuesThroughTheNodes, TheVisionRefusesMalformedAndOutOfOrderFrames) {
  // GIVEN the vision as a process on the wall clock (frames measured as they come), and this
  // test as its camera and IMU
  const auto options = flowindi::testing::TestNodeOptions("bad_vis");
  Peer peer(options);
  auto image_pub = peer.node().Advertise<msg::ImagePubSubType>(rt::topic::kCameraBottomImage);
  auto imu_pub = peer.node().Advertise<msg::ImuPubSubType>(rt::topic::kImu);
  Inbox<msg::FlowRaw> flows;
  auto flow_sub = peer.node().Subscribe<msg::FlowRawPubSubType>(
      rt::topic::kFlowRaw, [&](const msg::FlowRaw& f, const rt::SampleMeta&) { flows.Add(f); });
  NodeProcess vision("flowindi_vision", peer.NodeArgs());
  ASSERT_TRUE(image_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(imu_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(flow_sub->WaitForWriters(1, 20.0));

  // A 240 x 240 checkerboard of 12 px squares, moving by a pixel a frame.
  auto image = std::make_unique<msg::Image>();
  const auto frame = [&](int k) -> msg::Image& {
    image->stamp_ns((k + 1) * kFrameNs);
    image->sequence_number(static_cast<std::uint64_t>(k));
    image->width(240);
    image->height(240);
    image->step(240);
    image->fx_px(307.0);
    image->fy_px(307.0);
    image->cx_px(119.5);
    image->cy_px(119.5);
    for (std::size_t y = 0; y < 240; ++y) {
      for (std::size_t x = 0; x < 240; ++x) {
        const bool light = ((x + static_cast<std::size_t>(k)) / 12 + y / 12) % 2 == 0;
        image->data()[y * 240 + x] = light ? 200 : 50;
      }
    }
    return *image;
  };
  const auto answer = [&](int k, const std::function<void(msg::Image&)>& spoil) {
    return Exchange<msg::FlowRaw>(
        [&] {
          msg::Image& m = frame(k);
          spoil(m);
          image_pub->Publish(m);
        },
        flows, [&](const msg::FlowRaw& f) { return f.source_stamp_ns() == (k + 1) * kFrameNs; });
  };
  const auto as_is = [](msg::Image&) {};
  // WHEN 10 good frames come, then one whose rows are shorter than its width, one with a NaN
  // focal length, one stamped before the last (reordered), an IMU sample with a NaN rate, and
  // good frames again
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(answer(k, as_is)) << k;
  const auto short_rows = answer(10, [](msg::Image& m) { m.step(100); });
  const auto nan_focal = answer(11, [](msg::Image& m) { m.fx_px(kNaN); });
  image_pub->Publish(frame(5));
  msg::Imu imu;
  imu.stamp_ns(12 * kFrameNs);
  imu.gyro_radps({kNaN, 0.0, 0.0});
  imu_pub->Publish(imu);
  std::optional<msg::FlowRaw> after;
  for (int k = 12; k < 16; ++k) after = answer(k, as_is);

  // THEN the malformed ones are answered invalid as bad images, with zero flow
  ASSERT_TRUE(short_rows && nan_focal && after);
  for (const msg::FlowRaw& f : {*short_rows, *nan_focal}) {
    EXPECT_EQ(f.valid(), 0);
    EXPECT_EQ(f.invalid_reason(), msg::FLOW_INVALID_BAD_IMAGE);
    EXPECT_EQ(f.flow_radps()[0], 0.0);
  }
  // AND the reordered frame got no answer: every flow/raw came in the order of its frames, and
  // every flow was finite
  std::int64_t last = 0;
  for (const msg::FlowRaw& f : flows.All()) {
    EXPECT_GE(f.source_stamp_ns(), last);
    last = f.source_stamp_ns();
    for (double v : f.flow_radps()) EXPECT_TRUE(std::isfinite(v));
  }
  // AND the frames after them were tracked on from frame 9 (not restarted by them): the first
  // good frame after them is no first frame
  const auto first_after = flows.WaitFor(
      [](const msg::FlowRaw& f) { return f.source_stamp_ns() == 13 * kFrameNs; }, 0ms);
  ASSERT_TRUE(first_after);
  EXPECT_NE(first_after->invalid_reason(), msg::FLOW_INVALID_FIRST_FRAME);
  // AND the four are faults on its health, and in its counters by kind (the IMU sample's
  // count waits for health: it has no answer)
  EXPECT_EQ(peer.WaitForFaults("vision", 4), 4u);
  const std::string log = vision.Stop();
  EXPECT_EQ(LogCount(log, "malformed_frames"), 2) << log;
  EXPECT_EQ(LogCount(log, "out_of_order_frames"), 1) << log;
  EXPECT_EQ(LogCount(log, "imu_rejected"), 1) << log;
}

TEST(BadValuesThroughTheNodes, TheControllerHoldsOnBadFlowAndIgnoresBadSetpointsAndStatus) {
  // GIVEN the controller as a process on simulation time, landing, and this test as the
  // simulator (clock, flow states, status) and the ground station (setpoints)
  const auto options = flowindi::testing::TestNodeOptions("bad_ctl");
  Peer peer(options);
  auto clock_pub = peer.node().Advertise<msg::ClockPubSubType>(rt::topic::kSimClock);
  auto flow_pub = peer.node().Advertise<msg::FlowStatePubSubType>(rt::topic::kFlowState);
  auto setpoint_pub = peer.node().Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint);
  auto status_pub = peer.node().Advertise<msg::VehicleStatusPubSubType>(rt::topic::kVehicleStatus);
  Inbox<msg::Command> commands;
  auto command_sub = peer.node().Subscribe<msg::CommandPubSubType>(
      rt::topic::kControlCommand,
      [&](const msg::Command& c, const rt::SampleMeta&) { commands.Add(c); });
  std::vector<std::string> args = peer.NodeArgs();
  args.insert(args.end(), {"--sim-time", "--config",
                           flowindi::testing::SourceDir() + "/deploy/config/controller.pbtxt"});
  NodeProcess controller("flowindi_controller", args);
  ASSERT_TRUE(flow_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(setpoint_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(status_pub->WaitForReaders(1, 20.0));
  ASSERT_TRUE(command_sub->WaitForWriters(1, 20.0));

  constexpr std::int64_t kPeriodNs = 10'000'000;
  const auto step = [&](int k, double theta_z) {
    const std::int64_t stamp = 1'000'000'000 + k * kPeriodNs;
    msg::Clock clock;
    clock.stamp_ns(stamp);
    clock.lockstep(1);
    clock.state(msg::CLOCK_STATE_RUNNING);
    clock_pub->Publish(clock);
    msg::FlowState f;
    f.stamp_ns(stamp);
    f.source_stamp_ns(stamp - 1'000'000);
    f.flow_radps({0.0, 0.0, theta_z});
    f.valid(1);
    return Exchange<msg::Command>([&] { flow_pub->Publish(f); }, commands,
                                  [&](const msg::Command& c) { return c.stamp_ns() == stamp; });
  };
  std::uint64_t setpoint_sequence = 0;
  const auto setpoint = [&](double theta_z, std::uint8_t request) {
    msg::Setpoint s;
    s.sequence_number(++setpoint_sequence);
    s.flow_radps({0.0, 0.0, theta_z});
    s.mode_request(request);
    setpoint_pub->Publish(s);
    ASSERT_TRUE(setpoint_pub->WaitForAcknowledgments(5.0));
  };
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(step(k, -0.1)) << k;  // idle, both ways matched
  setpoint(0.0, msg::MODE_REQUEST_ARM);
  setpoint(-0.1, msg::MODE_REQUEST_LAND);
  std::optional<msg::Command> last;
  for (int k = 5; k < 30; ++k) last = step(k, -0.1);
  ASSERT_TRUE(last);
  ASSERT_EQ(last->mode(), msg::CONTROLLER_MODE_LAND);

  // WHEN a flow state with a NaN divergence comes, then one of 10^6 rad/s
  const auto nan_command = step(30, kNaN);
  const auto huge_command = step(31, 1e6);
  // THEN each is answered with the last command, held, still landing
  ASSERT_TRUE(nan_command && huge_command);
  for (const msg::Command& c : {*nan_command, *huge_command}) {
    EXPECT_EQ(c.thrust_N(), last->thrust_N());
    EXPECT_EQ(c.pitch_rad(), last->pitch_rad());
    EXPECT_EQ(c.mode(), msg::CONTROLLER_MODE_LAND);
  }
  // WHEN a setpoint with a NaN theta_z* and a status with a NaN hover thrust come
  setpoint(kNaN, msg::MODE_REQUEST_NONE);
  msg::VehicleStatus status;
  status.stamp_ns(1'000'000'000 + 31 * kPeriodNs);
  status.hover_thrust_N(kNaN);
  status.link_ok(1);
  status_pub->Publish(status);
  ASSERT_TRUE(status_pub->WaitForAcknowledgments(5.0));
  // THEN the landing goes on: finite commands, still landing
  for (int k = 32; k < 40; ++k) {
    const auto c = step(k, -0.1);
    ASSERT_TRUE(c) << k;
    EXPECT_TRUE(std::isfinite(c->thrust_N()) && std::isfinite(c->pitch_rad()));
    EXPECT_EQ(c->mode(), msg::CONTROLLER_MODE_LAND) << k;
  }
  // AND the four are faults on its health, and in its counters
  EXPECT_EQ(peer.WaitForFaults("controller", 4), 4u);
  const std::string log = controller.Stop();
  EXPECT_EQ(LogCount(log, "nonfinite_inputs"), 1) << log;
  EXPECT_EQ(LogCount(log, "implausible_inputs"), 1) << log;
  EXPECT_EQ(LogCount(log, "rejected_setpoints"), 1) << log;
  EXPECT_EQ(LogCount(log, "rejected_statuses"), 1) << log;
}

}  // namespace
