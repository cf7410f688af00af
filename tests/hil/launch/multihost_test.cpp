// Multi-host hardware-in-the-loop (DESIGN.md §9): the whole simulated flight of
// deploy/launch/flight.pbtxt, run by flowindi_launch across three network namespaces made by
// deploy/netns/hosts.sh: the simulator on the simulation host (10.77.0.1), vision, estimator and
// controller on the vehicle (10.77.0.2), recorder, console and report on the ground station
// (10.77.0.3). The ground station's link is impaired (20 ms each way, 5 % loss each way, by the
// kernel-free link emulator flowindi_linkem), and a mission sent from the ground station changes
// the setpoint twice before it lands. Two deployments: the UDP profile with multicast
// discovery, and the discovery-server profile on a network that carries no multicast at all.
//
// Each case checks what the run left behind, not only exit codes: the launcher's log (every
// process in its host's namespace), the flight report (touchdown speed, height exponent), the
// recorder's CSV (the controller reported each new setpoint; every sample from the vehicle came
// over a link at least 20 ms long) and the emulator's counters (5 % of the frames dropped). Then
// it tears everything down and checks that no namespace, process, TAP device or shared-memory
// file is left. Where namespaces cannot be made (no root, no CAP_NET_ADMIN) it is skipped.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <sys/stat.h>

#include "flowindi/runtime/launch.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/Setpoint.h"
#include "flowindi_msgs/msg/Telemetry.h"
#include "test_support.h"

namespace {

namespace fs = std::filesystem;
namespace msg = flowindi_msgs::msg;
namespace rt = flowindi::runtime;
using flowindi::testing::Binary;
using flowindi::testing::ReadFile;
using flowindi::testing::RunCommand;

constexpr double kGsDelayMs = 20.0;  // one way, each direction
constexpr double kGsLoss = 0.05;     // per frame, each direction
constexpr const char* kVehicleAddress = "10.77.0.2";
constexpr const char* kDiscoveryPort = "11811";
constexpr double kLaunchTimeoutS = 420.0;  // a flight takes ~10 s here; CI may be much slower

// The ground station's mission: arm and hover, then two setpoint changes that the controller
// must report back (`wait setpoint`) before it lands at the paper's theta_z* = -0.2 rad/s: a slow
// descent, then a faster one. It ends at touchdown, well within the scenario's 45 s. The
// simulator holds frame 0 until the recorder's truth reader has matched; the idle seconds before
// arming leave the recorder's other readers time to match too, which across the impaired link
// can take a repair or two. The phases are timed on the console's copy of sim/clock, which
// arrives late and in bursts after repairs, so the controller may see a phase somewhat shorter.
constexpr double kSlowDescentRadps = -0.05;
constexpr double kFasterDescentRadps = -0.1;
constexpr double kLandDivergenceRadps = -0.2;
constexpr const char* kMission =
    R"(# hil: setpoint changes from the ground-station host, then a landing
wait link timeout 60
sleep 6
arm
wait armed timeout 30
hover
wait mode hover timeout 30
track 0 0 -0.05
wait setpoint timeout 30
wait mode track timeout 30
sleep 2
set z -0.1
wait setpoint timeout 30
sleep 2
land -0.2
wait setpoint timeout 30
wait mode land timeout 30
wait mode touchdown timeout 300
)";

// The discovery server as a host of its own would run it: UDP only. With Fast DDS's default
// transports it would also listen on shared memory, which network namespaces do not separate.
constexpr const char* kDiscoveryServerXml = R"(<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hil_server_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hil_discovery_server" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <discoveryProtocol>SERVER</discoveryProtocol>
          </discovery_config>
        </builtin>
        <userTransports>
          <transport_id>hil_server_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
)";

std::string HostsScript() {
  return flowindi::testing::SourceDir() + "/deploy/netns/hosts.sh";
}

std::string Base36(unsigned long value) {
  const char* digits = "0123456789abcdefghijklmnopqrstuvwxyz";
  std::string out;
  do {
    out.insert(out.begin(), digits[value % 36]);
    value /= 36;
  } while (value != 0);
  return out;
}

