#include "flowindi/runtime/participant.h"

#include <filesystem>
#include <sstream>
#include <stdexcept>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastrtps/utils/IPLocator.h>

#include "flowindi/runtime/config.h"
#include "flowindi/runtime/paths.h"
#include "flowindi/runtime/security.h"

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
                          " (known profiles: shm, shm_udp, udp, discovery_client, secure, "
                          "secure_udp)");
  }
  return ref;
}

bool IsSecureProfile(const std::string& profile) {
  return profile == "secure" || profile == "secure_udp";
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

std::string QosPolicyName(dds::QosPolicyId_t id) {
  switch (id) {
    case dds::DURABILITY_QOS_POLICY_ID: return "DURABILITY";
    case dds::PRESENTATION_QOS_POLICY_ID: return "PRESENTATION";
    case dds::DEADLINE_QOS_POLICY_ID: return "DEADLINE";
    case dds::LATENCYBUDGET_QOS_POLICY_ID: return "LATENCY_BUDGET";
    case dds::OWNERSHIP_QOS_POLICY_ID: return "OWNERSHIP";
    case dds::LIVELINESS_QOS_POLICY_ID: return "LIVELINESS";
    case dds::RELIABILITY_QOS_POLICY_ID: return "RELIABILITY";
    case dds::DESTINATIONORDER_QOS_POLICY_ID: return "DESTINATION_ORDER";
    case dds::DATAREPRESENTATION_QOS_POLICY_ID: return "DATA_REPRESENTATION";
    case dds::DISABLEPOSITIVEACKS_QOS_POLICY_ID: return "DISABLE_POSITIVE_ACKS";
    default: return "policy " + std::to_string(static_cast<int>(id));
  }
}

namespace {
std::string GuidText(const eprosima::fastrtps::rtps::GUID_t& guid) {
  std::ostringstream out;
  out << guid;
  return out.str();
}
}  // namespace

Participant::Participant(const std::string& node_name, const flowindi::config::NodeOptions& options)
    : profile_(ResolveProfile(options.profile())), logger_(node_name) {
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
  if (node_name == "console") {
    // A console announces a short lease: when it dies, every reader of control/setpoint drops
    // its writer within 3 s, and the setpoint's exclusive ownership passes to the next console
    // (Fast DDS 2.9 passes it when the owning writer is removed, not when its liveliness is
    // lost). Six announcements a lease: a busy host does not lose a live console.
    auto& discovery = qos.wire_protocol().builtin.discovery_config;
    discovery.leaseDuration = eprosima::fastrtps::Duration_t(3, 0);
    discovery.leaseDuration_announcementperiod = eprosima::fastrtps::Duration_t(0, 500'000'000);
  }
  if (!options.discovery_server().empty()) {
    UseDiscoveryServer(ParseDiscoveryServer(options.discovery_server()), &qos);
  }
  if (!options.security_dir().empty()) {
    // Checked here, so that a bad file is refused with its name and the reason (exit 2), not
    // with Fast DDS's "cannot create participant".
    security_role_ = SecurityRoleOf(node_name, options.security_role());
    const SecurityFiles files = FindSecurityFiles(options.security_dir(), security_role_);
    CheckSecurityFiles(files);
    EnableSecurity(files, &qos);
  }
  // Only the discovery callbacks (which are not masked): every other status goes to the
  // endpoints' own listeners.
  participant_ = factory->create_participant(options.domain_id(), qos, this,
                                             dds::StatusMask::none());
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
  participant_->set_listener(nullptr);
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

void Participant::on_publisher_discovery(dds::DomainParticipant*,
                                         eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) {
  if (info.status != eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERED_WRITER) return;
  std::lock_guard<std::mutex> lock(discovered_mutex_);
  discovered_writers_[info.info.topicName().to_string()] = GuidText(info.info.guid());
}

void Participant::on_subscriber_discovery(dds::DomainParticipant*,
                                          eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) {
  if (info.status != eprosima::fastrtps::rtps::ReaderDiscoveryInfo::DISCOVERED_READER) return;
  std::lock_guard<std::mutex> lock(discovered_mutex_);
  discovered_readers_[info.info.topicName().to_string()] = GuidText(info.info.guid());
}

void Participant::OnIncompatibleQos(const std::string& dds_topic, bool offered,
                                    const dds::IncompatibleQosStatus& status) {
  incompatible_qos_.fetch_add(status.total_count_change > 0 ? status.total_count_change : 1);
  std::string remote = "not yet discovered";
  {
    std::lock_guard<std::mutex> lock(discovered_mutex_);
    const auto& seen = offered ? discovered_readers_ : discovered_writers_;
    const auto found = seen.find(dds_topic);
    if (found != seen.end()) remote = found->second;
  }
  logger_.Warn("incompatible_qos",
               {{"direction", offered ? "offered" : "requested"},
                {"topic", dds_topic},
                {"policy", QosPolicyName(status.last_policy_id)},
                {offered ? "remote_reader" : "remote_writer", remote},
                {"total", static_cast<std::uint64_t>(status.total_count)}});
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
