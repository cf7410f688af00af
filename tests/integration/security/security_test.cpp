// DDS Security with real processes (DESIGN.md §9, "Secure"; README "Security"): the keys of
// deploy/security/make-keys, the secure profile on every node, what a participant without a
// certificate or with another role's certificate can do, a secure flight that lands, and the
// folders a node must refuse to start with.
#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/FlowRawPubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/TelemetryPubSubTypes.h"
#include "flowindi_msgs/msg/TruthPubSubTypes.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

namespace fs = std::filesystem;
namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;

std::string MakeKeys() {
  return SourceDir() + "/deploy/security/make-keys";
}

// One key folder for the whole suite, on this test's vehicle and domain.
class Security : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    keys_ = new TempDir("flowindi_keys");
    const CommandResult made =
        RunCommand(MakeKeys(), {"--vehicle", Vehicle(), "--domain",
                                std::to_string(UniqueDomain()), Keys()}, 120);
    ASSERT_EQ(made.exit_status, 0) << made.out << made.err;
  }
  static void TearDownTestSuite() {
    delete keys_;
    keys_ = nullptr;
  }
  static std::string Keys() { return keys_->path() + "/keys"; }
  static std::string Vehicle() { return UniqueVehicle("sec"); }

  static config::NodeOptions SecureOptions(const std::string& role) {
    config::NodeOptions options = TestNodeOptions("sec", "secure");
    options.set_vehicle(Vehicle());
    options.set_security_dir(Keys());
    options.set_security_role(role);
    options.set_health_period_s(0.2);
    return options;
  }
  static std::vector<std::string> Bus(const std::string& keys = Keys()) {
    return {"--vehicle", Vehicle(), "--domain", std::to_string(UniqueDomain()), "--profile",
            "secure", "--security-dir", keys};
  }
  static rt::ProcessSpec Controller(const std::string& keys = Keys()) {
    rt::ProcessSpec spec;
    spec.executable = Binary("flowindi_controller");
    spec.args = {"--config", SourceDir() + "/deploy/config/controller_paper_ideal.pbtxt"};
    const std::vector<std::string> bus = Bus(keys);
    spec.args.insert(spec.args.end(), bus.begin(), bus.end());
    return spec;
  }

  static TempDir* keys_;
};
TempDir* Security::keys_ = nullptr;

// The controller's health as a secure monitor reads it.
class ControllerHealth {
 public:
  explicit ControllerHealth(rt::Node* monitor)
      : sub_(monitor->Subscribe<msg::HealthPubSubType>(
            rt::topic::kHealth, [this](const msg::Health& h, const rt::SampleMeta&) {
              if (std::string(h.node().data()) != "controller") return;
              messages_in_.store(h.messages_in());
              samples_.fetch_add(1);
            })) {}
  bool WaitForSamples(std::uint64_t n, double timeout_s) const {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (samples_.load() < n) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return true;
  }
  std::uint64_t samples() const { return samples_.load(); }
  std::uint64_t messages_in() const { return messages_in_.load(); }

 private:
  std::atomic<std::uint64_t> samples_{0};
  std::atomic<std::uint64_t> messages_in_{0};
  std::unique_ptr<rt::Subscription<msg::HealthPubSubType>> sub_;
};

TEST_F(Security, MakeKeysCheckAcceptsTheFolderItMade) {
  // GIVEN the folder make-keys made  WHEN it is checked  THEN every role is valid
  const CommandResult check = RunCommand(MakeKeys(), {"--check", Keys()});
  EXPECT_EQ(check.exit_status, 0) << check.err;
  EXPECT_NE(check.out.find("valid (8 roles)"), std::string::npos) << check.out;
  // AND every private key is 0600, every role has its three files
  for (const char* role : {"vision", "estimator", "controller", "hal", "simulation", "console",
                           "recorder", "monitor"}) {
    struct stat info {};
    ASSERT_EQ(::stat((Keys() + "/" + role + "/key.pem").c_str(), &info), 0) << role;
    EXPECT_EQ(info.st_mode & 0777, 0600u) << role;
    EXPECT_TRUE(fs::is_regular_file(Keys() + "/" + role + "/cert.pem")) << role;
    EXPECT_TRUE(fs::is_regular_file(Keys() + "/" + role + "/permissions.p7s")) << role;
  }
}

