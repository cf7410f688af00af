// The vision component (flowindi_vision alone, or in a container): subscribes camera/bottom/image and imu, publishes flow/raw: the optical flow
// theta = [theta_x, theta_y, theta_z] of each frame pair with its quality figures, exactly one
// flow/raw per camera frame (the first and the invalid ones included, flagged), stamped with
// the frame's stamp (DESIGN.md §7 lockstep).
//
// A frame is processed inside its subscription callback, on the loaned sample (valid only
// there), when the IMU already covers its stamp; the pipeline copies the pixels into its
// pyramid. The IMU arrives on another DDS reader: samples go into a locked history. A frame
// whose IMU has not come yet is copied and measured by the IMU callback that brings it, or, at
// derotation.imu_wait_s, by a deadline thread with what there is. No DDS callback ever waits:
// the awaited sample may be queued behind the frame on the same receive thread.
#include <sched.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "flowindi/config/vision.pb.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi/vision/imu_history.h"
#include "flowindi/vision/vision_pipeline.h"
#include "flowindi_msgs/msg/DebugImagePubSubTypes.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "vision_component.h"
#include "vision_config.h"

namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
namespace vision = flowindi::vision;
using flowindi::estimator::FlowStatus;

static_assert(static_cast<std::uint8_t>(FlowStatus::kValid) == msg::FLOW_INVALID_NONE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kFirstFrame) == msg::FLOW_INVALID_FIRST_FRAME);
static_assert(static_cast<std::uint8_t>(FlowStatus::kLowTexture) == msg::FLOW_INVALID_LOW_TEXTURE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kTrackingLost) ==
              msg::FLOW_INVALID_TRACKING_LOST);
static_assert(static_cast<std::uint8_t>(FlowStatus::kBadTiming) == msg::FLOW_INVALID_BAD_TIMING);
static_assert(static_cast<std::uint8_t>(FlowStatus::kBadImage) == msg::FLOW_INVALID_BAD_IMAGE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kDivergence) == msg::FLOW_INVALID_DIVERGENCE);
static_assert(static_cast<std::uint8_t>(FlowStatus::kNoRotation) == msg::FLOW_INVALID_NO_ROTATION);
static_assert(vision::VisionParams::kMaxWidth == static_cast<int>(msg::IMAGE_MAX_WIDTH));
static_assert(vision::VisionParams::kMaxHeight == static_cast<int>(msg::IMAGE_MAX_HEIGHT));

struct Stats {
  std::uint64_t frames = 0;
  std::uint64_t valid = 0;
  std::uint64_t by_status[flowindi::estimator::kFlowStatusCount] = {};
  std::uint64_t derotated = 0;
  std::uint64_t imu_missing = 0;  // derotation wanted but the IMU did not cover the interval
  std::uint64_t repeats = 0;      // the frame measured last, answered again
  std::uint64_t imu_late = 0;     // measured at the IMU deadline, before its sample came
  // Faults on health: frames refused (a header that does not fit the buffer, implausible
  // intrinsics; answered with an invalid flow/raw), frames stamped before one measured or
  // waiting (not answered: a flow/raw of an older frame would reach the estimator out of
  // order), IMU samples dropped (not finite, out of range, repeated or reordered).
  std::uint64_t malformed_frames = 0;
  std::uint64_t out_of_order_frames = 0;
  std::uint64_t imu_rejected = 0;
  double processing_s_sum = 0.0;
  double processing_s_max = 0.0;
  FlowStatus last_status = FlowStatus::kFirstFrame;
};

// On simulation time a frame waits this long for its IMU sample at most [s]: a frame measured
// before its sample came is derotated otherwise than on another run (counted: imu_late). Well
// inside the simulator's lockstep timeout (10 s), for an IMU that stopped publishing.
constexpr double kSimTimeImuWaitS = 1.0;

vision::GrayImageView ViewOf(const msg::Image& image) {
  return vision::ViewOfFrame(image.data().data(), image.data().size(), image.width(),
                             image.height(), image.step(), msg::IMAGE_MAX_WIDTH,
                             msg::IMAGE_MAX_HEIGHT);
}

