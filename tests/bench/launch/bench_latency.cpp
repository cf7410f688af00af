// bench_latency: time from a camera frame's stamp to the control/command that used it, through
// vision, estimator and controller running as separate processes (DESIGN.md §7, real-time
// mode: components react to data, the bench only stamps and listens).
//
// The bench process plays the vehicle: it publishes imu at 450 Hz and camera/bottom/image at
// 90 fps, both stamped with CLOCK_MONOTONIC at publication (the frame is rendered beforehand,
// so the stamp is its capture), and listens to control/command. The frames show a textured
// ground from a vehicle hovering at 1.5 m with a slow periodic sway, so the vision tracks real
// features for the whole run.
//
// BM_PipelineLatency/<profile>/<cores>: counters p50_us, p99_us, max_us of frame -> command
// over 10 000 frames; frames, commands and missing commands. `one_core` keeps the vehicle and
// the three nodes on the host's last CPU (a launch file's `cpus`), `any_core` lets the
// scheduler place them. The `breakdown` case also listens to flow/raw and flow/state and
// splits the time by stage from the DDS source timestamps; those two extra readers cost the
// vision and the estimator a second delivery each, so its total is not the headline figure.
// Every pipeline case also counts what a frame costs the machine, over the measured frames:
// <stage>_cpu_us, the CPU time each node's threads ran per frame (the bench's own, the
// vehicle side, as vehicle_cpu_us), their sum cpu_per_frame_us, and timeslices_per_frame, how
// many times one of those threads was put on a CPU per frame (Linux schedstat).
//
// BM_PipelineLatency/shm/one_core/bridge: the same with the ground station's live view attached,
// on the other CPUs: flowindi_bridge subscribed to every topic (the camera at its default 10
// frames per second) and a Foxglove WebSocket client in the bench that subscribes to every
// channel. Compare its p50_us and p99_us with BM_PipelineLatency/shm/one_core of the same run:
// the bridge must not delay the pipeline. bridge_added_p50_us and bridge_added_p99_us: a
// control/command's arrival here over the WebSocket after its arrival here over DDS (the
// bridge's reception, serialization, queue and socket, and the loopback TCP to the client);
// bridge_cpu_us: the bridge's CPU time per frame; ws_messages_per_frame, ws_missing_commands.
//
// BM_PipelineLatency/shm/composed: the same frames through one vehicle process,
// flowindi_container holding the vision, the estimator and the controller (composition: one
// participant, samples passed inside the process), on the same core as the bench.
// composed_cpu_us is that process's CPU time per frame, the vision's compute included.
//
// BM_HopLatency/<profile>: one DDS hop between two processes through FlowINDI's runtime, nothing
// else running (the floor under each of the pipeline's hops), both on the host's last CPU.
// BM_HopLatency/reference: the same hop between a minimal Fast DDS writer and listener pair
// (default QoS, best effort both ways, keep last 1, the shm profile's transport: shared memory
// only, no data-sharing, as FlowINDI's flow and command topics), made
// with Fast DDS's API alone. It runs first; every hop case reports its figures as a ratio of the
// reference's in the same run (there_p50_ratio, there_p99_ratio, back_...).
//
// `secure` (BM_HopLatency/secure, BM_PipelineLatency/secure/one_core) is shm_udp with DDS
// Security: every participant authenticated, every message encrypted with its role's keys
// (made for the run by deploy/security/make-keys); compare with shm_udp of the same run.
//
// BM_WakeLatency/<cores>: no DDS at all, one process waking another through a pipe at the
// pipeline's 90 Hz, on one core or across two: what the kernel (and a hypervisor under it)
// charges for a wake-up from idle, the floor under everything above.
//
// BM_SwitchCost/one_core: what the machine charges for the pieces a DDS hop is made of, with
// nothing else running: syscall_ns, one system call (getppid); process_hop_us and
// thread_hop_us, one process (or thread) handing the core to another through a pipe and
// being handed it back, per hand-over (a write, a switch, a read), processes apart and
// threads of one process.
//
// BM_RunGaps/one_core: no wake-ups either, one thread reading the clock in a loop on the
// pipeline's core for 10 s; every gap between two reads is time the core spent elsewhere
// (interrupts, kernel threads, a hypervisor). Counters: lost_pct overall, window_lost_p50_us
// and window_lost_p99_us (the time lost within each 1 ms window: what the machine takes out of
// a 1 ms budget), gaps_per_s over 20 µs, max_gap_us.
#include <poll.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>
#include <unordered_map>
#include <vector>

#include <arpa/inet.h>
#include <benchmark/benchmark.h>
#include <netinet/in.h>
#include <nlohmann/json.hpp>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include "flowindi/ground_station/websocket.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/paths.h"
#include "flowindi/runtime/process.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi/simulation/camera_renderer.h"
#include "flowindi/simulation/pose.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/ImagePubSubTypes.h"
#include "flowindi_msgs/msg/ImuPubSubTypes.h"
#include "rendered_sequence.h"
#include "test_support.h"