TEST_F(Security, ParticipantWithoutCertificateSeesNothingAndCommandsNothing) {
  // GIVEN a secure controller, and a secure monitor reading its health
  CapturedOutput controller_out;
  rt::Subprocess controller(Controller(), controller_out.Handler());
  rt::Node monitor("monitor", SecureOptions("monitor"));
  ControllerHealth health(&monitor);
  ASSERT_TRUE(health.WaitForSamples(3, 30.0)) << controller_out.Get();

  // WHEN a participant without a certificate, on the same vehicle and domain, reads the
  // controller's health and telemetry and sends arm setpoints for 3 s
  {
    config::NodeOptions plain = TestNodeOptions("sec", "shm_udp");
    plain.set_vehicle(Vehicle());
    rt::Node intruder("intruder", plain);
    std::atomic<int> seen{0};
    auto health_sub = intruder.Subscribe<msg::HealthPubSubType>(
        rt::topic::kHealth, [&](const msg::Health& h, const rt::SampleMeta&) {
          if (std::string(h.node().data()) != "intruder") ++seen;
        });
    auto telemetry_sub = intruder.Subscribe<msg::TelemetryPubSubType>(
        rt::topic::kControlTelemetry, [&](const msg::Telemetry&, const rt::SampleMeta&) { ++seen; });
    auto setpoint = intruder.Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint);
    msg::Setpoint arm;
    arm.mode_request(msg::MODE_REQUEST_ARM);
    for (int i = 0; i < 30; ++i) {
      arm.sequence_number(static_cast<std::uint64_t>(i));
      setpoint->Publish(arm);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    // THEN it matched nothing but its own health writer, and received nothing
    EXPECT_EQ(setpoint->matched_readers(), 0);
    EXPECT_EQ(health_sub->matched_writers(), 1);
    EXPECT_EQ(telemetry_sub->matched_writers(), 0);
    EXPECT_EQ(seen.load(), 0);
  }
  // AND the controller received none of its setpoints (its health counts what it took in)
  const std::uint64_t after_intruder = health.samples();
  ASSERT_TRUE(health.WaitForSamples(after_intruder + 2, 10.0));
  EXPECT_EQ(health.messages_in(), 0u) << controller_out.Get();

  // WHEN the console, with its certificate, arms the same controller
  std::vector<std::string> console_args = {"--execute", "arm"};
  const std::vector<std::string> bus = Bus();
  console_args.insert(console_args.end(), bus.begin(), bus.end());
  const CommandResult console = RunCommand(Binary("flowindi_console"), console_args, 60);
  // THEN it is taken in (the console waits for the controller's acknowledgment)
  EXPECT_EQ(console.exit_status, 0) << console.out << console.err;
  const std::uint64_t after_console = health.samples();
  ASSERT_TRUE(health.WaitForSamples(after_console + 2, 10.0));
  EXPECT_GE(health.messages_in(), 1u) << controller_out.Get();
  EXPECT_EQ(controller.Stop(), 0) << controller_out.Get();
}

TEST_F(Security, VisionCertificateCannotCommandNorReadOtherTopics) {
  // GIVEN a participant holding the vision role's valid certificate and permissions
  rt::Node vision("vision", SecureOptions("vision"));
  // THEN it may publish what the vision publishes
  EXPECT_NO_THROW(vision.Advertise<msg::FlowRawPubSubType>(rt::topic::kFlowRaw));
  // AND its writers of control/setpoint and control/command are refused
  EXPECT_THROW(vision.Advertise<msg::SetpointPubSubType>(rt::topic::kControlSetpoint),
               std::runtime_error);
  EXPECT_THROW(vision.Advertise<msg::CommandPubSubType>(rt::topic::kControlCommand),
               std::runtime_error);
  // AND so are its readers of topics its permissions leave out
  const auto ignore_telemetry = [](const msg::Telemetry&, const rt::SampleMeta&) {};
  EXPECT_THROW(
      vision.Subscribe<msg::TelemetryPubSubType>(rt::topic::kControlTelemetry, ignore_telemetry),
      std::runtime_error);
  const auto ignore_truth = [](const msg::Truth&, const rt::SampleMeta&) {};
  EXPECT_THROW(vision.Subscribe<msg::TruthPubSubType>(rt::topic::kSimTruth, ignore_truth),
               std::runtime_error);
}

