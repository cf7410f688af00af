// flowindi_hal: the real vehicle's hardware interface node. Publishes the bottom camera, the IMU
// and the vehicle status, and turns control/command into the autopilot's setpoints, with the
// shared failsafe in between (hal/core/command_arbiter.h has the command semantics).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <thread>

#include "flowindi/config/hal.pb.h"
#include "flowindi/hal/command_arbiter.h"
#include "flowindi/hal/interfaces.h"
#include "flowindi/hal/paparazzi_link.h"
#include "flowindi/hal/px4_link.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/VehicleStatusPubSubTypes.h"
#include "hal_config.h"

namespace {

namespace rt = flowindi::runtime;
namespace hal = flowindi::hal;
namespace msg = flowindi_msgs::msg;

constexpr std::uint8_t kModeRequestAbort = 6;  // Setpoint.idl MODE_REQUEST_ABORT
constexpr std::uint8_t kModeRequestReset = 7;  // MODE_REQUEST_RESET

double Seconds(std::int64_t ns) {
  return static_cast<double>(ns) * 1e-9;
}

const char* ActionName(hal::ActionKind kind) {
  switch (kind) {
    case hal::ActionKind::kRelease: return "release";
    case hal::ActionKind::kAttitudeThrust: return "attitude_thrust";
    case hal::ActionKind::kMotorsOff: return "motors_off";
  }
  return "unknown";
}

class HalNode {
 public:
  HalNode(const rt::NodeConfig<flowindi::config::HalConfig>& cfg)
      : config_(cfg.config),
        node_("hal", cfg.node),
        arbiter_(hal::ArbiterParamsFrom(cfg.config)),
        camera_(hal::MakeCamera(cfg.config.camera())) {
    if (config_.autopilot().type() == "px4") {
      auto px4 = std::make_unique<hal::Px4Link>(&node_.participant(), hal::Px4OptionsFrom(config_));
      imu_source_ = px4.get();
      link_ = std::move(px4);
    } else {
      auto pprz = std::make_unique<hal::PaparazziLink>(hal::PaparazziOptionsFrom(config_));
      imu_source_ = pprz.get();
      link_ = std::move(pprz);
    }
    image_pub_ = node_.Advertise<msg::ImagePubSubType>(rt::topic::kCameraBottomImage);
    imu_pub_ = node_.Advertise<msg::ImuPubSubType>(rt::topic::kImu);
    status_pub_ = node_.Advertise<msg::VehicleStatusPubSubType>(rt::topic::kVehicleStatus);
    rt::QosOverrides command_qos;
    command_qos.deadline_s = config_.command_deadline_s();
    command_sub_ = node_.Subscribe<msg::CommandPubSubType>(
        rt::topic::kControlCommand,
        [this](const msg::Command& c, const rt::SampleMeta&) { OnCommand(c); }, command_qos);
    command_sub_->OnDeadlineMissed([this](std::int32_t) {
      std::lock_guard<std::mutex> lock(mutex_);
      arbiter_.OnDeadlineMissed(Seconds(hal::MonotonicNowNs()));
    });
    setpoint_sub_ = node_.Subscribe<msg::SetpointPubSubType>(
        rt::topic::kControlSetpoint,
        [this](const msg::Setpoint& s, const rt::SampleMeta&) { OnSetpoint(s); });
    node_.log().Info("hal_started", {{"autopilot", link_->Describe()},
                                     {"camera", camera_ ? camera_->Describe() : "none"}});
  }

  ~HalNode() {
    stop_.store(true);
    // A replayed frame may be due seconds from now: the camera thread must not wait for it.
    if (camera_) camera_->Interrupt();
    if (camera_thread_.joinable()) camera_thread_.join();
  }