namespace {

namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;
namespace sim = flowindi::simulation;
namespace vt = flowindi::vision::testing;

constexpr int kFrames = 10000;
constexpr int kWarmupFrames = 270;  // 3 s: discovery, first detections, filters settled
constexpr double kFps = 90.0;
constexpr int kImuPerFrame = 5;     // 450 Hz IMU, phase-locked to the frames
constexpr int kPeriodFrames = 900;  // the sway repeats every 10 s: pre-render one period

// The secure profile's keys (deploy/security/make-keys), made once per run for every vehicle
// of the domain, and handed to the echo process through the environment.
constexpr const char* kSecurityDirVariable = "FLOWINDI_BENCH_SECURITY_DIR";
std::string BenchSecurityDir() {
  if (const char* dir = std::getenv(kSecurityDirVariable)) return dir;
  static flowindi::testing::TempDir keys("flowindi_bench_keys");
  const std::string dir = keys.path() + "/keys";
  const auto made = flowindi::testing::RunCommand(
      flowindi::testing::SourceDir() + "/deploy/security/make-keys",
      {"--vehicle", "*", "--domain", std::to_string(flowindi::testing::UniqueDomain()), dir}, 120);
  if (made.exit_status != 0) throw std::runtime_error("make-keys failed: " + made.err);
  ::setenv(kSecurityDirVariable, dir.c_str(), 1);
  return dir;
}

// The options of the bench's own nodes: the run's vehicle, domain and profile, quiet logs; on
// the secure profile, the keys of `role`.
flowindi::config::NodeOptions BenchNodeOptions(const std::string& vehicle, unsigned domain,
                                               const std::string& profile,
                                               const std::string& role = "simulation") {
  flowindi::config::NodeOptions options;
  options.set_vehicle(vehicle);
  options.set_domain_id(domain);
  options.set_profile(profile);
  options.set_log_level("warn");
  if (rt::IsSecureProfile(profile)) {
    options.set_security_dir(BenchSecurityDir());
    options.set_security_role(role);
  }
  return options;
}

std::int64_t MonotonicNs() {
  return rt::MonotonicClock().NowNs();
}

vt::VehicleMotion Sway() {
  vt::VehicleMotion m;
  const double w = 2.0 * M_PI / (kPeriodFrames / kFps);
  m.position_m = [w](double t) {
    return Eigen::Vector3d(0.3 * std::sin(w * t), 0.2 * std::sin(2.0 * w * t),
                           1.5 + 0.1 * std::sin(w * t));
  };
  m.attitude_rad = [w](double t) {
    return Eigen::Vector3d(0.04 * std::sin(3.0 * w * t), 0.03 * std::sin(2.0 * w * t + 0.4), 0.0);
  };
  return m;
}

using TimeOf = std::unordered_map<std::int64_t, std::int64_t>;  // frame stamp -> time

// Per frame stamp: when each stage's output arrived here, and when its writer wrote it (the DDS
// source timestamp, realtime clock, moved onto the monotonic clock).
struct Arrivals {
  std::mutex mutex;
  TimeOf raw, state, command;        // arrival here
  TimeOf raw_w, state_w, command_w;  // written by the stage
  TimeOf vision_compute;             // frame stamp + the vision's own processing time
  TimeOf ws_command;                 // control/command arrival here over the bridge
};

// CLOCK_REALTIME - CLOCK_MONOTONIC, the smallest of a few reads (the tightest bracket).
std::int64_t RealtimeOffsetNs() {
  std::int64_t best = 0, best_width = INT64_MAX;
  for (int i = 0; i < 16; ++i) {
    timespec a{}, r{}, b{};
    clock_gettime(CLOCK_MONOTONIC, &a);
    clock_gettime(CLOCK_REALTIME, &r);
    clock_gettime(CLOCK_MONOTONIC, &b);
    const auto ns = [](const timespec& t) { return t.tv_sec * 1'000'000'000LL + t.tv_nsec; };
    if (ns(b) - ns(a) < best_width) {
      best_width = ns(b) - ns(a);
      best = ns(r) - (ns(a) + ns(b)) / 2;
    }
  }
  return best;
}

// True, with the case marked skipped, once SIGINT or SIGTERM arrived: Ctrl-C ends a run (its
// nodes stopped, their shared memory released) instead of leaving it to finish every case.
bool Interrupted(benchmark::State& state) {
  if (!rt::ShutdownRequested()) return false;
  state.SkipWithError("interrupted");
  return true;
}

struct Percentiles {
  double p50_us = 0, p99_us = 0, max_us = 0;
  std::size_t count = 0;
};

// The q-quantile of sorted values (0 if there are none).
double Quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  return sorted[std::min(sorted.size() - 1,
                         static_cast<std::size_t>(q * static_cast<double>(sorted.size())))];
}

// Percentiles over the frames of `to - from`; `from` null means the frame's own stamp.
Percentiles Summarize(const std::vector<std::int64_t>& stamps, const TimeOf& to,
                      const TimeOf* from = nullptr) {
  std::vector<double> us;
  us.reserve(stamps.size());
  for (const std::int64_t stamp : stamps) {
    const auto end = to.find(stamp);
    if (end == to.end()) continue;
    std::int64_t start = stamp;
    if (from != nullptr) {
      const auto it = from->find(stamp);
      if (it == from->end()) continue;
      start = it->second;
    }
    us.push_back(static_cast<double>(end->second - start) * 1e-3);
  }
  Percentiles p;
  p.count = us.size();
  if (us.empty()) return p;
  std::sort(us.begin(), us.end());
  p.p50_us = Quantile(us, 0.5);
  p.p99_us = Quantile(us, 0.99);
  p.max_us = us.back();
  return p;
}

// CPU time and timeslices of all threads of one process so far, from
// /proc/<pid>/task/*/schedstat ("run ns, wait ns, timeslices"). A thread that ended is no
// longer counted, so take the difference over a span in which the threads live.
struct ThreadCost {
  std::int64_t run_ns = 0;
  std::int64_t timeslices = 0;
};
ThreadCost CostOf(pid_t pid) {
  ThreadCost cost;
  std::error_code error;
  const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
  for (std::filesystem::directory_iterator it(tasks, error), end; !error && it != end;
       it.increment(error)) {
    std::istringstream fields(rt::ReadProcFile(it->path() / "schedstat"));
    std::int64_t run = 0, wait = 0, slices = 0;
    if (fields >> run >> wait >> slices) {
      cost.run_ns += run;
      cost.timeslices += slices;
    }
  }
  return cost;
}

struct PipelineCase {
  std::string profile;
  bool one_core;          // vehicle and nodes on the last CPU only
  bool breakdown;         // also listen to flow/raw and flow/state, and time each stage
  bool bridge = false;    // flowindi_bridge and a WebSocket client on the other CPUs
  bool composed = false;  // the three nodes as components of one flowindi_container
};

// A Foxglove WebSocket client of flowindi_bridge on its own thread: subscribes to every channel
// and notes when each control/command arrives (by its source_stamp_ns).
class BridgeClient {
 public:
  BridgeClient(std::uint16_t port, const std::string& vehicle, std::vector<unsigned> cpus,
               Arrivals* arrivals)
      : thread_([=, this] { Run(port, "/" + vehicle + "/control/command", cpus, arrivals); }) {}
  ~BridgeClient() {
    stop_.store(true);
    thread_.join();
  }
  std::uint64_t messages() const { return messages_.load(); }
  bool subscribed() const { return subscribed_.load(); }

