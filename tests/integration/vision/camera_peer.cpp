// flowindi_test_camera: the camera and IMU side of the vision/estimator integration test, in
// its own process. It renders a landing with the simulator's renderer (descent at
// theta_z = -0.2 rad/s from 2.5 m while translating and rocking, a stretch of black frames in
// the middle), publishes imu at 500 Hz and camera/bottom/image at 90 fps, and in lockstep
// waits for the flow/state whose source stamp is the frame's before the next frame, like the
// simulator (DESIGN.md §7). It checks that exactly one flow/raw and one flow/state come back
// per frame, in order, with the frame's stamp, and measures them against the truth. Prints
// one JSON line; exit 0 if every frame was answered.
//
// With --sim-time it is the simulator's side of lockstep in full: sim/clock at each frame's
// stamp before its data, and an IMU sample on that stamp, so that nodes on simulation time
// measure every frame with the same samples however loaded the machine is. Without it the
// nodes run on the wall clock and the vision's real-time IMU wait applies.
//
// A writer may match a reader before the reader matches it, and what it writes then is lost: a
// warm-up stream of frames runs until flow/state answers, then a gap longer than the vision's
// max frame interval starts the measured sequence afresh.
//
// With --lockstep-start it starts as the simulator does instead: no warm-up, frame 0 on stamp 0
// with its IMU sample, published again every 0.5 s until flow/state answers it, the same pixels
// and the same sample each time; the IMU then comes at 450 Hz, 5 samples a frame, the last on
// the frame's stamp, as the simulator samples it. --lose-first-imu leaves the sample out of the
// first frame 0, as a vision whose IMU reader matched late loses it (or a starved one takes it
// after the frame); --flow-log writes each frame's flow/raw, to compare two runs frame by frame.
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <string>

#include "flowindi/config/tools.pb.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi/simulation/camera_renderer.h"
#include "flowindi/simulation/pose.h"
#include "flowindi_msgs/msg/ClockPubSubTypes.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "rendered_sequence.h"

namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
namespace sim = flowindi::simulation;
namespace vt = flowindi::vision::testing;

constexpr double kFps = 90.0;
constexpr double kImuHz = 500.0;
constexpr double kFrameZeroRepeat_s = 0.5;  // as the simulator repeats an unanswered frame 0
constexpr int kLockstepImuPerFrame = 5;     // --lockstep-start: 450 Hz, as the simulator's IMU

struct PeerOptions {
  double duration_s = 6.0;
  double timeout_s = 30.0;
  bool lockstep_start = false;
  bool lose_first_imu = false;
  std::string flow_log;
};

struct Replies {
  std::mutex mutex;
  std::condition_variable arrived;
  std::map<std::int64_t, msg::FlowRaw> raw;      // by source stamp
  std::map<std::int64_t, msg::FlowState> state;  // by source stamp
  std::uint64_t raw_duplicates = 0, state_duplicates = 0;
  std::uint64_t raw_out_of_order = 0, state_out_of_order = 0;
  std::int64_t last_raw = INT64_MIN, last_state = INT64_MIN;
};

vt::VehicleMotion Landing() {
  vt::VehicleMotion m;
  m.position_m = [](double t) {
    const double d = 2.5 * std::exp(-0.2 * t);
    return Eigen::Vector3d(0.3 * t, -0.5 * 2.5 * (1.0 - std::exp(-0.2 * t)) / 0.2, d);
  };
  m.attitude_rad = [](double t) {
    return Eigen::Vector3d(0.08 * std::sin(2.0 * M_PI * 0.7 * t),
                           0.06 * std::sin(2.0 * M_PI * 0.9 * t + 0.5), 0.0);
  };
  return m;
}

