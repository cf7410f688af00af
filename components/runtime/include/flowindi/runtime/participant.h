// A DDS participant created from one of the project's Fast DDS XML profiles
// (deploy/profiles/*.xml), with one publisher, one subscriber and a cache of topics and types.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include <atomic>
#include <cstdint>

#include <fastdds/dds/core/status/IncompatibleQosStatus.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>

#include "flowindi/config/node.pb.h"
#include "flowindi/runtime/logging.h"
#include "flowindi/runtime/qos.h"

namespace flowindi::runtime {

struct ProfileRef {
  std::string file;          // XML file to load
  std::string profile_name;  // participant profile in it; writer/reader: <name>_writer/_reader
};

// Maps NodeOptions.profile to a file: a bare name ("udp") is share/flowindi/profiles/<name>.xml,
// anything with a '/' or ending in ".xml" is a path whose profiles are "flowindi_participant".
// Throws ConfigError if the file does not exist.
ProfileRef ResolveProfile(const std::string& profile);

// True for the profiles that carry DDS Security (secure, secure_udp): they need a security folder.
bool IsSecureProfile(const std::string& profile);

// Parses "address:port" (IPv4 literal or host name) of a discovery server. Throws
// std::invalid_argument with a message naming the option.
struct DiscoveryServerAddress {
  std::string address;
  std::uint32_t port = 0;
};
DiscoveryServerAddress ParseDiscoveryServer(const std::string& text);

// The name of a QoS policy as DDS names it ("RELIABILITY", "DURABILITY", "OWNERSHIP", ...).
std::string QosPolicyName(eprosima::fastdds::dds::QosPolicyId_t id);

class Participant final : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  // Throws std::runtime_error if Fast DDS refuses the profile or the participant.
  Participant(const std::string& node_name, const flowindi::config::NodeOptions& options);
  ~Participant() override;
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  eprosima::fastdds::dds::DomainParticipant* get() const { return participant_; }
  eprosima::fastdds::dds::Publisher* publisher() const { return publisher_; }
  eprosima::fastdds::dds::Subscriber* subscriber() const { return subscriber_; }
  const ProfileRef& profile() const { return profile_; }
  // The security role it authenticates as; empty without DDS Security.
  const std::string& security_role() const { return security_role_; }

  // Registers the type once and creates (or returns) the topic. Thread-safe.
  eprosima::fastdds::dds::Topic* GetTopic(const std::string& dds_topic_name,
                                          eprosima::fastdds::dds::TopicDataType* type);

  // An endpoint of this participant was refused a match for its QoS (offered: a writer,
  // requested: a reader). Logged (event "incompatible_qos": topic, policy, the remote
  // endpoint last discovered on the topic) and counted; called from DDS threads.
  void OnIncompatibleQos(const std::string& dds_topic, bool offered,
                         const eprosima::fastdds::dds::IncompatibleQosStatus& status);
  std::uint64_t incompatible_qos_events() const { return incompatible_qos_.load(); }

  // QoS of the profile's writer/reader with the preset applied on top.
  eprosima::fastdds::dds::DataWriterQos WriterQos(const QosSettings& settings) const;
  eprosima::fastdds::dds::DataReaderQos ReaderQos(const QosSettings& settings) const;

 private:
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;
  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override;

  ProfileRef profile_;
  std::string security_role_;
  Logger logger_;
  std::atomic<std::uint64_t> incompatible_qos_{0};
  std::mutex discovered_mutex_;
  // Topic -> GUID of the remote writer / reader last discovered on it.
  std::map<std::string, std::string> discovered_writers_;
  std::map<std::string, std::string> discovered_readers_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  std::set<std::string> types_;
};

}  // namespace flowindi::runtime