 private:
  void Run(std::uint16_t port, const std::string& command_topic, const std::vector<unsigned>& cpus,
           Arrivals* arrivals) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (const unsigned cpu : cpus) CPU_SET(cpu, &set);
    sched_setaffinity(0, sizeof set, &set);
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) return;
    const std::string upgrade =
        "GET / HTTP/1.1\r\nHost: localhost\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
        "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";
    [[maybe_unused]] ssize_t n = ::send(fd, upgrade.data(), upgrade.size(), MSG_NOSIGNAL);
    std::string in;
    bool open = false;
    std::uint32_t command_channel = UINT32_MAX;
    char chunk[1 << 16];
    while (!stop_.load()) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t got = ::recv(fd, chunk, sizeof chunk, 0);
      if (got <= 0) break;
      const std::int64_t now = MonotonicNs();
      in.append(chunk, static_cast<std::size_t>(got));
      if (!open) {
        const std::size_t end = in.find("\r\n\r\n");
        if (end == std::string::npos) continue;
        in.erase(0, end + 4);
        open = true;
      }
      std::size_t at = 0;
      while (true) {
        flowindi::ground_station::ws::Frame frame;
        std::size_t used = 0;
        std::uint16_t status = 0;
        std::string error;
        if (flowindi::ground_station::ws::DecodeFrame(std::string_view(in).substr(at), 1 << 24,
                                                      false, &frame, &used, &status, &error) !=
            flowindi::ground_station::ws::DecodeStatus::kFrame) {
          break;
        }
        at += used;
        if (frame.opcode == flowindi::ground_station::ws::Opcode::kText) {
          const nlohmann::json message = nlohmann::json::parse(frame.payload);
          if (message["op"] != "advertise") continue;
          nlohmann::json subscribe = {{"op", "subscribe"},
                                      {"subscriptions", nlohmann::json::array()}};
          for (const auto& channel : message["channels"]) {
            subscribe["subscriptions"].push_back(
                {{"id", channel["id"]}, {"channelId", channel["id"]}});
            if (channel["topic"] == command_topic) command_channel = channel["id"];
          }
          const std::string out = flowindi::ground_station::ws::ClientFrame(
              flowindi::ground_station::ws::Opcode::kText, subscribe.dump(), 0x12345678u);
          n = ::send(fd, out.data(), out.size(), MSG_NOSIGNAL);
          subscribed_.store(true);
        } else if (frame.opcode == flowindi::ground_station::ws::Opcode::kBinary &&
                   frame.payload.size() >= 13 + 4 + 16 &&
                   static_cast<std::uint8_t>(frame.payload[0]) == 0x01) {
          messages_.fetch_add(1);
          std::uint32_t subscription = 0;
          std::memcpy(&subscription, frame.payload.data() + 1, 4);
          if (subscription != command_channel) continue;
          std::int64_t source_stamp = 0;  // Command: CDR header, stamp_ns, source_stamp_ns
          std::memcpy(&source_stamp, frame.payload.data() + 13 + 4 + 8, 8);
          std::lock_guard<std::mutex> lock(arrivals->mutex);
          arrivals->ws_command.emplace(source_stamp, now);
        }
      }
      in.erase(0, at);
    }
    ::close(fd);
  }

  std::atomic<bool> stop_{false};
  std::atomic<bool> subscribed_{false};
  std::atomic<std::uint64_t> messages_{0};
  std::thread thread_;
};

// Runs the calling thread, and the threads it makes from now on, on `cpus`.
void RunOn(const std::vector<unsigned>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const unsigned cpu : cpus) CPU_SET(cpu, &set);
  if (sched_setaffinity(0, sizeof set, &set) != 0) {
    throw std::runtime_error(std::string("sched_setaffinity: ") + std::strerror(errno));
  }
}