void Fill(const vision::FlowFrameResult& r, std::int64_t stamp_ns, std::uint64_t sequence,
          double processing_s, msg::FlowRaw* out) {
  out->stamp_ns(stamp_ns);
  out->source_stamp_ns(stamp_ns);
  out->sequence_number(sequence);
  for (int i = 0; i < 3; ++i) out->flow_radps()[static_cast<std::size_t>(i)] = r.flow_radps(i);
  out->derotation_radps()[0] = r.derotation_radps(0);
  out->derotation_radps()[1] = r.derotation_radps(1);
  out->dt_s(r.dt_s);
  out->spread_px(r.spread_px);
  out->processing_time_s(processing_s);
  out->corners_found(r.corners_found);
  out->corners_tracked(r.corners_tracked);
  out->inliers(r.inliers);
  out->divergence_pairs(r.divergence_pairs);
  out->valid(r.valid ? 1 : 0);
  out->invalid_reason(static_cast<std::uint8_t>(r.status));
}

// The debug image of one frame (vision_config.h): the frame in colour, at half scale if its
// rgb8 copy does not fit; each corner the next frame tracks from, green if the flow is valid,
// red otherwise; at each, the image motion over 0.5 s the measured theta predicts there for a
// level camera (flow_geometry.h: dx/dt = theta_y - x theta_z, dy/dt = theta_x - y theta_z).
void DrawDebugImage(const vision::GrayImageView& view, const vision::CameraIntrinsics& k,
                    const vision::FlowFrameResult& r, const std::vector<cv::Point2f>& corners,
                    std::int64_t stamp_ns, std::uint64_t sequence, msg::DebugImage* out) {
  constexpr double kArrowS = 0.5;
  const cv::Mat gray(view.height, view.width, CV_8UC1, const_cast<std::uint8_t*>(view.data),
                     static_cast<std::size_t>(view.step));
  const bool half =
      static_cast<std::uint64_t>(view.width) * static_cast<std::uint64_t>(view.height) * 3 >
      msg::DEBUG_IMAGE_MAX_BYTES;
  const float scale = half ? 0.5f : 1.0f;
  const int width = half ? view.width / 2 : view.width;
  const int height = half ? view.height / 2 : view.height;
  cv::Mat rgb(height, width, CV_8UC3, out->data().data(), static_cast<std::size_t>(3 * width));
  if (half) {
    cv::Mat small;
    cv::resize(gray, small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    cv::cvtColor(small, rgb, cv::COLOR_GRAY2RGB);
  } else {
    cv::cvtColor(gray, rgb, cv::COLOR_GRAY2RGB);
  }
  const cv::Scalar corner_colour = r.valid ? cv::Scalar(0, 220, 0) : cv::Scalar(230, 0, 0);
  for (const cv::Point2f& p : corners) {
    const cv::Point2f at = p * scale;
    cv::circle(rgb, at, 2, corner_colour, 1, cv::LINE_AA);
    if (!r.valid || k.fx_px <= 0.0 || k.fy_px <= 0.0) continue;
    const double x = (static_cast<double>(p.x) - k.cx_px) / k.fx_px;
    const double y = (static_cast<double>(p.y) - k.cy_px) / k.fy_px;
    const cv::Point2f motion(
        static_cast<float>(k.fx_px * (r.flow_radps(1) - x * r.flow_radps(2)) * kArrowS),
        static_cast<float>(k.fy_px * (r.flow_radps(0) - y * r.flow_radps(2)) * kArrowS));
    cv::arrowedLine(rgb, at, at + motion * scale, cv::Scalar(255, 220, 0), 1, cv::LINE_AA, 0, 0.3);
  }
  out->stamp_ns(stamp_ns);
  out->sequence_number(sequence);
  out->width(static_cast<std::uint32_t>(width));
  out->height(static_cast<std::uint32_t>(height));
  out->step(static_cast<std::uint32_t>(3 * width));
  out->corners(static_cast<std::uint32_t>(corners.size()));
  out->encoding().fill('\0');
  std::memcpy(out->encoding().data(), "rgb8", 4);
  out->frame_id().fill('\0');
  std::memcpy(out->frame_id().data(), "bottom", 6);
}

int Run(const rt::NodeConfig<flowindi::config::VisionConfig>& cfg,
        const vision::VisionParams& params, const vision::VisionNodeSettings& settings,
        rt::ProcessBus* bus) {
  rt::Node node("vision", cfg.node, bus);
  vision::VisionPipeline pipeline(params);
  pipeline.Reserve(240, 240);  // the usual size; another one is sized on its first frame

  std::mutex imu_mutex;
  vision::ImuHistory imu(settings.imu_history);

  std::mutex stats_mutex;
  Stats stats;
  std::uint64_t sequence = 0;
  bool have_previous = false;
  std::int64_t previous_stamp_ns = 0;
  msg::FlowRaw out;

  auto publisher = node.Advertise<msg::FlowRawPubSubType>(rt::topic::kFlowRaw);
  // Off by default: only a vision asked for debug images has the topic at all.
  std::unique_ptr<rt::Publisher<msg::DebugImagePubSubType>> debug_publisher;
  if (settings.debug_image_rate_hz > 0.0) {
    debug_publisher = node.Advertise<msg::DebugImagePubSubType>(rt::topic::kVisionDebugImage);
  }
  const auto debug_period_ns = static_cast<std::int64_t>(
      settings.debug_image_rate_hz > 0.0 ? 1e9 / settings.debug_image_rate_hz : 0.0);
  std::int64_t last_debug_stamp_ns = INT64_MIN;
  std::uint64_t debug_sequence = 0;

  // In lockstep the IMU sample and its frame come from two writers, and under load the sample
  // may follow by more than the real-time budget; nothing there waits on the wall clock.
  const bool on_sim_time = cfg.node.use_sim_time();
  const auto imu_wait =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(
          on_sim_time ? std::max(settings.imu_wait_s, kSimTimeImuWaitS) : settings.imu_wait_s));

  // A frame is measured once the IMU covers its stamp (within one IMU period: in lockstep the
  // sample after the frame's stamp comes only after the frame has been answered; the simulator
  // samples its IMU on every frame's stamp, and there the frame waits for that very sample, so
  // that it is derotated with the same samples on every run), or at its IMU deadline. A frame
  // that must wait is copied and left, never waited for in the DDS callback: the IMU sample
  // may be queued behind it on the same receive thread. Under frame_mutex: the pipeline, the
  // pending frame and the sequence.
  std::mutex frame_mutex;
  std::condition_variable frame_pending;
  struct PendingFrame {
    bool waiting = false;
    std::vector<std::uint8_t> pixels;
    vision::GrayImageView view;
    std::int64_t stamp_ns = 0;
    vision::CameraIntrinsics intrinsics;
    std::chrono::steady_clock::time_point received, deadline;
  } pending;
  pending.pixels.reserve(msg::IMAGE_MAX_BYTES);

  const auto imu_reaches = [&](std::int64_t stamp) {
    std::lock_guard<std::mutex> lock(imu_mutex);
    if (!params.derotation.enabled) return true;
    // On the wall clock, without an IMU publishing, frames must not be delayed. On simulation
    // time no sample yet is no reason to go on: the simulator samples its IMU on every frame's
    // stamp, frame 0's included, and the next frame's rotation starts from that sample. Frame 0
    // answered before it came (an IMU reader matched late misses it, a starved one takes it
    // late) measures the frames after it with an empty history, without their rotation, and
    // the flight parts from another run of it. Unanswered, frame 0 comes again with its sample.
    if (imu.empty()) return !on_sim_time;
    const std::int64_t reach =
        on_sim_time ? stamp - imu.mean_period_ns() / 2 : stamp - imu.mean_period_ns();
    return imu.newest_stamp_ns() >= reach;
  };

  // Measures one frame and publishes its flow/raw; frame_mutex held.
  const auto measure = [&](const vision::GrayImageView& view, std::int64_t stamp,
                           const vision::CameraIntrinsics& intrinsics,
                           std::chrono::steady_clock::time_point received) {
    // The same frame again (a simulator repeats frame 0 until it is answered): the same
    // answer, the pipeline left as it was, so a repeat changes nothing downstream.
    if (have_previous && stamp == previous_stamp_ns) {
      if (!publisher->Publish(out)) node.CountFault();
      std::lock_guard<std::mutex> lock(stats_mutex);
      ++stats.repeats;
      return;
    }
    vision::FrameMotion motion;
    bool imu_missing = false;
    if (params.derotation.enabled && have_previous) {
      std::lock_guard<std::mutex> lock(imu_mutex);
      motion = vision::MotionBetween(imu, previous_stamp_ns, stamp, params.derotation);
      imu_missing = !motion.rotation_known;
    }
    // The flow goes out first; the corners for the next frame (FAST on the frames that need a
    // top-up) are prepared after, off the frame-to-command path.
    const vision::FlowFrameResult& r = pipeline.Measure(view, stamp, intrinsics, motion);
    if (r.refused) {
      node.CountFault();
      const bool malformed = r.status == FlowStatus::kBadImage;
      if (malformed) {
        Fill(r, stamp, sequence++, 0.0, &out);
        if (!publisher->Publish(out)) node.CountFault();
      }
      std::lock_guard<std::mutex> lock(stats_mutex);
      ++(malformed ? stats.malformed_frames : stats.out_of_order_frames);
      return;
    }
    have_previous = true;
    previous_stamp_ns = stamp;
    const double processing_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - received).count();
    Fill(r, stamp, sequence++, processing_s, &out);
    if (!publisher->Publish(out)) node.CountFault();
    // On a core shared with the estimator and the controller, let them take the flow on before
    // the detection for the next frame.
    sched_yield();
    pipeline.PrepareNextFrame();
    if (debug_publisher && view.data != nullptr &&
        (last_debug_stamp_ns == INT64_MIN || stamp - last_debug_stamp_ns >= debug_period_ns)) {
      last_debug_stamp_ns = stamp;
      debug_publisher->PublishLoaned([&](msg::DebugImage& image) {
        DrawDebugImage(view, intrinsics, r, pipeline.corners(), stamp, debug_sequence++, &image);
      });
    }

    std::lock_guard<std::mutex> lock(stats_mutex);
    ++stats.frames;
    stats.valid += r.valid ? 1 : 0;
    ++stats.by_status[static_cast<std::size_t>(r.status)];
    stats.derotated += r.derotated ? 1 : 0;
    stats.imu_missing += imu_missing ? 1 : 0;
    stats.processing_s_sum += processing_s;
    stats.processing_s_max = std::max(stats.processing_s_max, processing_s);
    stats.last_status = r.status;
  };
  const auto measure_pending = [&] {
    pending.waiting = false;
    measure(pending.view, pending.stamp_ns, pending.intrinsics, pending.received);
  };

  // A deeper reader history than the preset's 8: IMU samples come in bursts of several per
  // frame, and one lost leaves a frame without its rotation.
  rt::QosOverrides imu_qos;
  imu_qos.history_depth = 64;
  auto imu_subscription = node.Subscribe<msg::ImuPubSubType>(
      rt::topic::kImu,
      [&](const msg::Imu& sample, const rt::SampleMeta&) {
        vision::ImuSample s;
        s.stamp_ns = sample.stamp_ns();
        s.gyro_radps =
            Eigen::Vector3d(sample.gyro_radps()[0], sample.gyro_radps()[1], sample.gyro_radps()[2]);
        s.attitude_rad = Eigen::Vector3d(sample.attitude_rad()[0], sample.attitude_rad()[1],
                                         sample.attitude_rad()[2]);
        {
          std::lock_guard<std::mutex> lock(imu_mutex);
          if (!imu.Add(s)) {
            node.CountFault();
            std::lock_guard<std::mutex> stats_lock(stats_mutex);
            ++stats.imu_rejected;
          }
        }
        std::lock_guard<std::mutex> lock(frame_mutex);
        if (pending.waiting && imu_reaches(pending.stamp_ns)) measure_pending();
      },
      imu_qos);

  auto image_subscription = node.Subscribe<msg::ImagePubSubType>(
      rt::topic::kCameraBottomImage, [&](const msg::Image& image, const rt::SampleMeta&) {
        const auto received = std::chrono::steady_clock::now();
        const vision::CameraIntrinsics intrinsics{image.fx_px(), image.fy_px(), image.cx_px(),
                                                  image.cy_px()};
        std::lock_guard<std::mutex> lock(frame_mutex);
        // The frame that is waiting, again (the simulator repeats frame 0 until it is answered,
        // its IMU sample before it, on another writer): it still waits for that sample.
        if (pending.waiting && pending.stamp_ns == image.stamp_ns()) return;
        // An older frame than the one waiting: refused, and the waiting one still waits.
        if (pending.waiting && image.stamp_ns() < pending.stamp_ns) {
          node.CountFault();
          std::lock_guard<std::mutex> stats_lock(stats_mutex);
          ++stats.out_of_order_frames;
          return;
        }
        // A frame still waiting when the next one comes gets no more IMU in time.
        if (pending.waiting) measure_pending();
        const vision::GrayImageView view = ViewOf(image);
        if (imu_reaches(image.stamp_ns()) || view.data == nullptr) {
          measure(view, image.stamp_ns(), intrinsics, received);
          return;
        }
        // The loaned sample is valid only in here: keep a copy of the pixels.
        const std::size_t bytes =
            static_cast<std::size_t>(view.step) * static_cast<std::size_t>(view.height);
        pending.pixels.assign(view.data, view.data + bytes);
        pending.view = view;
        pending.view.data = pending.pixels.data();
        pending.stamp_ns = image.stamp_ns();
        pending.intrinsics = intrinsics;
        pending.received = received;
        pending.deadline = received + imu_wait;
        pending.waiting = true;
        frame_pending.notify_one();
      });

  // Measures a pending frame at its deadline if its IMU has not come by then.
  bool stopping = false;  // under frame_mutex
  std::thread deadline_thread([&] {
    std::unique_lock<std::mutex> lock(frame_mutex);
    while (!stopping && !rt::ShutdownRequested()) {
      if (!pending.waiting) {
        frame_pending.wait_for(lock, std::chrono::milliseconds(100));
      } else if (std::chrono::steady_clock::now() >= pending.deadline) {
        {
          std::lock_guard<std::mutex> stats_lock(stats_mutex);
          ++stats.imu_late;
        }
        measure_pending();
      } else {
        frame_pending.wait_until(lock, pending.deadline);
      }
    }
  });
  const auto stop_deadline_thread = [&] {
    {
      std::lock_guard<std::mutex> lock(frame_mutex);
      stopping = true;
    }
    frame_pending.notify_all();
    if (deadline_thread.joinable()) deadline_thread.join();
  };
  // Also when the loop below throws: a joinable thread must not be destroyed.
  struct Finally {
    std::function<void()> run;
    ~Finally() { run(); }
  } join_on_exit{stop_deadline_thread};

  node.log().Info("started",
                  {{"target_corners", params.detection.target_corners},
                   {"window_px", params.tracking.window_px},
                   {"pyramid_levels", params.tracking.pyramid_levels},
                   {"derotation", params.derotation.enabled},
                   {"divergence_pairs", params.divergence.max_pairs == 0
                                            ? std::string("all")
                                            : std::to_string(params.divergence.max_pairs)}});
  node.SetHealth(rt::HealthState::kStarting, "waiting for camera frames");
  auto next_report = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  std::uint64_t reported_frames = 0, reported_imu_missing = 0;
  while (!rt::ShutdownRequested()) {
    rt::WaitForShutdown(std::chrono::milliseconds(200));
    std::lock_guard<std::mutex> lock(stats_mutex);
    if (stats.frames == 0) continue;
    const std::string reason(flowindi::estimator::FlowStatusName(stats.last_status));
    if (stats.imu_missing > reported_imu_missing) {
      node.SetHealth(rt::HealthState::kDegraded, "no IMU for derotation");
    } else if (stats.last_status == FlowStatus::kValid) {
      node.SetHealth(rt::HealthState::kOk, "flow valid");
    } else {
      node.SetHealth(rt::HealthState::kDegraded, "flow invalid: " + reason);
    }
    if (std::chrono::steady_clock::now() >= next_report) {
      next_report += std::chrono::seconds(5);
      node.log().Info(
          "progress",
          {{"frames", stats.frames},
           {"new_frames", stats.frames - reported_frames},
           {"valid", stats.valid},
           {"low_texture", stats.by_status[static_cast<std::size_t>(FlowStatus::kLowTexture)]},
           {"tracking_lost", stats.by_status[static_cast<std::size_t>(FlowStatus::kTrackingLost)]},
           {"bad_image", stats.by_status[static_cast<std::size_t>(FlowStatus::kBadImage)]},
           {"bad_timing", stats.by_status[static_cast<std::size_t>(FlowStatus::kBadTiming)]},
           {"imu_missing", stats.imu_missing},
           {"mean_ms", 1e3 * stats.processing_s_sum / static_cast<double>(stats.frames)},
           {"max_ms", 1e3 * stats.processing_s_max}});
      reported_frames = stats.frames;
      reported_imu_missing = stats.imu_missing;
    }
  }
  stop_deadline_thread();
  std::lock_guard<std::mutex> lock(stats_mutex);
  node.log().Info("stopped", {{"frames", stats.frames},
                              {"valid", stats.valid},
                              {"derotated", stats.derotated},
                              {"imu_missing", stats.imu_missing},
                              {"repeated_frames", stats.repeats},
                              {"imu_late", stats.imu_late},
                              {"malformed_frames", stats.malformed_frames},
                              {"out_of_order_frames", stats.out_of_order_frames},
                              {"imu_rejected", stats.imu_rejected},
                              {"opencv_errors", pipeline.internal_errors()}});
  return rt::kExitOk;
}

}  // namespace

