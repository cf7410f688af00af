#include "flowindi/runtime/participant.h"

#include <filesystem>
#include <stdexcept>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastrtps/utils/IPLocator.h>

#include "flowindi/runtime/config.h"
#include "flowindi/runtime/paths.h"

namespace flowindi::runtime {
namespace {

namespace dds = eprosima::fastdds::dds;

// GUID prefix of discovery server id 0, the one `fastdds discovery -i 0` uses and the
// ROS_DISCOVERY_SERVER convention assumes.
constexpr const char* kDiscoveryServerPrefix = "44.53.00.5f.45.50.52.4f.53.49.4d.41";

void UseDiscoveryServer(const DiscoveryServerAddress& server, dds::DomainParticipantQos* qos) {
  eprosima::fastdds::rtps::RemoteServerAttributes remote;
  remote.ReadguidPrefix(kDiscoveryServerPrefix);
  eprosima::fastrtps::rtps::Locator_t locator;
  std::string ip = server.address;
  if (!eprosima::fastrtps::rtps::IPLocator::isIPv4(ip)) {
    const auto resolved = eprosima::fastrtps::rtps::IPLocator::resolveNameDNS(ip);
    if (resolved.first.empty()) {
      throw std::invalid_argument("node.discovery_server: cannot resolve '" + ip + "'");
    }
    ip = *resolved.first.begin();
  }
  eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, ip);
  locator.port = server.port;
  remote.metatrafficUnicastLocatorList.push_back(locator);
  auto& discovery = qos->wire_protocol().builtin.discovery_config;
  discovery.discoveryProtocol = eprosima::fastrtps::rtps::DiscoveryProtocol_t::CLIENT;
  discovery.m_DiscoveryServers.push_back(remote);
}

}  // namespace

ProfileRef ResolveProfile(const std::string& profile) {
  ProfileRef ref;
  const bool is_path = profile.find('/') != std::string::npos ||
                       (profile.size() > 4 && profile.substr(profile.size() - 4) == ".xml");
  if (is_path) {
    ref.file = profile;
    ref.profile_name = "flowindi_participant";
  } else {
    ref.file = ShareFile("profiles/" + profile + ".xml");
    ref.profile_name = "flowindi_" + profile;
  }
  if (!std::filesystem::is_regular_file(ref.file)) {
    throw ConfigError(ref.file, 0, 0,
                      "node.profile '" + profile + "': no profile file " + ref.file +
                          " (known profiles: shm, shm_udp, udp, discovery_client)");
  }
  return ref;
}

DiscoveryServerAddress ParseDiscoveryServer(const std::string& text) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) {
    throw std::invalid_argument("node.discovery_server must be address:port, got '" + text + "'");
  }
  DiscoveryServerAddress out;
  out.address = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  std::size_t used = 0;
  unsigned long value = 0;
  try {
    value = std::stoul(port, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != port.size() || value == 0 || value > 65535) {
    throw std::invalid_argument("node.discovery_server port must be in [1, 65535], got '" + port +
                                "'");
  }
  out.port = static_cast<std::uint32_t>(value);
  return out;
}

Participant::Participant(const std::string& node_name, const flowindi::config::NodeOptions& options)
    : profile_(ResolveProfile(options.profile())) {
  dds::DomainParticipantFactory* factory = dds::DomainParticipantFactory::get_instance();
  if (factory->load_XML_profiles_file(profile_.file) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("Fast DDS rejected the profile file " + profile_.file);
  }
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(profile_.profile_name, qos) !=
      ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("no participant profile '" + profile_.profile_name + "' in " +
                             profile_.file);
  }
  qos.name(node_name);
  if (!options.discovery_server().empty()) {
    UseDiscoveryServer(ParseDiscoveryServer(options.discovery_server()), &qos);
  }
  participant_ = factory->create_participant(options.domain_id(), qos);
  if (participant_ == nullptr) {
    throw std::runtime_error("cannot create DDS participant '" + node_name + "' on domain " +
                             std::to_string(options.domain_id()) + " with " + profile_.file);
  }
  publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher_ == nullptr || subscriber_ == nullptr) {
    factory->delete_participant(participant_);
    throw std::runtime_error("cannot create DDS publisher/subscriber for '" + node_name + "'");
  }
}

Participant::~Participant() {
  // Endpoints first, then topics, then the participant: this releases the shared-memory
  // segments of data-sharing and the SHM transport.
  participant_->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

dds::Topic* Participant::GetTopic(const std::string& dds_topic_name, dds::TopicDataType* type) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto found = topics_.find(dds_topic_name);
  if (found != topics_.end()) {
    delete type;
    return found->second;
  }
  const std::string type_name = type->getName();
  if (types_.count(type_name) == 0) {
    dds::TypeSupport support(type);  // takes ownership
    if (support.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
      throw std::runtime_error("cannot register DDS type " + type_name);
    }
    types_.insert(type_name);
  } else {
    delete type;
  }
  dds::Topic* topic = participant_->create_topic(dds_topic_name, type_name, dds::TOPIC_QOS_DEFAULT);
  if (topic == nullptr) throw std::runtime_error("cannot create DDS topic " + dds_topic_name);
  topics_.emplace(dds_topic_name, topic);
  return topic;
}

dds::DataWriterQos Participant::WriterQos(const QosSettings& settings) const {
  dds::DataWriterQos qos = publisher_->get_default_datawriter_qos();
  publisher_->get_datawriter_qos_from_profile(profile_.profile_name + "_writer", qos);
  ApplyQos(settings, &qos);
  return qos;
}

dds::DataReaderQos Participant::ReaderQos(const QosSettings& settings) const {
  dds::DataReaderQos qos = subscriber_->get_default_datareader_qos();
  subscriber_->get_datareader_qos_from_profile(profile_.profile_name + "_reader", qos);
  ApplyQos(settings, &qos);
  return qos;
}

}  // namespace flowindi::runtime