void BM_PipelineLatency(benchmark::State& state, const PipelineCase& run) {
  if (Interrupted(state)) return;
  const std::string& profile = run.profile;
  std::vector<unsigned> all_cpus;
  for (unsigned cpu = 0; cpu < rt::ConfiguredCpus(); ++cpu) all_cpus.push_back(cpu);
  const std::vector<unsigned> cpus =
      run.one_core ? std::vector<unsigned>{rt::ConfiguredCpus() - 1} : all_cpus;
  RunOn(cpus);
  const std::string vehicle = flowindi::testing::UniqueVehicle("latency_" + profile);
  const std::string domain = std::to_string(flowindi::testing::UniqueDomain());
  const auto node_args = [&](const std::string& config) {
    std::vector<std::string> args = {"--config",    rt::ShareFile("config/" + config),
                                     "--vehicle",   vehicle,
                                     "--domain",    domain,
                                     "--profile",   profile,
                                     "--log-level", "warn"};
    if (rt::IsSecureProfile(profile)) args.insert(args.end(), {"--security-dir", BenchSecurityDir()});
    return args;
  };

  // Pre-render one period of the sway.
  sim::CameraParams camera_params;
  camera_params.noise_stddev = 2.0;
  const sim::Surface ground = sim::Surface::FlatGround(0.0);
  sim::CameraRenderer renderer(camera_params, ground, vt::GroundTexture(), 3);
  const auto& k = camera_params.intrinsics;
  const vt::VehicleMotion motion = Sway();
  std::vector<cv::Mat> frames(kPeriodFrames);
  std::vector<Eigen::Vector3d> imu_rates(kPeriodFrames * kImuPerFrame);
  std::vector<Eigen::Vector3d> imu_attitude(kPeriodFrames * kImuPerFrame);
  for (int f = 0; f < kPeriodFrames; ++f) {
    const double t = f / kFps;
    const Eigen::Vector3d p = motion.position_m(t);
    const Eigen::Vector3d a = motion.attitude_rad(t);
    frames[static_cast<std::size_t>(f)].create(k.height_px, k.width_px, CV_8UC1);
    renderer.Render(sim::VehiclePose::FromEuler(p, a(0), a(1), a(2)), t,
                    frames[static_cast<std::size_t>(f)]);
    for (int i = 0; i < kImuPerFrame; ++i) {
      const double ti = t - (kImuPerFrame - 1 - i) / (kFps * kImuPerFrame);
      imu_rates[static_cast<std::size_t>(f * kImuPerFrame + i)] = vt::BodyRates(motion, ti);
      imu_attitude[static_cast<std::size_t>(f * kImuPerFrame + i)] = motion.attitude_rad(ti);
    }
  }

  std::vector<std::unique_ptr<rt::Subprocess>> processes;
  const auto quiet = [](const std::string& line, bool) { std::cerr << line << '\n'; };
  const std::pair<std::string, std::string> nodes[] = {{"vision", "vision.pbtxt"},
                                                        {"estimator", "estimator.pbtxt"},
                                                        {"controller", "controller.pbtxt"}};
  if (run.composed) {
    std::vector<std::string> args = node_args("");
    args.erase(args.begin(), args.begin() + 2);  // no --config: one per component
    for (const auto& [name, config] : nodes) {
      args.insert(args.end(), {"--component", name + "=" + rt::ShareFile("config/" + config)});
    }
    processes.push_back(std::make_unique<rt::Subprocess>(
        rt::ProcessSpec{flowindi::testing::Binary("flowindi_container"), args, {}, "", {}, cpus},
        quiet));
  } else {
    for (const auto& [name, config] : nodes) {
      processes.push_back(std::make_unique<rt::Subprocess>(
          rt::ProcessSpec{flowindi::testing::Binary("flowindi_" + name), node_args(config), {}, "",
                          {}, cpus},
          quiet));
    }
  }

  Arrivals arrivals;
  // The live view, on the CPUs the pipeline does not use (all of them if it uses all).
  std::vector<unsigned> other_cpus;
  for (const unsigned cpu : all_cpus) {
    if (!run.one_core || cpu != cpus.front()) other_cpus.push_back(cpu);
  }
  std::unique_ptr<rt::Subprocess> bridge;
  std::unique_ptr<BridgeClient> bridge_client;
  std::mutex port_mutex;  // outlive the bridge's output handler
  std::string port_line;
  if (run.bridge) {
    bridge = std::make_unique<rt::Subprocess>(
        rt::ProcessSpec{flowindi::testing::Binary("flowindi_bridge"),
                        {"--vehicle", vehicle, "--domain", domain, "--profile", profile,
                         "--log-level", "warn", "--port", "0"},
                        {},
                        "",
                        {},
                        other_cpus},
        [&](const std::string& line, bool) {
          std::lock_guard<std::mutex> lock(port_mutex);
          if (line.rfind("listening on ws://", 0) == 0) port_line = line;
        });
    for (int i = 0; i < 600; ++i) {
      {
        std::lock_guard<std::mutex> lock(port_mutex);
        if (!port_line.empty()) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::lock_guard<std::mutex> lock(port_mutex);
    if (port_line.empty()) {
      state.SkipWithError("flowindi_bridge did not come up");
      return;
    }
    const auto port =
        static_cast<std::uint16_t>(std::stoul(port_line.substr(port_line.rfind(':') + 1)));
    bridge_client = std::make_unique<BridgeClient>(port, vehicle, other_cpus, &arrivals);
  }

  rt::Node node("latency_bench",
                BenchNodeOptions(vehicle, static_cast<unsigned>(std::stoul(domain)), profile));
  rt::QosOverrides imu_qos;
  imu_qos.history_depth = 16;
  auto image_pub = node.Advertise<msg::ImagePubSubType>(rt::topic::kCameraBottomImage);
  auto imu_pub = node.Advertise<msg::ImuPubSubType>(rt::topic::kImu, imu_qos);
  const std::int64_t realtime_offset_ns = RealtimeOffsetNs();
  const auto record = [&](TimeOf& arrived, TimeOf& written, std::int64_t stamp,
                          const rt::SampleMeta& meta) {
    const std::int64_t now = MonotonicNs();
    std::lock_guard<std::mutex> lock(arrivals.mutex);
    arrived.emplace(stamp, now);
    written.emplace(stamp, meta.source_timestamp_ns - realtime_offset_ns);
  };
  const bool breakdown = run.breakdown;
  std::unique_ptr<rt::Subscription<msg::FlowRawPubSubType>> raw_sub;
  std::unique_ptr<rt::Subscription<msg::FlowStatePubSubType>> state_sub;
  if (breakdown)
    raw_sub = node.Subscribe<msg::FlowRawPubSubType>(
        rt::topic::kFlowRaw, [&](const msg::FlowRaw& r, const rt::SampleMeta& meta) {
          record(arrivals.raw, arrivals.raw_w, r.source_stamp_ns(), meta);
          std::lock_guard<std::mutex> lock(arrivals.mutex);
          arrivals.vision_compute.emplace(
              r.source_stamp_ns(),
              r.source_stamp_ns() + static_cast<std::int64_t>(r.processing_time_s() * 1e9));
        });
  if (breakdown)
    state_sub = node.Subscribe<msg::FlowStatePubSubType>(
        rt::topic::kFlowState, [&](const msg::FlowState& s, const rt::SampleMeta& meta) {
          record(arrivals.state, arrivals.state_w, s.source_stamp_ns(), meta);
        });
  auto command_sub = node.Subscribe<msg::CommandPubSubType>(
      rt::topic::kControlCommand, [&](const msg::Command& c, const rt::SampleMeta& meta) {
        record(arrivals.command, arrivals.command_w, c.source_stamp_ns(), meta);
      });
  if (!image_pub->WaitForReaders(1, 30.0) || !command_sub->WaitForWriters(1, 30.0)) {
    state.SkipWithError("vision or controller did not come up");
    return;
  }
  for (int i = 0; i < 600 && bridge_client && !bridge_client->subscribed(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  std::vector<std::int64_t> measured;
  measured.reserve(kFrames);
  std::uint64_t imu_sequence = 0;
  // What the measured frames cost: the three nodes, then the bench itself (the vehicle side).
  std::vector<pid_t> pids;
  for (const auto& p : processes) pids.push_back(p->pid());
  pids.push_back(getpid());
  if (bridge) pids.push_back(bridge->pid());
  std::vector<ThreadCost> cost_before(pids.size()), cost_after(pids.size());
  const auto take_costs = [&](std::vector<ThreadCost>* costs) {
    for (std::size_t i = 0; i < pids.size(); ++i) (*costs)[i] = CostOf(pids[i]);
  };
  for (auto _ : state) {
    const auto period =
        std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / (kFps * kImuPerFrame)));
    auto next = std::chrono::steady_clock::now();
    for (int f = 0; f < kWarmupFrames + kFrames && !rt::ShutdownRequested(); ++f) {
      const std::size_t slot = static_cast<std::size_t>(f % kPeriodFrames);
      if (f == kWarmupFrames) take_costs(&cost_before);
      for (int i = 0; i < kImuPerFrame; ++i) {
        std::this_thread::sleep_until(next);
        next += period;
        msg::Imu imu;
        imu.stamp_ns(MonotonicNs());
        imu.sequence_number(imu_sequence++);
        const std::size_t j = slot * kImuPerFrame + static_cast<std::size_t>(i);
        for (std::size_t a = 0; a < 3; ++a) {
          imu.gyro_radps()[a] = imu_rates[j](static_cast<Eigen::Index>(a));
          imu.attitude_rad()[a] = imu_attitude[j](static_cast<Eigen::Index>(a));
        }
        imu.accel_mps2()[2] = 9.81;
        imu_pub->Publish(imu);
      }
      std::int64_t stamp = 0;
      image_pub->PublishLoaned([&](msg::Image& image) {
        std::memcpy(image.data().data(), frames[slot].data, frames[slot].total());
        stamp = MonotonicNs();
        image.stamp_ns(stamp);
        image.sequence_number(static_cast<std::uint64_t>(f));
        image.fx_px(k.fx_px);
        image.fy_px(k.fy_px);
        image.cx_px(k.cx_px);
        image.cy_px(k.cy_px);
        image.width(static_cast<std::uint32_t>(k.width_px));
        image.height(static_cast<std::uint32_t>(k.height_px));
        image.step(static_cast<std::uint32_t>(k.width_px));
      });
      if (f >= kWarmupFrames) measured.push_back(stamp);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last replies
    take_costs(&cost_after);
  }
  const std::uint64_t ws_messages = bridge_client ? bridge_client->messages() : 0;
  bridge_client.reset();
  if (bridge) bridge->Stop(std::chrono::seconds(5));
  for (auto& p : processes) p->Stop(std::chrono::seconds(5));
  if (Interrupted(state)) return;

  if (bridge) {
    const std::size_t last = pids.size() - 1;
    state.counters["bridge_cpu_us"] =
        static_cast<double>(cost_after[last].run_ns - cost_before[last].run_ns) * 1e-3 / kFrames;
    state.counters["ws_messages_per_frame"] =
        static_cast<double>(ws_messages) / static_cast<double>(kWarmupFrames + kFrames);
    pids.pop_back();  // the pipeline's own cost below, as in the other cases
  }
  double cpu_per_frame_us = 0.0, timeslices_per_frame = 0.0, components_cpu_us = 0.0;
  const std::vector<std::string> cost_names =
      run.composed ? std::vector<std::string>{"composed", "vehicle"}
                   : std::vector<std::string>{"vision", "estimator", "controller", "vehicle"};
  for (std::size_t i = 0; i < pids.size(); ++i) {
    const double us =
        static_cast<double>(cost_after[i].run_ns - cost_before[i].run_ns) * 1e-3 / kFrames;
    state.counters[cost_names[i] + "_cpu_us"] = us;
    cpu_per_frame_us += us;
    if (cost_names[i] != "vehicle") components_cpu_us += us;
    timeslices_per_frame +=
        static_cast<double>(cost_after[i].timeslices - cost_before[i].timeslices) / kFrames;
  }
  state.counters["cpu_per_frame_us"] = cpu_per_frame_us;
  // The vision, the estimator and the controller, without the bench's vehicle side.
  state.counters["components_cpu_us"] = components_cpu_us;
  state.counters["timeslices_per_frame"] = timeslices_per_frame;

  std::lock_guard<std::mutex> lock(arrivals.mutex);
  const Percentiles command = Summarize(measured, arrivals.command);
  state.counters["frames"] = static_cast<double>(measured.size());
  state.counters["commands"] = static_cast<double>(command.count);
  state.counters["missing"] = static_cast<double>(measured.size() - command.count);
  state.counters["p50_us"] = command.p50_us;
  state.counters["p99_us"] = command.p99_us;
  state.counters["max_us"] = command.max_us;
  if (run.bridge) {
    const Percentiles added = Summarize(measured, arrivals.ws_command, &arrivals.command);
    state.counters["bridge_added_p50_us"] = added.p50_us;
    state.counters["bridge_added_p99_us"] = added.p99_us;
    state.counters["bridge_added_max_us"] = added.max_us;
    state.counters["ws_missing_commands"] = static_cast<double>(command.count - added.count);
  }
  if (!breakdown) return;
  // Where the time goes, stage by stage (p50 / p99, µs): frame -> flow/raw written (image
  // transport and vision), the vision's own processing time, each node's turn (its input
  // written -> its output written: transport in and compute), the last hop, and frame ->
  // flow/raw and flow/state arriving here.
  const auto stage = [&](const std::string& name, const TimeOf& to, const TimeOf* from) {
    const Percentiles p = Summarize(measured, to, from);
    state.counters[name + "_p50_us"] = p.p50_us;
    state.counters[name + "_p99_us"] = p.p99_us;
  };
  stage("vision", arrivals.raw_w, nullptr);
  stage("vision_compute", arrivals.vision_compute, nullptr);
  stage("estimator", arrivals.state_w, &arrivals.raw_w);
  stage("controller", arrivals.command_w, &arrivals.state_w);
  stage("command_hop", arrivals.command, &arrivals.command_w);
  stage("raw", arrivals.raw, nullptr);
  stage("state", arrivals.state, nullptr);
}

// Puts the calling thread back on the CPUs it had when this was made.
class AffinityRestorer {
 public:
  AffinityRestorer() { sched_getaffinity(0, sizeof set_, &set_); }
  ~AffinityRestorer() { sched_setaffinity(0, sizeof set_, &set_); }
  AffinityRestorer(const AffinityRestorer&) = delete;
  AffinityRestorer& operator=(const AffinityRestorer&) = delete;

 private:
  cpu_set_t set_{};
};

// One DDS hop between two processes with nothing else running: the bench writes a flow/state
// (best effort) at 90 Hz, an echo process answers each with a control/command (reliable) that
// carries its arrival time. Counters: there (flow/state write -> echo), back (command write ->
// bench), both one way, in µs. The floor under each of the pipeline's hops.
int RunEcho(const std::string& profile, const std::string& vehicle, unsigned domain) {
  rt::Node node("latency_echo", BenchNodeOptions(vehicle, domain, profile, "controller"));
  auto pong = node.Advertise<msg::CommandPubSubType>(rt::topic::kControlCommand);
  msg::Command reply;
  auto ping = node.Subscribe<msg::FlowStatePubSubType>(
      rt::topic::kFlowState, [&](const msg::FlowState& s, const rt::SampleMeta&) {
        reply.stamp_ns(MonotonicNs());
        reply.source_stamp_ns(s.source_stamp_ns());
        pong->Publish(reply);
      });
  rt::WaitForShutdown();
  return 0;
}

// The reference hop: a minimal Fast DDS writer and listener pair, on Fast DDS's API alone.
// Default QoS but best effort, keep last 1 and no data-sharing, the shared-memory transport
// only (as the shm profile); a ping of the flow/state type one way, a pong of the command type
// back.
namespace dds = eprosima::fastdds::dds;

class MinimalPair final : public dds::DataReaderListener {
 public:
  using OnSample = std::function<void(const void* sample)>;
  MinimalPair(unsigned domain, const std::string& vehicle, dds::TopicDataType* out_type,
              std::string_view out_topic, dds::TopicDataType* in_type,
              std::string_view in_topic, void* in_sample, OnSample on_sample)
      : in_sample_(in_sample), on_sample_(std::move(on_sample)) {
    dds::DomainParticipantQos qos;
    qos.transport().use_builtin_transports = false;
    qos.transport().user_transports.push_back(
        std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
    participant_ = dds::DomainParticipantFactory::get_instance()->create_participant(domain, qos);
    if (participant_ == nullptr) throw std::runtime_error("reference: no participant");
    dds::TypeSupport(out_type).register_type(participant_);
    dds::TypeSupport(in_type).register_type(participant_);
    dds::Topic* out = participant_->create_topic(rt::DdsTopicName(vehicle, out_topic),
                                                 out_type->getName(), dds::TOPIC_QOS_DEFAULT);
    dds::Topic* in = participant_->create_topic(rt::DdsTopicName(vehicle, in_topic),
                                                in_type->getName(), dds::TOPIC_QOS_DEFAULT);
    dds::DataWriterQos wq = dds::DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind = dds::BEST_EFFORT_RELIABILITY_QOS;
    wq.history().depth = 1;
    wq.data_sharing().off();  // through the SHM transport, as FlowINDI's flow and command topics
    dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
    rq.reliability().kind = dds::BEST_EFFORT_RELIABILITY_QOS;
    rq.history().depth = 1;
    rq.data_sharing().off();
    writer_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT)
                  ->create_datawriter(out, wq);
    reader_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT)
                  ->create_datareader(in, rq, this);
    if (writer_ == nullptr || reader_ == nullptr) throw std::runtime_error("reference: no endpoint");
  }
  ~MinimalPair() override {
    reader_->set_listener(nullptr);
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
  MinimalPair(const MinimalPair&) = delete;
  MinimalPair& operator=(const MinimalPair&) = delete;

  void Write(void* sample) { writer_->write(sample); }
  bool Matched() {
    dds::PublicationMatchedStatus out;
    dds::SubscriptionMatchedStatus in;
    writer_->get_publication_matched_status(out);
    reader_->get_subscription_matched_status(in);
    return out.current_count > 0 && in.current_count > 0;
  }

 private:
  void on_data_available(dds::DataReader* reader) override {
    dds::SampleInfo info;
    while (reader->take_next_sample(in_sample_, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) on_sample_(in_sample_);
    }
  }

  void* in_sample_;
  OnSample on_sample_;
  dds::DomainParticipant* participant_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
};

int RunReferenceEcho(const std::string& vehicle, unsigned domain) {
  msg::FlowState ping;
  msg::Command pong;
  MinimalPair* pair_ptr = nullptr;
  MinimalPair pair(domain, vehicle, new msg::CommandPubSubType(), rt::topic::kControlCommand,
                   new msg::FlowStatePubSubType(), rt::topic::kFlowState, &ping,
                   [&](const void*) {
                     pong.stamp_ns(MonotonicNs());
                     pong.source_stamp_ns(ping.source_stamp_ns());
                     if (pair_ptr != nullptr) pair_ptr->Write(&pong);
                   });
  pair_ptr = &pair;
  rt::WaitForShutdown();
  pair_ptr = nullptr;
  return 0;
}

// The figures of BM_HopLatency/reference in this run, for the other hop cases' ratios.
struct HopFigures {
  bool measured = false;
  double there_p50_us = 0, there_p99_us = 0, back_p50_us = 0, back_p99_us = 0;
};
HopFigures g_reference_hop;

void BM_HopLatency(benchmark::State& state, const std::string& profile) {
  if (Interrupted(state)) return;
  constexpr int kPings = 3000;
  const bool reference = profile == "reference";
  const std::string vehicle = flowindi::testing::UniqueVehicle("hop_" + profile);
  const unsigned domain = flowindi::testing::UniqueDomain();
  if (rt::IsSecureProfile(profile)) BenchSecurityDir();  // before the echo starts
  // Both ends on the host's last CPU, as the one-core pipeline.
  const AffinityRestorer restore_affinity;
  const std::vector<unsigned> cpus{rt::ConfiguredCpus() - 1};
  RunOn(cpus);
  rt::Subprocess echo(
      rt::ProcessSpec{"/proc/self/exe",
                      {"--echo", profile, vehicle, std::to_string(domain)},
                      {},
                      "",
                      {},
                      cpus},
      [](const std::string& line, bool) { std::cerr << line << '\n'; });
  std::mutex mutex;
  TimeOf there, back;
  const auto on_pong = [&](const msg::Command& c) {
    const std::int64_t now = MonotonicNs();
    std::lock_guard<std::mutex> lock(mutex);
    there.emplace(c.source_stamp_ns(), c.stamp_ns());
    back.emplace(c.source_stamp_ns(), now);
  };
  std::unique_ptr<rt::Node> node;
  std::unique_ptr<rt::Publisher<msg::FlowStatePubSubType>> pub;
  std::unique_ptr<rt::Subscription<msg::CommandPubSubType>> sub;
  std::unique_ptr<MinimalPair> pair;
  msg::Command pong;
  if (reference) {
    pair = std::make_unique<MinimalPair>(
        domain, vehicle, new msg::FlowStatePubSubType(), rt::topic::kFlowState,
        new msg::CommandPubSubType(), rt::topic::kControlCommand, &pong,
        [&](const void* sample) { on_pong(*static_cast<const msg::Command*>(sample)); });
  } else {
    node = std::make_unique<rt::Node>("hop_bench", BenchNodeOptions(vehicle, domain, profile));
    pub = node->Advertise<msg::FlowStatePubSubType>(rt::topic::kFlowState);
    sub = node->Subscribe<msg::CommandPubSubType>(
        rt::topic::kControlCommand,
        [&](const msg::Command& c, const rt::SampleMeta&) { on_pong(c); });
  }
  bool up = false;
  if (reference) {
    for (int i = 0; i < 600 && !up; ++i) {
      up = pair->Matched();
      if (!up) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  } else {
    up = pub->WaitForReaders(1, 30.0) && sub->WaitForWriters(1, 30.0);
  }
  if (!up) {
    state.SkipWithError("echo did not come up");
    return;
  }
  std::vector<std::int64_t> sent;
  for (auto _ : state) {
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < kPings && !rt::ShutdownRequested(); ++i) {
      next += std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / kFps));
      std::this_thread::sleep_until(next);
      msg::FlowState s;
      const std::int64_t stamp = MonotonicNs();
      s.source_stamp_ns(stamp);
      if (reference) {
        pair->Write(&s);
      } else {
        pub->Publish(s);
      }
      if (i >= 90) sent.push_back(stamp);  // after 1 s of warm-up
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  echo.Stop(std::chrono::seconds(5));
  if (Interrupted(state)) return;
  std::lock_guard<std::mutex> lock(mutex);
  const Percentiles way_there = Summarize(sent, there);
  const Percentiles way_back = Summarize(sent, back, &there);
  state.counters["there_p50_us"] = way_there.p50_us;
  state.counters["there_p99_us"] = way_there.p99_us;
  state.counters["back_p50_us"] = way_back.p50_us;
  state.counters["back_p99_us"] = way_back.p99_us;
  state.counters["missing"] = static_cast<double>(sent.size() - way_back.count);
  if (reference) {
    g_reference_hop = {true, way_there.p50_us, way_there.p99_us, way_back.p50_us,
                       way_back.p99_us};
  } else if (g_reference_hop.measured) {
    const auto ratio = [](double value, double of) { return of > 0.0 ? value / of : 0.0; };
    state.counters["there_p50_ratio"] = ratio(way_there.p50_us, g_reference_hop.there_p50_us);
    state.counters["there_p99_ratio"] = ratio(way_there.p99_us, g_reference_hop.there_p99_us);
    state.counters["back_p50_ratio"] = ratio(way_back.p50_us, g_reference_hop.back_p50_us);
    state.counters["back_p99_ratio"] = ratio(way_back.p99_us, g_reference_hop.back_p99_us);
  }
}

// One process wakes another through a pipe, kFps times a second, and the other reports how long
// the wake-up took (the parent's stamp travels in the pipe). The forked child makes only
// async-signal-safe calls. Counters: p50_us, p99_us, max_us of the one-way wake-up.
void BM_WakeLatency(benchmark::State& state, bool same_core) {
  if (Interrupted(state)) return;
  constexpr int kWakes = 1000;
  const unsigned last = rt::ConfiguredCpus() - 1;
  if (!same_core && last == 0) {
    state.SkipWithError("one CPU only");
    return;
  }
  const AffinityRestorer restore_affinity;
  RunOn({last});
  int there[2] = {-1, -1}, back[2] = {-1, -1};
  const auto close_all = [&] {
    for (const int fd : {there[0], there[1], back[0], back[1]}) {
      if (fd >= 0) close(fd);
    }
  };
  if (pipe(there) != 0 || pipe(back) != 0) {
    close_all();
    state.SkipWithError("pipe failed");
    return;
  }
  const pid_t child = fork();
  if (child < 0) {
    close_all();
    state.SkipWithError("fork failed");
    return;
  }
  if (child == 0) {
    close(there[1]);  // the parent's ends: a closed pipe then ends the loop below
    close(back[0]);
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(same_core ? last : 0, &set);
    sched_setaffinity(0, sizeof set, &set);
    std::int64_t stamp = 0;
    while (read(there[0], &stamp, sizeof stamp) == static_cast<ssize_t>(sizeof stamp)) {
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      const std::int64_t waited = now.tv_sec * 1'000'000'000LL + now.tv_nsec - stamp;
      if (write(back[1], &waited, sizeof waited) != static_cast<ssize_t>(sizeof waited)) break;
    }
    _exit(0);
  }
  close(there[0]);
  close(back[1]);
  std::vector<std::int64_t> stamps;
  TimeOf woke;
  for (auto _ : state) {
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < kWakes && !rt::ShutdownRequested(); ++i) {
      next += std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / kFps));
      std::this_thread::sleep_until(next);
      const std::int64_t stamp = MonotonicNs();
      std::int64_t waited = 0;
      if (write(there[1], &stamp, sizeof stamp) != static_cast<ssize_t>(sizeof stamp) ||
          read(back[0], &waited, sizeof waited) != static_cast<ssize_t>(sizeof waited)) {
        break;
      }
      stamps.push_back(stamp);
      woke.emplace(stamp, stamp + waited);
    }
  }
  close(there[1]);
  close(back[0]);
  waitpid(child, nullptr, 0);
  if (Interrupted(state)) return;
  const Percentiles wake = Summarize(stamps, woke);
  state.counters["p50_us"] = wake.p50_us;
  state.counters["p99_us"] = wake.p99_us;
  state.counters["max_us"] = wake.max_us;
  state.counters["missing"] = static_cast<double>(kWakes - static_cast<int>(wake.count));
}

