// DDS Security for a participant (DESIGN.md §9, "Secure"): the files of its role in a security
// folder made by deploy/security/make-keys, checked before Fast DDS sees them, and the
// properties that turn on the builtin plugins (DDS:Auth:PKI-DH, DDS:Access:Permissions,
// DDS:Crypto:AES-GCM-GMAC).
//
//   DIR/identity_ca.pem  DIR/permissions_ca.pem  DIR/governance.p7s
//   DIR/<role>/cert.pem  DIR/<role>/key.pem (0600)  DIR/<role>/permissions.p7s
#pragma once

#include <string>
#include <string_view>

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

namespace flowindi::runtime {

struct SecurityFiles {
  std::string role;
  std::string identity_ca;
  std::string permissions_ca;
  std::string governance;
  std::string certificate;
  std::string private_key;
  std::string permissions;
};

// The role a node's participant authenticates as: `explicit_role` if given, else the node's
// name when it is a role (vision, controller, ...), "monitor" for the read-only tools
// (health_monitor, bridge). Throws std::invalid_argument for a node with no default role.
std::string SecurityRoleOf(std::string_view node_name, std::string_view explicit_role);

// The files of `role` in `dir` (absolute paths). Throws ConfigError naming the first one that
// is missing.
SecurityFiles FindSecurityFiles(const std::string& dir, const std::string& role);

// Checks what Fast DDS would refuse, or accept when it should not, and says which file and why
// (ConfigError): certificates that do not parse, expired or not yet valid ones, an identity
// certificate not issued by the identity CA, a key that is readable by others or does not
// belong to the certificate, a governance or permissions document whose S/MIME signature does
// not verify against the permissions CA, a grant for another subject or past its validity.
void CheckSecurityFiles(const SecurityFiles& files);

// Turns on authentication, access control and encryption in a participant's QoS.
void EnableSecurity(const SecurityFiles& files, eprosima::fastdds::dds::DomainParticipantQos* qos);

}  // namespace flowindi::runtime