int Run(rt::Node& node, const PeerOptions& options) {
  const double timeout_s = options.timeout_s;
  Replies replies;
  auto image_pub = node.Advertise<msg::ImagePubSubType>(rt::topic::kCameraBottomImage);
  // As the simulator does: a writer history that holds a frame's burst of IMU samples.
  rt::QosOverrides imu_qos;
  imu_qos.history_depth = 64;
  auto imu_pub = node.Advertise<msg::ImuPubSubType>(rt::topic::kImu, imu_qos);
  const bool sim_time = node.options().use_sim_time();
  std::unique_ptr<rt::Publisher<msg::ClockPubSubType>> clock_pub;
  if (sim_time) clock_pub = node.Advertise<msg::ClockPubSubType>(rt::topic::kSimClock);
  auto raw_sub = node.Subscribe<msg::FlowRawPubSubType>(
      rt::topic::kFlowRaw, [&](const msg::FlowRaw& r, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(replies.mutex);
        if (!replies.raw.emplace(r.source_stamp_ns(), r).second) ++replies.raw_duplicates;
        if (r.source_stamp_ns() <= replies.last_raw) ++replies.raw_out_of_order;
        replies.last_raw = r.source_stamp_ns();
      });
  auto state_sub = node.Subscribe<msg::FlowStatePubSubType>(
      rt::topic::kFlowState, [&](const msg::FlowState& s, const rt::SampleMeta&) {
        {
          std::lock_guard<std::mutex> lock(replies.mutex);
          if (!replies.state.emplace(s.source_stamp_ns(), s).second) ++replies.state_duplicates;
          if (s.source_stamp_ns() <= replies.last_state) ++replies.state_out_of_order;
          replies.last_state = s.source_stamp_ns();
        }
        replies.arrived.notify_all();
      });
  if (!image_pub->WaitForReaders(1, timeout_s) || !imu_pub->WaitForReaders(1, timeout_s) ||
      !raw_sub->WaitForWriters(1, timeout_s) || !state_sub->WaitForWriters(1, timeout_s)) {
    std::cerr << "flowindi_test_camera: vision or estimator not found\n";
    return rt::kExitFailure;
  }

  const sim::Surface ground = sim::Surface::FlatGround(0.0);
  sim::CameraParams camera_params;
  camera_params.noise_stddev = 2.0;
  sim::CameraRenderer camera(camera_params, ground, vt::GroundTexture(), 3);
  sim::CameraParams dark_params = camera_params;
  dark_params.gain = 0.05;
  dark_params.offset = -20.0;
  sim::CameraRenderer dark_camera(dark_params, ground, vt::GroundTexture(), 4);
  const vt::VehicleMotion motion = Landing();
  std::mt19937_64 rng(11);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const auto& k = camera_params.intrinsics;

  std::int64_t frame_sequence = 0, imu_sequence = 0, clock_step = 0;
  std::int64_t next_imu_ns = 0, last_imu_ns = -1;
  // One IMU sample at stamp_ns; t0 moves the stamp onto the motion's clock.
  const auto make_imu = [&](std::int64_t stamp_ns, double t0) {
    const double ti = t0 + static_cast<double>(stamp_ns) * 1e-9;
    const Eigen::Vector3d rates = vt::BodyRates(motion, ti);
    const Eigen::Vector3d attitude = motion.attitude_rad(ti);
    msg::Imu imu;
    imu.stamp_ns(stamp_ns);
    imu.sequence_number(static_cast<std::uint64_t>(imu_sequence++));
    for (int i = 0; i < 3; ++i) {
      const auto j = static_cast<std::size_t>(i);
      imu.gyro_radps()[j] = rates(i) + 0.003 * gauss(rng);
      imu.attitude_rad()[j] = attitude(i) + 0.002 * gauss(rng);
    }
    imu.accel_mps2()[2] = 9.81;
    last_imu_ns = stamp_ns;
    return imu;
  };
  const auto publish_imu = [&](std::int64_t stamp_ns, double t0) {
    imu_pub->Publish(make_imu(stamp_ns, t0));
  };
  const auto publish_clock = [&](std::int64_t stamp_ns) {
    if (!clock_pub) return;
    msg::Clock clock;
    clock.stamp_ns(stamp_ns);
    clock.step(static_cast<std::uint64_t>(clock_step++));
    clock.real_time_factor(0.0);
    clock.lockstep(1);
    clock.state(msg::CLOCK_STATE_RUNNING);
    clock.reserved().fill(0);
    clock_pub->Publish(clock);
  };
  // The loaned image's header for the frame stamped stamp_ns, and a view of its pixels.
  const auto image_view = [&](msg::Image& image, std::int64_t stamp_ns) {
    image.stamp_ns(stamp_ns);
    image.sequence_number(static_cast<std::uint64_t>(frame_sequence++));
    image.fx_px(k.fx_px);
    image.fy_px(k.fy_px);
    image.cx_px(k.cx_px);
    image.cy_px(k.cy_px);
    image.exposure_s(0.0);
    image.width(static_cast<std::uint32_t>(k.width_px));
    image.height(static_cast<std::uint32_t>(k.height_px));
    image.step(static_cast<std::uint32_t>(k.width_px));
    image.reserved0(0);
    return cv::Mat(k.height_px, k.width_px, CV_8UC1, image.data().data(),
                   static_cast<std::size_t>(k.width_px));
  };
  const auto render = [&](double t_motion, bool dark, cv::Mat& view) {
    const Eigen::Vector3d p = motion.position_m(t_motion);
    const Eigen::Vector3d a = motion.attitude_rad(t_motion);
    (dark ? dark_camera : camera)
        .Render(sim::VehiclePose::FromEuler(p, a(0), a(1), a(2)), t_motion, view);
  };
  // Publishes the clock (on simulation time), the IMU up to t_ns, then the frame of time t
  // (motion time `t_motion`).
  const auto publish = [&](std::int64_t stamp_ns, double t_motion, bool dark) {
    publish_clock(stamp_ns);
    const double t0 = t_motion - static_cast<double>(stamp_ns) * 1e-9;  // motion clock offset
    if (options.lockstep_start) {
      // As the simulator samples it: evenly over the frame interval, the last on the frame's
      // stamp, so that the sample a frame waits for is that one and no earlier.
      const std::int64_t from = last_imu_ns;
      for (int i = 1; i <= kLockstepImuPerFrame; ++i) {
        publish_imu(from + (stamp_ns - from) * i / kLockstepImuPerFrame, t0);
      }
    } else {
      for (; next_imu_ns <= stamp_ns; next_imu_ns += static_cast<std::int64_t>(1e9 / kImuHz)) {
        publish_imu(next_imu_ns, t0);
      }
      // The simulator also samples its IMU on the frame's stamp.
      if (sim_time && last_imu_ns < stamp_ns) publish_imu(stamp_ns, t0);
    }
    image_pub->PublishLoaned([&](msg::Image& image) {
      cv::Mat view = image_view(image, stamp_ns);
      render(t_motion, dark, view);
    });
  };
  const auto wait_state = [&](std::int64_t stamp_ns, double wait_s) {
    std::unique_lock<std::mutex> lock(replies.mutex);
    return replies.arrived.wait_for(lock, std::chrono::duration<double>(wait_s),
                                    [&] { return replies.state.count(stamp_ns) > 0; });
  };

  const int frames = static_cast<int>(options.duration_s * kFps) + 1;
  const int dark_from = frames / 2, dark_to = frames / 2 + 10;
  std::vector<std::int64_t> stamps;
  std::vector<double> times;
  std::uint64_t missing = 0;
  int frame_zero_repeats = 0;
  std::int64_t start_ns = 0;
  int first_frame = 0;
  const auto start_end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  if (options.lockstep_start) {
    // Frame 0 as the simulator starts: the same pixels and IMU sample until it is answered.
    cv::Mat frame_zero(k.height_px, k.width_px, CV_8UC1);
    render(0.0, false, frame_zero);
    const msg::Imu frame_zero_imu = make_imu(0, 0.0);
    bool answered = false;
    for (int attempt = 0;
         !answered && !rt::ShutdownRequested() && std::chrono::steady_clock::now() < start_end;
         ++attempt) {
      publish_clock(0);
      if (!(options.lose_first_imu && attempt == 0)) imu_pub->Publish(frame_zero_imu);
      frame_sequence = 0;
      image_pub->PublishLoaned([&](msg::Image& image) {
        cv::Mat view = image_view(image, 0);
        frame_zero.copyTo(view);
      });
      answered = wait_state(0, kFrameZeroRepeat_s);
      if (!answered) ++frame_zero_repeats;
    }
    if (!answered) {
      std::cerr << "flowindi_test_camera: frame 0 not answered\n";
      return rt::kExitFailure;
    }
    stamps.push_back(0);
    times.push_back(0.0);
    first_frame = 1;
  } else {
    // Warm-up: frames every 1/90 s until the chain answers.
    std::int64_t stamp_ns = 1'000'000'000;
    bool answered = false;
    for (int w = 0; !answered && std::chrono::steady_clock::now() < start_end; ++w) {
      stamp_ns += static_cast<std::int64_t>(1e9 / kFps);
      publish(stamp_ns, 0.0, false);
      answered = wait_state(stamp_ns, 0.1);
    }
    if (!answered) {
      std::cerr << "flowindi_test_camera: no flow/state during warm-up\n";
      return rt::kExitFailure;
    }
    // The measured sequence, after a gap that restarts the vision's tracking.
    start_ns = stamp_ns + 1'000'000'000;
  }

  const auto wall_start = std::chrono::steady_clock::now();
  for (int f = first_frame; f < frames && !rt::ShutdownRequested(); ++f) {
    const double t = f / kFps;
    const std::int64_t stamp = start_ns + static_cast<std::int64_t>(std::llround(t * 1e9));
    stamps.push_back(stamp);
    times.push_back(t);
    publish(stamp, t, f >= dark_from && f < dark_to);
    if (!wait_state(stamp, 2.0)) ++missing;
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  // flow/raw and flow/state travel apart: let late (or duplicate) replies arrive, then count.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::lock_guard<std::mutex> lock(replies.mutex);
  std::uint64_t raw_answered = 0, state_answered = 0;
  double divergence2 = 0.0, lateral2 = 0.0, max_processing_s = 0.0;
  int compared = 0, raw_valid = 0, state_valid = 0, dark_invalid = 0;
  int reasons[16] = {};
  for (std::size_t f = 0; f < stamps.size(); ++f) {
    const bool dark = static_cast<int>(f) >= dark_from && static_cast<int>(f) < dark_to;
    const auto raw = replies.raw.find(stamps[f]);
    if (raw != replies.raw.end()) {
      ++raw_answered;
      raw_valid += raw->second.valid();
      ++reasons[raw->second.invalid_reason() & 15];
      max_processing_s = std::max(max_processing_s, raw->second.processing_time_s());
      dark_invalid += dark && raw->second.valid() == 0 &&
                      raw->second.invalid_reason() == msg::FLOW_INVALID_BAD_IMAGE;
    }
    const auto state = replies.state.find(stamps[f]);
    if (state == replies.state.end()) continue;
    ++state_answered;
    const msg::FlowState& s = state->second;
    state_valid += s.valid();
    // Against the truth, once the filter has settled after the start and the dark stretch.
    const bool settled =
        times[f] > 0.5 && (static_cast<int>(f) < dark_from || static_cast<int>(f) > dark_to + 45);
    if (s.valid() != 0 && settled) {
      const Eigen::Vector3d truth = vt::TrueFlow(ground, motion, times[f]);
      divergence2 += std::pow(s.flow_radps()[2] - truth(2), 2);
      lateral2 +=
          std::pow(s.flow_radps()[0] - truth(0), 2) + std::pow(s.flow_radps()[1] - truth(1), 2);
      ++compared;
    }
  }
  if (!options.flow_log.empty()) {
    // One line per frame, in frame order: what the vision measured, to the last bit.
    std::ofstream log(options.flow_log);
    log << "stamp_ns,flow_x_radps,flow_y_radps,flow_z_radps,derotation_x_radps,"
           "derotation_y_radps,corners_tracked,valid,invalid_reason\n";
    char line[256];
    for (const std::int64_t stamp : stamps) {
      const auto raw = replies.raw.find(stamp);
      if (raw == replies.raw.end()) {
        log << stamp << ",missing\n";
        continue;
      }
      const msg::FlowRaw& r = raw->second;
      std::snprintf(line, sizeof(line), "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%u,%u,%u\n",
                    static_cast<long long>(stamp), r.flow_radps()[0], r.flow_radps()[1],
                    r.flow_radps()[2], r.derotation_radps()[0], r.derotation_radps()[1],
                    static_cast<unsigned>(r.corners_tracked()), static_cast<unsigned>(r.valid()),
                    static_cast<unsigned>(r.invalid_reason()));
      log << line;
    }
    if (!log) {
      std::cerr << "flowindi_test_camera: cannot write " << options.flow_log << "\n";
      return rt::kExitFailure;
    }
  }
  std::printf(
      "{\"frames\":%d,\"frame_zero_repeats\":%d,\"flow_raw\":%llu,\"flow_state\":%llu,"
      "\"missing\":%llu,"
      "\"raw_duplicates\":%llu,\"state_duplicates\":%llu,\"raw_out_of_order\":%llu,"
      "\"state_out_of_order\":%llu,\"raw_valid\":%d,\"state_valid\":%d,"
      "\"dark_frames\":%d,\"dark_invalid\":%d,\"compared\":%d,"
      "\"divergence_rms\":%.5f,\"lateral_rms\":%.5f,\"max_processing_ms\":%.3f,"
      "\"frames_per_s\":%.1f,\"no_rotation\":%d,\"reasons\":[%d,%d,%d,%d,%d,%d,%d,%d,%d,%d]}\n",
      frames, frame_zero_repeats, static_cast<unsigned long long>(raw_answered),
      static_cast<unsigned long long>(state_answered), static_cast<unsigned long long>(missing),
      static_cast<unsigned long long>(replies.raw_duplicates),
      static_cast<unsigned long long>(replies.state_duplicates),
      static_cast<unsigned long long>(replies.raw_out_of_order),
      static_cast<unsigned long long>(replies.state_out_of_order), raw_valid, state_valid,
      dark_to - dark_from, dark_invalid, compared,
      compared > 0 ? std::sqrt(divergence2 / compared) : -1.0,
      compared > 0 ? std::sqrt(lateral2 / (2.0 * compared)) : -1.0, 1e3 * max_processing_s,
      frames / wall_s, reasons[msg::FLOW_INVALID_NO_ROTATION], reasons[0], reasons[1], reasons[2],
      reasons[3], reasons[4], reasons[5], reasons[6], reasons[7], reasons[8], reasons[9]);
  std::fflush(stdout);
  return missing == 0 && raw_answered == static_cast<std::uint64_t>(frames) ? rt::kExitOk
                                                                            : rt::kExitFailure;
}

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::NodeApp app("flowindi_test_camera",
                  "Camera and IMU side of the vision/estimator integration test: renders a "
                  "landing, publishes camera/bottom/image and imu in lockstep with flow/state, "
                  "checks one flow/raw and one flow/state per frame and prints a JSON summary.");
  PeerOptions options;
  app.cli()
      .add_option("--duration", options.duration_s, "Seconds of flight to render")
      ->check(CLI::Range(0.1, 120.0));
  app.cli()
      .add_option("--timeout", options.timeout_s, "Seconds to wait for vision and estimator")
      ->check(CLI::Range(1.0, 600.0));
  app.cli().add_flag("--lockstep-start", options.lockstep_start,
                     "With --sim-time: start as the simulator does, frame 0 on stamp 0 with its "
                     "IMU sample, again every 0.5 s until answered (no warm-up)");
  app.cli().add_flag("--lose-first-imu", options.lose_first_imu,
                     "With --lockstep-start: the first frame 0 goes out without its IMU sample, "
                     "as a vision whose IMU reader matched late loses it");
  app.cli().add_option("--flow-log", options.flow_log,
                       "Write each frame's flow/raw to this CSV file, in frame order");
  return app.Run(argc, argv, [&] {
    const auto cfg = rt::LoadNodeConfig<flowindi::config::HealthMonitorConfig>(app, "camera");
    if (options.lose_first_imu && !options.lockstep_start) {
      std::cerr << "flowindi_test_camera: --lose-first-imu needs --lockstep-start\n";
      return rt::kExitUsage;
    }
    if (options.lockstep_start && !cfg.node.use_sim_time()) {
      std::cerr << "flowindi_test_camera: --lockstep-start needs --sim-time\n";
      return rt::kExitUsage;
    }
    rt::Node node("test_camera", cfg.node);
    return Run(node, options);
  });
}