// Hands the core back and forth through two pipes `kHandOvers` times: the partner (another
// process or a thread, on the same core) reads a byte from `there` and writes it to `back`.
// Returns the mean time per hand-over, in µs.
constexpr int kHandOvers = 20000;
double HandOverUs(int there_write, int back_read) {
  const std::int64_t start = MonotonicNs();
  char byte = 0;
  for (int i = 0; i < kHandOvers / 2; ++i) {
    if (write(there_write, &byte, 1) != 1 || read(back_read, &byte, 1) != 1) return -1.0;
  }
  return static_cast<double>(MonotonicNs() - start) * 1e-3 / kHandOvers;
}
void EchoBytes(int there_read, int back_write) {
  char byte = 0;
  while (read(there_read, &byte, 1) == 1) {
    if (write(back_write, &byte, 1) != 1) break;
  }
}

void BM_SwitchCost(benchmark::State& state) {
  if (Interrupted(state)) return;
  constexpr int kSyscalls = 200000;
  const AffinityRestorer restore_affinity;
  RunOn({rt::ConfiguredCpus() - 1});
  for (auto _ : state) {
    const std::int64_t start = MonotonicNs();
    for (int i = 0; i < kSyscalls; ++i) syscall(SYS_getppid);
    state.counters["syscall_ns"] = static_cast<double>(MonotonicNs() - start) / kSyscalls;

    for (const bool threads : {false, true}) {
      int there[2] = {-1, -1}, back[2] = {-1, -1};
      if (pipe(there) != 0 || pipe(back) != 0) {
        for (const int fd : {there[0], there[1], back[0], back[1]}) {
          if (fd >= 0) close(fd);
        }
        state.SkipWithError("pipe failed");
        return;
      }
      double us = -1.0;
      if (threads) {
        // The echo thread inherits this thread's core.
        std::thread echo(EchoBytes, there[0], back[1]);
        us = HandOverUs(there[1], back[0]);
        close(there[1]);  // ends the echo's loop
        echo.join();
        close(there[0]);
        close(back[0]);
        close(back[1]);
      } else {
        const pid_t child = fork();
        if (child == 0) {  // only async-signal-safe calls from here; same core as the parent
          close(there[1]);
          close(back[0]);
          EchoBytes(there[0], back[1]);
          _exit(0);
        }
        close(there[0]);
        close(back[1]);
        if (child > 0) us = HandOverUs(there[1], back[0]);
        close(there[1]);
        close(back[0]);
        if (child > 0) waitpid(child, nullptr, 0);
      }
      if (us < 0.0) {
        state.SkipWithError(threads ? "thread hand-over failed" : "fork or hand-over failed");
        return;
      }
      state.counters[threads ? "thread_hop_us" : "process_hop_us"] = us;
    }
  }
}