  int Run() {
    if (camera_) camera_thread_ = std::thread([this] { CameraLoop(); });
    node_.SetHealth(rt::HealthState::kOk, "running");
    const auto period = std::chrono::duration<double>(1.0 / config_.control_rate_hz());
    const auto period_ns = static_cast<std::int64_t>(1e9 / config_.control_rate_hz());
    const std::int64_t status_period_ns = static_cast<std::int64_t>(1e9 / config_.status_rate_hz());
    std::int64_t next_status_ns = 0;
    auto next = std::chrono::steady_clock::now();
    while (!rt::ShutdownRequested()) {
      const std::int64_t now_ns = hal::MonotonicNowNs();
      link_->Poll(now_ns);
      CountRejectedTelemetry();
      ForwardImu();
      bool changed = false;
      {
        // Commands are forwarded as they arrive; the loop sends only when none came for a
        // period (failsafe, heartbeats, the last command held until the timeout).
        std::lock_guard<std::mutex> lock(mutex_);
        if (now_ns - last_tick_ns_ >= period_ns / 2) changed = Tick(now_ns);
      }
      if (changed || now_ns >= next_status_ns) {
        PublishStatus(now_ns);
        next_status_ns = now_ns + status_period_ns;
      }
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      rt::WaitForShutdown(next - std::chrono::steady_clock::now());
    }
    node_.SetHealth(rt::HealthState::kStopping, "shutting down");
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const hal::Action a =
          arbiter_.Step(Seconds(hal::MonotonicNowNs()), link_->State(hal::MonotonicNowNs()));
      // Leaving while the controller (or the failsafe) flies: the autopilot takes over.
      if (a.kind != hal::ActionKind::kRelease) link_->Release(hal::MonotonicNowNs());
    }
    return rt::kExitOk;
  }

 private:
  void OnCommand(const msg::Command& c) {
    const std::int64_t now_ns = hal::MonotonicNowNs();
    hal::IncomingCommand in;
    in.t_s = Seconds(now_ns);
    in.pitch_rad = c.pitch_rad();
    in.roll_rad = c.roll_rad();
    in.thrust_N = c.thrust_N();
    in.mode = c.mode();
    in.armed = c.armed() != 0;
    in.failsafe = c.failsafe() != 0;
    std::lock_guard<std::mutex> lock(mutex_);
    const std::uint64_t rejected = arbiter_.counters().rejected_nonfinite;
    arbiter_.OnCommand(in);
    if (arbiter_.counters().rejected_nonfinite != rejected) node_.CountFault();
    // Forward at once: the loop only covers what arrives without a command (failsafe, timeouts).
    Tick(now_ns);
  }

  void OnSetpoint(const msg::Setpoint& s) {
    const std::int64_t now_ns = hal::MonotonicNowNs();
    std::lock_guard<std::mutex> lock(mutex_);
    if (s.mode_request() == kModeRequestAbort) {
      arbiter_.Trigger(hal::FailsafeReason::kOperator, Seconds(now_ns));
    } else if (s.mode_request() == kModeRequestReset && arbiter_.failsafe_active()) {
      // The explicit hand-back: only with a fresh, healthy command flowing (the arbiter checks).
      const bool ok = arbiter_.HandBack(Seconds(now_ns));
      node_.log().Info(ok ? "failsafe_handed_back" : "failsafe_hand_back_refused",
                       {{"reason", ok ? "reset requested" : "no fresh healthy control/command"},
                        {"command_age_s", arbiter_.CommandAge(Seconds(now_ns))}});
    }
  }

  // Decides and sends; true if the kind of action or the failsafe state changed. Holds mutex_.
  bool Tick(std::int64_t now_ns) {
    const hal::AutopilotState state = link_->State(now_ns);
    if (config_.autopilot().failsafe_on_link_loss() && link_was_ok_ && !state.link_ok &&
        last_action_.kind == hal::ActionKind::kAttitudeThrust) {
      arbiter_.Trigger(hal::FailsafeReason::kLink, Seconds(now_ns));
    }
    link_was_ok_ = state.link_ok;
    last_tick_ns_ = now_ns;
    const hal::Action a = arbiter_.Step(Seconds(now_ns), state);
    switch (a.kind) {
      case hal::ActionKind::kRelease: link_->Release(now_ns); break;
      case hal::ActionKind::kAttitudeThrust: link_->SendAttitudeThrust(a.setpoint, now_ns); break;
      case hal::ActionKind::kMotorsOff: link_->SendMotorsOff(now_ns); break;
    }
    const bool changed = a.kind != last_action_.kind || a.failsafe != last_action_.failsafe;
    if (changed) {
      if (a.failsafe && !last_action_.failsafe) {
        node_.log().Warn("failsafe_engaged",
                         {{"reason", hal::FailsafeReasonName(a.reason)},
                          {"command_age_s", arbiter_.CommandAge(Seconds(now_ns))}});
      }
      node_.log().Info("autopilot_action",
                       {{"action", ActionName(a.kind)}, {"failsafe", a.failsafe}});
    }
    last_action_ = a;
    return changed;
  }