std::string Tail(const std::string& text, std::size_t lines) {
  std::size_t at = text.size();
  for (std::size_t n = 0; n <= lines && at != std::string::npos && at > 0; ++n) {
    at = text.rfind('\n', at - 1);
  }
  return at == std::string::npos ? text : text.substr(at + 1);
}

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// One exported topic (flowindi_report's csv/<topic>.csv): plain comma-separated numbers and
// names, a header row.
struct Csv {
  std::map<std::string, std::size_t> column;
  std::vector<std::vector<std::string>> rows;
  double At(std::size_t row, const std::string& name) const {
    return std::stod(rows[row].at(column.at(name)));
  }
};

Csv ReadCsv(const std::string& path) {
  Csv csv;
  std::ifstream in(path);
  std::string line;
  const auto split = [](const std::string& text) {
    std::vector<std::string> cells;
    std::stringstream stream(text);
    std::string cell;
    while (std::getline(stream, cell, ',')) cells.push_back(cell);
    return cells;
  };
  if (!std::getline(in, line)) return csv;
  const std::vector<std::string> header = split(line);
  for (std::size_t i = 0; i < header.size(); ++i) csv.column[header[i]] = i;
  while (std::getline(in, line)) {
    if (!line.empty()) csv.rows.push_back(split(line));
  }
  return csv;
}

// Latency of a topic's samples at the recorder: receive time minus the writer's source
// timestamp, both CLOCK_REALTIME of this one machine.
struct Latency {
  double min_ms = 0.0;
  double median_ms = 0.0;
  std::size_t samples = 0;
};

Latency LatencyOf(const Csv& csv) {
  std::vector<double> ms;
  for (std::size_t r = 0; r < csv.rows.size(); ++r) {
    ms.push_back((csv.At(r, "receive_time_ns") - csv.At(r, "source_timestamp_ns")) * 1e-6);
  }
  Latency out;
  out.samples = ms.size();
  if (ms.empty()) return out;
  std::sort(ms.begin(), ms.end());
  out.min_ms = ms.front();
  out.median_ms = ms[ms.size() / 2];
  return out;
}

// The true height above the surface (sim/truth) when the controller first reported `mode`;
// NaN if it never did or the truth does not reach that time.
double TrueHeightAtFirst(const Csv& telemetry, double mode, const Csv& truth) {
  double stamp_ns = -1.0;
  for (std::size_t r = 0; r < telemetry.rows.size() && stamp_ns < 0.0; ++r) {
    if (telemetry.At(r, "mode") == mode) stamp_ns = telemetry.At(r, "stamp_ns");
  }
  for (std::size_t r = 0; r < truth.rows.size() && stamp_ns >= 0.0; ++r) {
    if (truth.At(r, "stamp_ns") >= stamp_ns) return truth.At(r, "height_above_surface_m");
  }
  return std::nan("");
}

std::vector<std::string> Namespaces() {
  const auto list = RunCommand("ip", {"netns", "list"}, 30.0);
  std::vector<std::string> names;
  std::stringstream lines(list.out);
  std::string line;
  while (std::getline(lines, line)) {
    const std::string name = line.substr(0, line.find(' '));
    if (!name.empty()) names.push_back(name);
  }
  return names;
}

std::string PidsIn(const std::string& netns) {
  std::string pids = RunCommand("ip", {"netns", "pids", netns}, 30.0).out;
  pids.erase(std::remove(pids.begin(), pids.end(), '\n'), pids.end());
  return pids;
}

// Selects the processes of the given network namespaces (by their /run/netns/<name>).
flowindi::testing::ShmWatch::Selector InNamespaces(const std::vector<std::string>& namespaces) {
  std::set<ino_t> inodes;
  for (const std::string& name : namespaces) {
    struct stat info {};
    if (stat(("/run/netns/" + name).c_str(), &info) == 0) inodes.insert(info.st_ino);
  }
  return [inodes](const fs::path& proc_dir) {
    struct stat netns {};
    return stat((proc_dir / "ns/net").c_str(), &netns) == 0 && inodes.count(netns.st_ino) != 0;
  };
}