// One thread spins on the pipeline's core, reading the clock; a gap between two reads longer
// than a read itself is time the core gave to something else.
void BM_RunGaps(benchmark::State& state) {
  if (Interrupted(state)) return;
  constexpr std::int64_t kRunNs = 10'000'000'000;
  constexpr std::int64_t kWindowNs = 1'000'000;  // the pipeline's budget
  constexpr std::int64_t kGapNs = 2'000;         // a clock read takes well under this
  const AffinityRestorer restore_affinity;
  RunOn({rt::ConfiguredCpus() - 1});
  std::vector<double> window_lost_us;
  window_lost_us.reserve(static_cast<std::size_t>(kRunNs / kWindowNs) + 1);
  std::int64_t lost_ns = 0, max_gap_ns = 0, gaps_over_20us = 0;
  for (auto _ : state) {
    const std::int64_t start = MonotonicNs();
    std::int64_t previous = start, window_end = start + kWindowNs, window_lost = 0;
    while (previous - start < kRunNs) {
      const std::int64_t now = MonotonicNs();
      const std::int64_t gap = now - previous;
      previous = now;
      if (gap > kGapNs) {
        lost_ns += gap;
        window_lost += gap;
        max_gap_ns = std::max(max_gap_ns, gap);
        gaps_over_20us += gap > 20'000 ? 1 : 0;
      }
      if (now >= window_end && rt::ShutdownRequested()) break;
      // A gap is charged to the window it ends in; one longer than a window fills the
      // windows it spans.
      while (now >= window_end) {
        window_lost_us.push_back(static_cast<double>(std::min(window_lost, kWindowNs)) * 1e-3);
        window_lost = std::max<std::int64_t>(0, window_lost - kWindowNs);
        window_end += kWindowNs;
      }
    }
    if (Interrupted(state)) return;
    const double run_s = static_cast<double>(previous - start) * 1e-9;
    state.counters["lost_pct"] = 100.0 * static_cast<double>(lost_ns) * 1e-9 / run_s;
    state.counters["gaps_per_s"] = static_cast<double>(gaps_over_20us) / run_s;
  }
  std::sort(window_lost_us.begin(), window_lost_us.end());
  state.counters["window_lost_p50_us"] = Quantile(window_lost_us, 0.5);
  state.counters["window_lost_p99_us"] = Quantile(window_lost_us, 0.99);
  state.counters["max_gap_us"] = static_cast<double>(max_gap_ns) * 1e-3;
}