namespace flowindi::vision {

const rt::ComponentSpec& VisionComponent() {
  static const rt::ComponentSpec spec{
      "vision", "flowindi_vision",
      "Optical-flow vision: FAST corners tracked by pyramidal Lucas-Kanade between consecutive "
      "bottom-camera frames (camera/bottom/image), derotated with the IMU (imu), give the "
      "lateral flow theta_x, theta_y and the flow divergence theta_z (size divergence) in "
      "rad/s. Publishes one flow/raw per frame, flagged invalid with a reason when a frame "
      "gives no trustworthy flow. Runs with built-in defaults without --config; see "
      "deploy/config/vision.pbtxt for every setting.",
      false, [](const rt::ComponentContext& context) -> rt::ComponentRun {
        // One thread: the node's latency budget is one frame, OpenCV's pool would only contend
        // with the other onboard processes for the Bebop's two cores.
        cv::setNumThreads(0);
        // Shared by the run: a NodeConfig is not copied.
        const auto cfg = std::make_shared<rt::NodeConfig<flowindi::config::VisionConfig>>(
            rt::LoadNodeConfig<flowindi::config::VisionConfig>(*context.app, context.config_path, "vision"));
        const VisionParams params = ToParams(cfg->config);
        const VisionNodeSettings settings = ToNodeSettings(cfg->config);
        try {
          params.Validate();
          settings.Validate();
        } catch (const std::invalid_argument& error) {
          throw rt::LocateValidationError(cfg->config, cfg->locations, "vision", error);
        }
        return [cfg, params, settings, bus = context.bus] {
          return Run(*cfg, params, settings, bus);
        };
      }};
  return spec;
}

}  // namespace flowindi::vision