TEST_F(Security, TheConsoleArmsAndLandsTheSimulatedVehicle) {
  // GIVEN the flight launch file on the secure profile, every node with its role's keys
  TempDir out("flowindi_secure_flight");
  const std::vector<std::string> args = {
      "flight", "--output", out.path(), "--vehicle", Vehicle(), "--domain",
      std::to_string(UniqueDomain()), "--profile", "secure", "--security-dir", Keys(),
      "--set", "scenario=paper_numerical"};
  // WHEN it flies the paper's numerical landing (the console arms, then lands)
  const CommandResult run = RunCommand(Binary("flowindi_launch"), args, 600);
  const std::string output = run.out + run.err;
  // THEN the flight meets its goals
  EXPECT_EQ(run.exit_status, 0) << output;
  const std::string report = ReadFile(out.path() + "/report/report.txt");
  EXPECT_NE(report.find("touchdown"), std::string::npos) << report;
  // AND every node ran authenticated, with its own role
  for (const char* role : {"simulation", "controller", "console", "recorder"}) {
    EXPECT_NE(output.find(std::string("security_role=") + role), std::string::npos)
        << role << "\n" << output;
  }
  EXPECT_EQ(output.find("security_role=none"), std::string::npos) << output;
}

TEST_F(Security, KillingThePrimaryConsoleHandsTheVehicleToTheBackup) {
  // GIVEN a secure controller, and a monitor reading control/setpoint with the controller's
  // QoS (exclusive ownership: it takes what the controller takes)
  CapturedOutput controller_out;
  rt::Subprocess controller(Controller(), controller_out.Handler());
  rt::Node monitor("monitor", SecureOptions("monitor"));
  ControllerHealth health(&monitor);
  std::mutex mutex;
  std::vector<std::pair<std::string, std::chrono::steady_clock::time_point>> taken;
  auto setpoints = monitor.Subscribe<msg::SetpointPubSubType>(
      rt::topic::kControlSetpoint, [&](const msg::Setpoint& s, const rt::SampleMeta&) {
        std::lock_guard<std::mutex> lock(mutex);
        taken.emplace_back(s.source().data(), std::chrono::steady_clock::now());
      });
  const auto taken_from = [&](const std::string& console) {
    std::lock_guard<std::mutex> lock(mutex);
    return std::count_if(taken.begin(), taken.end(),
                         [&](const auto& t) { return t.first == console; });
  };
  const auto wait_for = [&](const std::string& console, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (taken_from(console) == 0 && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return taken_from(console) > 0;
  };
  const auto console = [&](std::vector<std::string> args) {
    rt::ProcessSpec spec;
    spec.executable = Binary("flowindi_console");
    const std::vector<std::string> bus = Bus();
    args.insert(args.end(), bus.begin(), bus.end());
    spec.args = std::move(args);
    return spec;
  };
  // WHEN the primary console arms, and the backup console sends its own arm 2 s after it starts
  CapturedOutput primary_out;
  CapturedOutput backup_out;
  rt::Subprocess primary(console({"--console-id", "primary", "-e", "arm", "-e", "sleep 60"}),
                         primary_out.Handler());
  ASSERT_TRUE(wait_for("primary", 30.0)) << primary_out.Get();
  rt::Subprocess backup(
      console({"--console-id", "backup", "--backup", "-e", "sleep 2", "-e", "arm", "-e",
               "sleep 60"}),
      backup_out.Handler());
  std::this_thread::sleep_for(std::chrono::seconds(5));
  // THEN while the primary lives, the backup's setpoint never takes effect
  EXPECT_EQ(taken_from("backup"), 0) << backup_out.Get();
  const std::uint64_t samples_before = health.samples();
  ASSERT_TRUE(health.WaitForSamples(samples_before + 2, 10.0));
  EXPECT_EQ(health.messages_in(), 1u) << controller_out.Get();
  EXPECT_NE(backup_out.Get().find("console 'primary' holds the vehicle"), std::string::npos)
      << backup_out.Get();

  // WHEN the primary console dies without a word
  primary.Signal(SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  // THEN the backup's setpoint takes effect once the primary's console has been dropped: its
  // participant's 3 s lease, and half a second more for every reader to have dropped it
  ASSERT_TRUE(wait_for("backup", 10.0)) << backup_out.Get();
  std::chrono::steady_clock::time_point handed;
  {
    std::lock_guard<std::mutex> lock(mutex);
    handed = std::find_if(taken.begin(), taken.end(),
                          [](const auto& t) { return t.first == "backup"; })->second;
  }
  const double handover_s = std::chrono::duration<double>(handed - killed).count();
  std::cout << "[ FIGURES  ] handover to the backup " << handover_s << " s after the kill"
            << std::endl;
  EXPECT_GT(handover_s, 2.0);
  EXPECT_LT(handover_s, 5.0);
  // AND the controller took it: the primary's arm, then the backup's, sent again on each loss
  // it saw (the primary's liveliness, its removal); none of the backup's before the kill
  const std::uint64_t samples_after = health.samples();
  ASSERT_TRUE(health.WaitForSamples(samples_after + 3, 10.0));
  const std::string backup_log = backup_out.Get();
  std::uint64_t resent = 0;
  for (std::size_t at = 0; (at = backup_log.find("setpoint_resent", at)) != std::string::npos;
       ++at) {
    ++resent;
  }
  EXPECT_GE(health.messages_in(), 2u) << controller_out.Get();
  EXPECT_LE(health.messages_in(), 1u + resent) << controller_out.Get();
  EXPECT_NE(backup_out.Get().find("this console ('backup') holds the vehicle"), std::string::npos)
      << backup_out.Get();
  backup.Stop();
  EXPECT_EQ(controller.Stop(), 0) << controller_out.Get();
}

// A node given a spoiled folder refuses to start: exit 2, one line naming the file and why.
class SecurityRefusal : public Security {
 protected:
  // A copy of the suite's folder, to spoil.
  std::string CopyOfKeys() {
    const std::string copy = scratch_.path() + "/keys";
    fs::copy(Keys(), copy, fs::copy_options::recursive);
    return copy;
  }
  CommandResult StartController(const std::string& keys) {
    const rt::ProcessSpec spec = Controller(keys);
    return RunCommand(spec.executable, spec.args, 60);
  }
  TempDir scratch_{"flowindi_spoiled_keys"};
};

TEST_F(SecurityRefusal, PermissionsWhoseSignatureDoesNotVerify) {
  // GIVEN the controller's permissions, granted one more topic after they were signed
  const std::string keys = CopyOfKeys();
  const std::string file = keys + "/controller/permissions.p7s";
  std::string signed_text = ReadFile(file);
  const std::string granted = "rt/" + Vehicle() + "/control/telemetry";
  const std::size_t at = signed_text.find(granted);
  ASSERT_NE(at, std::string::npos);
  signed_text.replace(at, granted.size(), "rt/" + Vehicle() + "/control/setpoint");
  std::ofstream(file, std::ios::trunc) << signed_text;
  // WHEN the controller starts with it  THEN it refuses, naming the file and the reason
  const CommandResult run = StartController(keys);
  EXPECT_EQ(run.exit_status, 2) << run.err;
  EXPECT_NE(run.err.find(file), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("signature does not verify"), std::string::npos) << run.err;
}

TEST_F(SecurityRefusal, ExpiredCertificate) {
  // GIVEN the controller's certificate re-issued for 2020 only
  const std::string keys = CopyOfKeys();
  const CommandResult made = RunCommand(
      MakeKeys(), {"--role", "controller", "--vehicle", Vehicle(), "--domain",
                   std::to_string(UniqueDomain()), "--not-before", "20200101000000Z",
                   "--not-after", "20210101000000Z", keys});
  ASSERT_EQ(made.exit_status, 0) << made.err;
  // WHEN the controller starts with it  THEN it refuses, naming the certificate and its end
  const CommandResult run = StartController(keys);
  EXPECT_EQ(run.exit_status, 2) << run.err;
  EXPECT_NE(run.err.find(keys + "/controller/cert.pem"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("certificate expired on Jan  1 00:00:00 2021 GMT"), std::string::npos)
      << run.err;
}

TEST_F(SecurityRefusal, CertificateFromAnotherCa) {
  // GIVEN the controller's key, certificate and permissions from another folder's CAs
  const std::string keys = CopyOfKeys();
  const std::string other = scratch_.path() + "/other";
  const CommandResult made =
      RunCommand(MakeKeys(), {"--role", "controller", "--vehicle", Vehicle(), "--domain",
                              std::to_string(UniqueDomain()), other});
  ASSERT_EQ(made.exit_status, 0) << made.err;
  for (const char* file : {"cert.pem", "key.pem", "permissions.p7s"}) {
    fs::copy_file(other + "/controller/" + file, keys + "/controller/" + file,
                  fs::copy_options::overwrite_existing);
  }
  // WHEN the controller starts with it  THEN it refuses: not issued by this folder's CA
  const CommandResult run = StartController(keys);
  EXPECT_EQ(run.exit_status, 2) << run.err;
  EXPECT_NE(run.err.find(keys + "/controller/cert.pem"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("was not issued by the identity CA"), std::string::npos) << run.err;
  // AND make-keys --check says the same of the folder
  const CommandResult check = RunCommand(MakeKeys(), {"--check", keys});
  EXPECT_EQ(check.exit_status, 2);
  EXPECT_NE(check.err.find("controller/cert.pem: not issued by identity_ca.pem"),
            std::string::npos)
      << check.err;
}

}  // namespace
}  // namespace flowindi::testing