// Every case runs once, for its wall-clock time: the figures are its counters.
void RegisterCases() {
  const auto once = [](benchmark::internal::Benchmark* b) {
    b->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
  };
  // secure: shm_udp with DDS Security, the plain case to compare it with.
  for (const char* profile : {"reference", "shm", "shm_udp", "udp", "secure"}) {
    once(benchmark::RegisterBenchmark((std::string("BM_HopLatency/") + profile).c_str(),
                                      BM_HopLatency, std::string(profile)));
  }
  for (const auto& [cores, same_core] :
       {std::pair<const char*, bool>{"one_core", true}, {"two_cores", false}}) {
    once(benchmark::RegisterBenchmark((std::string("BM_WakeLatency/") + cores).c_str(),
                                      BM_WakeLatency, same_core));
  }
  once(benchmark::RegisterBenchmark("BM_SwitchCost/one_core", BM_SwitchCost));
  once(benchmark::RegisterBenchmark("BM_RunGaps/one_core", BM_RunGaps));
  const std::pair<const char*, PipelineCase> pipelines[] = {
      {"shm/one_core", {"shm", true, false}},
      {"shm/composed", {"shm", true, false, false, true}},
      {"shm/any_core", {"shm", false, false}},
      {"shm_udp/one_core", {"shm_udp", true, false}},
      {"udp/one_core", {"udp", true, false}},
      {"secure/one_core", {"secure", true, false}},
      {"shm/one_core/breakdown", {"shm", true, true}},
      {"shm/one_core/bridge", {"shm", true, false, true}},
  };
  for (const auto& [name, run] : pipelines) {
    once(benchmark::RegisterBenchmark((std::string("BM_PipelineLatency/") + name).c_str(),
                                      BM_PipelineLatency, run));
  }
}

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  if (argc == 5 && std::string(argv[1]) == "--echo") {
    const auto domain = static_cast<unsigned>(std::stoul(argv[4]));
    if (std::string(argv[2]) == "reference") return RunReferenceEcho(argv[3], domain);
    return RunEcho(argv[2], argv[3], domain);
  }
  RegisterCases();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (rt::ShutdownRequested()) {
    std::cerr << "bench_latency: interrupted\n";
    return 1;
  }
  return 0;
}