  // Telemetry the link decoded but refused (NaN, out of range, out of order) is a fault on
  // health; the link never used it.
  void CountRejectedTelemetry() {
    const std::uint64_t rejected = link_->counters().rejected;
    if (rejected > link_rejected_) node_.CountFault(rejected - link_rejected_);
    link_rejected_ = rejected;
  }

  void ForwardImu() {
    std::array<hal::ImuSample, 32> samples;
    const std::size_t n = imu_source_->TakeImu(samples);
    for (std::size_t i = 0; i < n; ++i) {
      msg::Imu m;
      m.stamp_ns(samples[i].stamp_ns);
      m.sequence_number(imu_sequence_++);
      for (std::size_t k = 0; k < 3; ++k) {
        m.gyro_radps()[k] = samples[i].gyro_radps[k];
        m.accel_mps2()[k] = samples[i].accel_mps2[k];
        m.attitude_rad()[k] = samples[i].attitude_rad[k];
      }
      imu_pub_->Publish(m);
    }
  }

  void PublishStatus(std::int64_t now_ns) {
    const hal::AutopilotState state = link_->State(now_ns);
    msg::VehicleStatus s;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      s.failsafe(arbiter_.failsafe_active() ? 1 : 0);
      s.failsafe_reason(static_cast<std::uint8_t>(arbiter_.failsafe_reason()));
      const double age = arbiter_.CommandAge(Seconds(now_ns));
      s.command_age_s(std::isfinite(age) ? age : -1.0);
      s.armed(last_action_.kind == hal::ActionKind::kAttitudeThrust || state.armed ? 1 : 0);
    }
    s.stamp_ns(now_ns);
    s.sequence_number(status_sequence_++);
    s.battery_V(state.battery_V);
    s.battery_fraction(state.battery_fraction);
    s.impact_speed_mps(0.0);
    s.sonar_height_m(-1.0);
    s.absolute_height_m(std::isfinite(state.height_m) ? state.height_m : 0.0);
    s.hover_thrust_N(arbiter_.params().thrust.hover_thrust_N);
    // Neither PPRZLINK's nor the PX4 link's messages here carry the motors' thrust: unknown, and
    // the controller falls back to its model of the motor lag.
    s.thrust_N(-1.0);
    s.landed(state.landed ? 1 : 0);
    s.link_ok(state.link_ok ? 1 : 0);
    s.crashed(0);
    s.source(link_->status_source());
    status_pub_->Publish(s);
    const bool healthy = state.link_ok && camera_ok_.load();
    if (healthy != reported_healthy_) {
      node_.SetHealth(
          healthy ? rt::HealthState::kOk : rt::HealthState::kDegraded,
          healthy ? "running" : (!state.link_ok ? "autopilot link down" : "camera not delivering"));
      reported_healthy_ = healthy;
    }
  }

  void CameraLoop() {
    cv::Mat gray;
    hal::FrameInfo info;
    const hal::CameraIntrinsics k = camera_->intrinsics();
    const std::string frame_id = config_.camera().frame_id();
    while (!stop_.load() && !rt::ShutdownRequested()) {
      const hal::ReadStatus status = camera_->Read(&gray, &info);
      if (status == hal::ReadStatus::kInterrupted) return;
      if (status == hal::ReadStatus::kEndOfStream) {
        node_.log().Info("camera_end_of_stream", {{"frames", static_cast<std::int64_t>(frames_)}});
        camera_ok_.store(false);
        return;
      }
      if (status == hal::ReadStatus::kError) {
        node_.log().Error("camera_error", {{"detail", camera_->error()}});
        node_.CountFault();
        camera_ok_.store(false);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      if (gray.cols > 640 || gray.rows > 480 || !gray.isContinuous()) {
        node_.log().Error("camera_frame_too_large", {{"width", gray.cols}, {"height", gray.rows}});
        node_.CountFault();
        continue;
      }
      camera_ok_.store(true);
      image_pub_->PublishLoaned([&](msg::Image& m) {
        m.stamp_ns(info.capture_stamp_ns);  // capture time, never publish time
        m.sequence_number(info.sequence);
        m.fx_px(k.fx_px);
        m.fy_px(k.fy_px);
        m.cx_px(k.cx_px);
        m.cy_px(k.cy_px);
        m.exposure_s(info.exposure_s);
        m.width(static_cast<std::uint32_t>(gray.cols));
        m.height(static_cast<std::uint32_t>(gray.rows));
        m.step(static_cast<std::uint32_t>(gray.cols));
        m.reserved0(0);
        m.frame_id().fill('\0');
        std::memcpy(m.frame_id().data(), frame_id.data(),
                    std::min<std::size_t>(frame_id.size(), 15));
        std::memcpy(m.data().data(), gray.data, gray.total());
      });
      ++frames_;
    }
  }

  flowindi::config::HalConfig config_;
  rt::Node node_;
  std::mutex mutex_;  // arbiter_, link_ sends, last_action_
  hal::CommandArbiter arbiter_;
  std::unique_ptr<hal::CameraSource> camera_;
  std::unique_ptr<hal::AutopilotLink> link_;
  hal::ImuSource* imu_source_ = nullptr;
  std::unique_ptr<rt::Publisher<msg::ImagePubSubType>> image_pub_;
  std::unique_ptr<rt::Publisher<msg::ImuPubSubType>> imu_pub_;
  std::unique_ptr<rt::Publisher<msg::VehicleStatusPubSubType>> status_pub_;
  std::unique_ptr<rt::Subscription<msg::CommandPubSubType>> command_sub_;
  std::unique_ptr<rt::Subscription<msg::SetpointPubSubType>> setpoint_sub_;
  hal::Action last_action_;
  bool link_was_ok_ = false;
  std::int64_t last_tick_ns_ = 0;
  bool reported_healthy_ = true;
  std::atomic<bool> camera_ok_{true};
  std::atomic<bool> stop_{false};
  std::uint64_t imu_sequence_ = 0;
  std::uint64_t link_rejected_ = 0;
  std::uint64_t status_sequence_ = 0;
  std::uint64_t frames_ = 0;
  std::thread camera_thread_;
};

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::NodeApp app("flowindi_hal",
                  "The real vehicle's hardware interface: publishes camera/bottom/image (capture "
                  "stamped), imu and vehicle/status, and turns control/command into attitude + "
                  "thrust setpoints for Paparazzi (PPRZLINK v2 over UDP, Bebop 2) or PX4 "
                  "(uXRCE-DDS offboard). If commands stop while the controller flies, or it "
                  "reports failsafe, the hal levels the vehicle and descends at a bounded rate; "
                  "a control/setpoint with MODE_REQUEST_RESET hands control back. Without "
                  "--config: Bebop 2 defaults (/dev/video0, Paparazzi on 127.0.0.1:4243).");
  return app.Run(argc, argv, [&] {
    auto cfg = rt::LoadNodeConfig<flowindi::config::HalConfig>(app, "hal");
    try {
      hal::ValidateHalConfig(cfg.config);
    } catch (const std::invalid_argument& error) {
      throw rt::LocateValidationError(cfg.config, cfg.locations, "hal", error);
    }
    HalNode node(cfg);
    return node.Run();
  });
}