// A "linkem: <a>-><b> received=N dropped=M forwarded=K" line of `hosts.sh down`.
struct LinkDirection {
  std::string name;
  double received = 0.0;
  double dropped = 0.0;
};

std::vector<LinkDirection> LinkCounters(const std::string& down_output) {
  std::vector<LinkDirection> out;
  const std::regex pattern(R"(linkem: (\S+->\S+) received=(\d+) dropped=(\d+))");
  for (auto it = std::sregex_iterator(down_output.begin(), down_output.end(), pattern);
       it != std::sregex_iterator(); ++it) {
    out.push_back({(*it)[1], std::stod((*it)[2]), std::stod((*it)[3])});
  }
  return out;
}

class MultiHost : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto check = RunCommand(HostsScript(), {"check"}, 30.0);
    if (check.exit_status != 0) {
      GTEST_SKIP() << "network namespaces cannot be made here, so the multi-host test cannot "
                      "run (it needs root, or CAP_SYS_ADMIN and CAP_NET_ADMIN): "
                   << check.out << check.err;
    }
    // <= 6 characters, unique among the test processes running now.
    prefix_ = "h" + Base36(static_cast<unsigned long>(getpid()));
    vehicle_ = flowindi::testing::UniqueVehicle("hil");
    domain_ = std::to_string(flowindi::testing::UniqueDomain());
    mission_ = dir_.WriteFile("mission.console", kMission);
  }

  void TearDown() override {
    if (prefix_.empty()) return;  // skipped
    TakeDownHosts();
    if (HasFailure()) {
      // The flight's log, report and CSV, for the failure's diagnosis.
      const fs::path kept =
          fs::temp_directory_path() /
          ("flowindi_hil_failed_" +
           std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
           prefix_);
      std::error_code error;
      fs::remove_all(kept, error);
      fs::copy(dir_.path(), kept, fs::copy_options::recursive, error);
      std::cout << "kept the failed run in " << kept.string() << std::endl;
    }
  }

  std::string Host(const std::string& role) const { return prefix_ + role; }

  void BringUpHosts(bool multicast) {
    std::vector<std::string> args = {"up",
                                     prefix_,
                                     "--gs-delay-ms",
                                     std::to_string(kGsDelayMs),
                                     "--gs-loss",
                                     std::to_string(kGsLoss),
                                     "--linkem",
                                     Binary("flowindi_linkem")};
    if (!multicast) args.push_back("--no-multicast");
    hosts_up_ = true;  // a half-made setup is taken down too
    const auto up = RunCommand(HostsScript(), args, 60.0);
    ASSERT_EQ(up.exit_status, 0) << up.out << up.err;
    ASSERT_NE(up.out.find("hosts up: " + Host("sim") + "=10.77.0.1"), std::string::npos) << up.out;
    shm_watch_ = std::make_unique<flowindi::testing::ShmWatch>(
        InNamespaces({Host("sim"), Host("veh"), Host("gs"), Host("hub")}));
  }

  // Stops what the test started in the namespaces, checks nothing else runs there, takes the
  // hosts down and checks that nothing of them is left. Safe to call twice.
  void TakeDownHosts() {
    if (discovery_server_) {
      // SIGINT is the server's clean shutdown (it removes its shared memory); SIGTERM is not.
      discovery_server_->Signal(SIGINT);
      const std::optional<int> status = discovery_server_->Wait(std::chrono::seconds(10));
      EXPECT_EQ(status, std::optional<int>(0)) << discovery_output_.Get();
      discovery_server_->Stop(std::chrono::seconds(1));
      discovery_server_.reset();
    }
    if (!hosts_up_) return;
    hosts_up_ = false;
    std::set<std::string> shm_used;
    if (shm_watch_) {
      shm_watch_->Sample();
      shm_used = shm_watch_->seen();
      shm_watch_.reset();
    }
    for (const std::string role : {"sim", "veh", "gs", "hub"}) {
      EXPECT_EQ(PidsIn(Host(role)), "") << "processes left in namespace " << Host(role);
    }
    const auto down = RunCommand(HostsScript(), {"down", prefix_}, 60.0);
    EXPECT_EQ(down.exit_status, 0) << down.out << down.err;
    down_output_ = down.out;
    for (const std::string& name : Namespaces()) {
      EXPECT_NE(name.rfind(prefix_, 0), 0u) << "namespace " << name << " is left";
    }
    EXPECT_TRUE(flowindi::testing::ProcessesWith("--tap-a " + Host("gsa")).empty())
        << "the link emulator is still running";
    EXPECT_TRUE(flowindi::testing::ProcessesWith(vehicle_).empty())
        << "a process of vehicle " << vehicle_ << " is left";
    EXPECT_FALSE(fs::exists("/run/flowindi-linkem-" + prefix_ + ".pid"));
    EXPECT_FALSE(fs::exists("/run/flowindi-linkem-" + prefix_ + ".log"));
    EXPECT_FALSE(fs::exists("/sys/class/net/" + Host("gsa")));
    EXPECT_FALSE(fs::exists("/sys/class/net/" + Host("gsb")));
    // Shared memory: of the files the test's processes used, none may be left unused (it is
    // removed here if it is, and reported). Files of other processes on the machine are theirs.
    std::set<std::string> not_ours;
    for (const std::string& name : rt::FastDdsShmFiles()) {
      if (shm_used.count(name) == 0) not_ours.insert(name);
    }
    const std::vector<std::string> orphans = rt::RemoveOrphanedShm(not_ours);
    EXPECT_TRUE(orphans.empty()) << orphans.size() << " Fast DDS shm files left, e.g. "
                                 << (orphans.empty() ? "" : orphans.front());
    shm_used_ = shm_used;
  }

  void StartDiscoveryServer() {
    rt::ProcessSpec spec;
    spec.wrapper = {"ip", "netns", "exec", Host("veh")};
    // What `fastdds discovery` runs (Debian's fastdds-tools, deploy/bootstrap.sh), started
    // directly: the Python wrapper would SIGKILL it on SIGINT after 0.25 s.
    spec.executable = "fast-discovery-server";
    spec.args = {"-i", "0",
                 "-l", kVehicleAddress,
                 "-p", kDiscoveryPort,
                 "-x", dir_.WriteFile("discovery_server.xml", kDiscoveryServerXml)};
    discovery_server_ = std::make_unique<rt::Subprocess>(spec, discovery_output_.Handler());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (discovery_output_.Get().find("Server is running") == std::string::npos) {
      ASSERT_TRUE(discovery_server_->Running())
          << "the discovery server ended: " << discovery_output_.Get();
      ASSERT_LT(std::chrono::steady_clock::now(), deadline)
          << "the discovery server did not start: " << discovery_output_.Get();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    const std::string banner = discovery_output_.Get();
    ASSERT_NE(banner.find("Participant Type:   SERVER"), std::string::npos) << banner;
    ASSERT_NE(banner.find(std::string("UDPv4:[") + kVehicleAddress + "]:" + kDiscoveryPort),
              std::string::npos)
        << banner;
  }

  // Records what crosses the ground station's interface (flowindi_wire_capture, a raw packet
  // socket in its namespace) until StopCapture(), which returns the bytes of every frame.
  void StartCapture() {
    rt::ProcessSpec spec;
    spec.wrapper = {"ip", "netns", "exec", Host("gs")};
    spec.executable = Binary("flowindi_wire_capture");
    spec.args = {"--interface", "eth0", "--out", dir_.path() + "/gs_wire.bin"};
    capture_ = std::make_unique<rt::Subprocess>(spec, capture_output_.Handler());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (capture_output_.Get().find("capturing eth0") == std::string::npos) {
      ASSERT_TRUE(capture_->Running()) << capture_output_.Get();
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << capture_output_.Get();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  std::string StopCapture() {
    if (!capture_) return {};
    capture_->Signal(SIGTERM);
    EXPECT_EQ(capture_->Wait(std::chrono::seconds(10)), std::optional<int>(0))
        << capture_output_.Get();
    capture_->Stop(std::chrono::seconds(1));
    capture_.reset();
    return ReadFile(dir_.path() + "/gs_wire.bin");
  }
  // What of a setpoint or telemetry shows in plaintext on the wire: the vehicle's name in a
  // topic name (discovery, samples), the console's source id, and the bytes of theta_z* = -0.05
  // rad/s (a double in the setpoint and in every telemetry sample of that phase). The name in
  // a permissions document does not count: DDS Security's handshake carries each participant's
  // signed permissions in clear, and they name the topics it may use ("<topic>rt/<vehicle>/").
  std::vector<std::string> PlaintextSeen(const std::string& wire) const {
    std::vector<std::string> seen;
    const std::string granted = "<topic>rt/";
    for (std::size_t at = wire.find(vehicle_); at != std::string::npos;
         at = wire.find(vehicle_, at + 1)) {
      if (at < granted.size() || wire.compare(at - granted.size(), granted.size(), granted) != 0) {
        seen.push_back("vehicle name " + vehicle_ + " outside a permissions document");
        break;
      }
    }
    if (wire.find("console-") != std::string::npos) seen.push_back("setpoint source console-");
    const double slow = kSlowDescentRadps;
    if (wire.find(std::string(reinterpret_cast<const char*>(&slow), sizeof(slow))) !=
        std::string::npos) {
      seen.push_back("theta_z* -0.05 as a double");
    }
    return seen;
  }

  // Runs flight.pbtxt with each host role in its namespace; returns the launcher's output.
  flowindi::testing::CommandResult Fly(const std::string& profile,
                                       const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"flight",
                                     "--output",
                                     out_dir(),
                                     "--vehicle",
                                     vehicle_,
                                     "--domain",
                                     domain_,
                                     "--profile",
                                     profile,
                                     "--netns",
                                     "simulation=" + Host("sim"),
                                     "--netns",
                                     "vehicle=" + Host("veh"),
                                     "--netns",
                                     "ground_station=" + Host("gs"),
                                     "--set",
                                     "mission=" + mission_,
                                     // the mission waits for the link before its first setpoint
                                     "--set",
                                     "wait_for_setpoint=false"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto run = RunCommand(Binary("flowindi_launch"), args, kLaunchTimeoutS);
    std::ofstream(dir_.path() + "/launch.log") << run.out << run.err;
    return run;
  }

  std::string out_dir() const { return dir_.path() + "/flight"; }

  // Everything one flight across the hosts must show.
  void ExpectLandedWithSetpointChanges(const flowindi::testing::CommandResult& run,
                                       const std::string& case_name) {
    const std::string log = run.out + run.err;
    ASSERT_FALSE(run.timed_out) << "no end within " << kLaunchTimeoutS << " s\n" << Tail(log, 60);
    EXPECT_EQ(run.exit_status, 0) << Tail(log, 80);
    EXPECT_NE(log.find("launch done status=0"), std::string::npos) << Tail(log, 30);
    // The landing ended in touchdown, not in the controller's failsafe.
    std::string mode_changes;
    const std::regex mode_change("controller mode_change from=[a-z]+ to=[a-z]+");
    for (auto it = std::sregex_iterator(log.begin(), log.end(), mode_change);
         it != std::sregex_iterator(); ++it) {
      mode_changes += it->str() + "\n";
    }
    EXPECT_EQ(Count(mode_changes, "to=failsafe"), 0u) << mode_changes;
    EXPECT_EQ(Count(mode_changes, "from=land to=touchdown"), 1u) << mode_changes;

    // Every process ran on its host: the launcher wrapped it for that host's namespace.
    const std::map<std::string, std::string> host_of = {
        {"simulation", "sim"}, {"controller", "veh"}, {"estimator", "veh"}, {"vision", "veh"},
        {"recorder", "gs"},    {"console", "gs"},     {"report", "gs"}};
    for (const auto& [process, host] : host_of) {
      const std::regex started("start process=" + process +
                               " role=[a-z_]+ command=\"ip netns exec " + Host(host) + " ");
      EXPECT_TRUE(std::regex_search(log, started)) << process << " did not run in " << Host(host);
    }

    // The console's three setpoint changes were each reported back by the controller.
    EXPECT_EQ(Count(log, "wait setpoint: reached"), 3u) << Tail(log, 80);
    EXPECT_EQ(Count(log, "wait mode touchdown: reached"), 1u) << Tail(log, 80);

    // The flight report: one landing, soft, height decaying with theta_z*/c_z.
    const std::string report = ReadFile(out_dir() + "/report/report.txt");
    ASSERT_FALSE(report.empty()) << "no report.txt\n" << Tail(log, 40);
    std::smatch touchdown;
    ASSERT_TRUE(std::regex_search(
        report, touchdown,
        std::regex(
            R"(touchdown at t = ([0-9.]+) s \([0-9.]+ s after the start\), speed ([0-9.]+) m/s \[truth impact speed\])")))
        << report;
    std::smatch exponent;
    ASSERT_TRUE(std::regex_search(
        report, exponent,
        std::regex(
            R"(Landing 1: theta_z\* = -0\.200 rad/s[^\n]*\n(?:[^\n]*\n)*?[^\n]*height exponent ([-0-9.]+) 1/s vs theta_z\*/c_z = -0\.2000 1/s: error ([0-9.]+) %)")))
        << report;
    EXPECT_EQ(Count(report, "Landing "), 1u) << report;
    const double touchdown_speed_mps = std::stod(touchdown[2]);
    const double exponent_error_percent = std::stod(exponent[2]);
    const Csv telemetry = ReadCsv(out_dir() + "/report/csv/control_telemetry.csv");
    ASSERT_GT(telemetry.rows.size(), 500u);
    // The impact speed is mostly the fall after the controller's low-height shutdown: the true
    // height when it switched to touchdown says why a landing was hard.
    const double shutdown_height_m =
        TrueHeightAtFirst(telemetry, msg::CONTROLLER_MODE_TOUCHDOWN,
                          ReadCsv(out_dir() + "/report/csv/sim_truth.csv"));
    EXPECT_LT(touchdown_speed_mps, 1.0)
        << "the controller shut down at a true height of " << shutdown_height_m << " m\n"
        << report;
    EXPECT_LT(exponent_error_percent, 15.0) << report;

    // The controller's own telemetry (published on the vehicle, recorded on the ground station)
    // carries each setpoint in the mode the console asked for, in the order it was sent.
    struct Expected {
      double theta_z_radps;
      double mode;
      std::size_t rows = 0;
      double first_stamp_s = -1.0;
    };
    std::vector<Expected> expected = {
        {kSlowDescentRadps, msg::CONTROLLER_MODE_TRACK},
        {kFasterDescentRadps, msg::CONTROLLER_MODE_TRACK},
        {kLandDivergenceRadps, msg::CONTROLLER_MODE_LAND},
    };
    for (std::size_t r = 0; r < telemetry.rows.size(); ++r) {
      for (Expected& e : expected) {
        if (telemetry.At(r, "setpoint_radps_0") == 0.0 &&
            telemetry.At(r, "setpoint_radps_1") == 0.0 &&
            std::abs(telemetry.At(r, "setpoint_radps_2") - e.theta_z_radps) < 1e-9 &&
            telemetry.At(r, "mode") == e.mode) {
          if (e.rows++ == 0) e.first_stamp_s = telemetry.At(r, "stamp_ns") * 1e-9;
        }
      }
    }
    const double first_recorded_s = telemetry.At(0, "stamp_ns") * 1e-9;
    for (const Expected& e : expected) {
      // 2 s of simulated time at the camera's rate is some 180 steps; fewer reach the recorder
      // (telemetry is best effort, and the phase may be shorter at the controller, see kMission).
      EXPECT_GT(e.rows, 30u) << "theta_z* = " << e.theta_z_radps << " in mode " << e.mode
                             << "; the recorder's first telemetry is of t = " << first_recorded_s
                             << " s";
    }
    EXPECT_LT(expected[0].first_stamp_s, expected[1].first_stamp_s);
    EXPECT_LT(expected[1].first_stamp_s, expected[2].first_stamp_s);
    // The recorder's own copy of the setpoints: reliable and durable with depth 1, so it holds
    // at least the latest one, the landing, as the console sent it (earlier ones may have been
    // replaced before a late-matched or busy recorder acknowledged them).
    const Csv setpoints = ReadCsv(out_dir() + "/report/csv/control_setpoint.csv");
    ASSERT_GE(setpoints.rows.size(), 1u);
    const std::size_t last = setpoints.rows.size() - 1;
    EXPECT_EQ(setpoints.At(last, "flow_radps_2"), kLandDivergenceRadps);
    EXPECT_EQ(setpoints.At(last, "mode_request"), msg::MODE_REQUEST_LAND);
    EXPECT_EQ(setpoints.rows[last].at(setpoints.column.at("source")).rfind("console", 0), 0u);

    // Whatever came from the vehicle and the simulation host crossed the impaired link.
    const Latency from_vehicle = LatencyOf(telemetry);
    const Latency from_simulation = LatencyOf(ReadCsv(out_dir() + "/report/csv/sim_clock.csv"));
    for (const Latency& latency : {from_vehicle, from_simulation}) {
      EXPECT_GE(latency.min_ms, kGsDelayMs - 0.5);
      EXPECT_LT(latency.median_ms, 10.0 * kGsDelayMs);
    }

    TakeDownHosts();
    // No sample took a shortcut through shared memory, which the namespaces do not separate:
    // every one crossed the network.
    EXPECT_TRUE(shm_used_.empty()) << "processes of the run used shared memory, e.g. "
                                   << (shm_used_.empty() ? "" : *shm_used_.begin());
    const std::vector<LinkDirection> link = LinkCounters(down_output_);
    ASSERT_EQ(link.size(), 2u) << down_output_;
    for (const LinkDirection& direction : link) {
      ASSERT_GT(direction.received, 1000.0) << direction.name;
      const double loss = direction.dropped / direction.received;
      EXPECT_GT(loss, kGsLoss - 0.02) << direction.name;
      EXPECT_LT(loss, kGsLoss + 0.02) << direction.name;
    }

    std::ostringstream figures;
    figures << std::fixed << std::setprecision(3) << case_name << ": touchdown speed "
            << touchdown_speed_mps << " m/s, height exponent " << exponent[1] << " 1/s (error "
            << exponent_error_percent << " %), true height at the controller's touchdown "
            << shutdown_height_m << " m, recorder from t = " << first_recorded_s
            << " s, setpoint rows slow/faster/land " << expected[0].rows << "/" << expected[1].rows
            << "/" << expected[2].rows << ", gs link latency from vehicle min/median "
            << from_vehicle.min_ms << "/" << from_vehicle.median_ms << " ms";
    for (const LinkDirection& direction : link) {
      figures << ", " << direction.name << " dropped " << direction.dropped << "/"
              << direction.received;
    }
    std::cout << "[ FIGURES  ] " << figures.str() << std::endl;
    RecordProperty("figures", figures.str());
  }

  flowindi::testing::TempDir dir_{"flowindi_hil"};
  std::string prefix_;
  std::string vehicle_;
  std::string domain_;
  std::string mission_;
  bool hosts_up_ = false;
  std::string down_output_;
  std::unique_ptr<flowindi::testing::ShmWatch> shm_watch_;
  std::set<std::string> shm_used_;  // by the test's processes, known after TakeDownHosts()
  std::unique_ptr<rt::Subprocess> discovery_server_;
  flowindi::testing::CapturedOutput discovery_output_;
  std::unique_ptr<rt::Subprocess> capture_;
  flowindi::testing::CapturedOutput capture_output_;
};

// GIVEN three hosts on one network with multicast, the ground station 20 ms / 5 % away
// WHEN the flight runs across them on the UDP profile (multicast discovery)
// THEN it lands softly at the commanded divergence and every setpoint change arrives
TEST_F(MultiHost, UdpProfileLandsAndSetpointChangesArriveOverTheImpairedLink) {
  ASSERT_NO_FATAL_FAILURE(BringUpHosts(/*multicast=*/true));
  ASSERT_NO_FATAL_FAILURE(StartCapture());
  const auto run = Fly("udp", {});
  const std::string wire = StopCapture();
  ExpectLandedWithSetpointChanges(run, "udp");
  // AND, on this plain profile, the capture shows the setpoints and telemetry in plaintext:
  // what the secure case below must not show
  EXPECT_EQ(PlaintextSeen(wire).size(), 3u) << wire.size() << " bytes captured";
}

// GIVEN the same three hosts and impaired ground-station link, and a security folder
// WHEN the flight runs on the secure_udp profile (every node authenticated with its role's
//      certificate, every RTPS message encrypted), the ground station's wire captured
// THEN it lands with every setpoint change, and no setpoint or telemetry byte is in plaintext
TEST_F(MultiHost, SecureProfileLandsOverTheImpairedLinkWithNothingInPlaintext) {
  ASSERT_NO_FATAL_FAILURE(BringUpHosts(/*multicast=*/true));
  const std::string keys = dir_.path() + "/keys";
  const auto made = RunCommand(flowindi::testing::SourceDir() + "/deploy/security/make-keys",
                               {"--vehicle", vehicle_, "--domain", domain_, keys}, 120.0);
  ASSERT_EQ(made.exit_status, 0) << made.err;
  ASSERT_NO_FATAL_FAILURE(StartCapture());
  const auto run = Fly("secure_udp", {"--security-dir", keys});
  const std::string wire = StopCapture();
  ExpectLandedWithSetpointChanges(run, "secure_udp");
  EXPECT_GT(wire.size(), 100000u);
  const std::vector<std::string> seen = PlaintextSeen(wire);
  EXPECT_TRUE(seen.empty()) << "in plaintext on the wire: " << seen.front();
}

// GIVEN three hosts on a network that carries no multicast, the ground station 20 ms / 5 % away
// WHEN multicast discovery is tried, and then the flight runs on the discovery-server profile
//      with the server on the vehicle
// THEN multicast discovery finds nothing, and the flight lands with every setpoint change
TEST_F(MultiHost, DiscoveryServerProfileLandsWhereMulticastCannotDiscover) {
  ASSERT_NO_FATAL_FAILURE(BringUpHosts(/*multicast=*/false));
  {
    // Multicast discovery alone cannot join the vehicle and the ground station here.
    flowindi::testing::CapturedOutput publisher_output;
    rt::ProcessSpec publisher;
    publisher.wrapper = {"ip", "netns", "exec", Host("veh")};
    publisher.executable = Binary("flowindi_test_peer");
    publisher.args = {"--role",    "pub",    "--topic",  "truth", "--count",   "20",
                      "--vehicle", vehicle_, "--domain", domain_, "--profile", "udp"};
    rt::Subprocess pub(publisher, publisher_output.Handler());
    const auto sub =
        RunCommand("ip",
                   {"netns", "exec", Host("gs"), Binary("flowindi_test_peer"), "--role", "sub",
                    "--topic", "truth", "--count", "20", "--timeout", "4", "--vehicle", vehicle_,
                    "--domain", domain_, "--profile", "udp"},
                   60.0);
    EXPECT_EQ(sub.exit_status, 1) << "multicast discovery crossed a network without multicast\n"
                                  << sub.out << sub.err;
    pub.Stop();
  }
  ASSERT_NO_FATAL_FAILURE(StartDiscoveryServer());
  const std::string server = std::string(kVehicleAddress) + ":" + kDiscoveryPort;
  const auto run = Fly("discovery_client", {"--discovery-server", server});
  const std::string log = run.out + run.err;
  for (const std::string process : {"simulation", "controller", "console", "recorder"}) {
    EXPECT_TRUE(std::regex_search(log, std::regex("start process=" + process +
                                                  " [^\n]*--profile discovery_client "
                                                  "--discovery-server " +
                                                  server)))
        << process << " was not told the discovery server";
  }
  ExpectLandedWithSetpointChanges(run, "discovery_client");
}

}  // namespace
