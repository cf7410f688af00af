// A client whose QoS cannot match ours (built on another DDS implementation, or configured
// wrongly) is not refused silently: the node logs each incompatible-QoS event with the policy
// and the remote endpoint, and counts them on its health (README "Security").
#include <atomic>
#include <chrono>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "flowindi/runtime/node.h"
#include "flowindi/runtime/process.h"
#include "flowindi_msgs/msg/CommandPubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "test_support.h"

namespace flowindi::testing {
namespace {

namespace dds = eprosima::fastdds::dds;
namespace rt = flowindi::runtime;
namespace msg = flowindi_msgs::msg;

std::string GuidText(const eprosima::fastrtps::rtps::GUID_t& guid) {
  std::ostringstream out;
  out << guid;
  return out.str();
}

bool WaitUntil(const std::function<bool()>& done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

TEST(IncompatibleQos, TheControllerLogsAndCountsEachRefusedMatch) {
  // GIVEN a controller, and a client on its vehicle watching its health
  const std::string vehicle = UniqueVehicle("iqos");
  config::NodeOptions options = TestNodeOptions("iqos");
  options.set_vehicle(vehicle);
  CapturedOutput controller_out;
  rt::ProcessSpec spec;
  spec.executable = Binary("flowindi_controller");
  spec.args = {"--config",  SourceDir() + "/deploy/config/controller_paper_ideal.pbtxt",
               "--vehicle", vehicle,
               "--domain",  std::to_string(UniqueDomain())};
  rt::Subprocess controller(spec, controller_out.Handler());
  rt::Node client("client", options);
  std::atomic<std::uint32_t> counted{0};
  auto health = client.Subscribe<msg::HealthPubSubType>(
      rt::topic::kHealth, [&](const msg::Health& h, const rt::SampleMeta&) {
        if (std::string(h.node().data()) == "controller") counted.store(h.incompatible_qos());
      });
  ASSERT_TRUE(WaitUntil([&] { return health->matched_writers() > 0; }, 30.0));

  // WHEN the client offers a volatile setpoint writer (the controller requests transient
  // local), a best-effort one (it requests reliable), and requests the command with a deadline
  // shorter than offered
  rt::Participant& p = client.participant();
  dds::Topic* setpoint_topic =
      p.GetTopic(client.DdsTopic(rt::topic::kControlSetpoint), new msg::SetpointPubSubType());
  dds::DataWriterQos volatile_qos = p.WriterQos(rt::SettingsOf(rt::QosPreset::kSetpoint));
  volatile_qos.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  dds::DataWriter* volatile_writer = p.publisher()->create_datawriter(setpoint_topic, volatile_qos);
  ASSERT_NE(volatile_writer, nullptr);
  // One at a time: Fast DDS does not say which endpoint a refusal was about, the node names the
  // one it discovered last on the topic, so each is refused before the next one appears.
  ASSERT_TRUE(WaitUntil([&] { return counted.load() >= 1; }, 20.0)) << controller_out.Get();
  dds::DataWriterQos best_effort_qos = p.WriterQos(rt::SettingsOf(rt::QosPreset::kSetpoint));
  best_effort_qos.reliability().kind = dds::BEST_EFFORT_RELIABILITY_QOS;
  dds::DataWriter* best_effort_writer =
      p.publisher()->create_datawriter(setpoint_topic, best_effort_qos);
  ASSERT_NE(best_effort_writer, nullptr);
  ASSERT_TRUE(WaitUntil([&] { return counted.load() >= 2; }, 20.0)) << controller_out.Get();
  dds::Topic* command_topic =
      p.GetTopic(client.DdsTopic(rt::topic::kControlCommand), new msg::CommandPubSubType());
  dds::DataReaderQos impatient = p.ReaderQos(rt::SettingsOf(rt::QosPreset::kCommand));
  impatient.deadline().period = eprosima::fastrtps::Duration_t(0, 10'000'000);
  dds::DataReader* impatient_reader = p.subscriber()->create_datareader(command_topic, impatient);
  ASSERT_NE(impatient_reader, nullptr);

  // THEN the controller's health counts three refused matches
  EXPECT_TRUE(WaitUntil([&] { return counted.load() >= 3; }, 20.0)) << counted.load() << "\n"
                                                                    << controller_out.Get();
  // AND its log names each policy, the direction and the remote endpoint
  const std::string log = controller_out.Get();
  const std::string setpoint = client.DdsTopic(rt::topic::kControlSetpoint);
  EXPECT_NE(log.find("incompatible_qos direction=requested topic=" + setpoint +
                     " policy=DURABILITY remote_writer=" + GuidText(volatile_writer->guid())),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("incompatible_qos direction=requested topic=" + setpoint +
                     " policy=RELIABILITY remote_writer=" + GuidText(best_effort_writer->guid())),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("incompatible_qos direction=offered topic=" +
                     client.DdsTopic(rt::topic::kControlCommand) +
                     " policy=DEADLINE remote_reader=" + GuidText(impatient_reader->guid())),
            std::string::npos)
      << log;
  p.publisher()->delete_datawriter(volatile_writer);
  p.publisher()->delete_datawriter(best_effort_writer);
  p.subscriber()->delete_datareader(impatient_reader);
  EXPECT_EQ(controller.Stop(), 0) << log;
}

}  // namespace
}  // namespace flowindi::testing
