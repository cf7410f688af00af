#include "flowindi/runtime/security.h"

#include <sys/stat.h>

#include <array>
#include <ctime>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>
#include <openssl/x509v3.h>

#include "flowindi/runtime/config.h"

namespace flowindi::runtime {
namespace {

namespace fs = std::filesystem;

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
struct StoreFree {
  void operator()(X509_STORE* s) const { X509_STORE_free(s); }
};
struct StoreCtxFree {
  void operator()(X509_STORE_CTX* c) const { X509_STORE_CTX_free(c); }
};
struct Pkcs7Free {
  void operator()(PKCS7* p) const { PKCS7_free(p); }
};
using Bio = std::unique_ptr<BIO, BioFree>;
using Cert = std::unique_ptr<X509, X509Free>;
using Key = std::unique_ptr<EVP_PKEY, KeyFree>;
using Store = std::unique_ptr<X509_STORE, StoreFree>;

[[noreturn]] void Fail(const std::string& file, const std::string& reason) {
  throw ConfigError(file, 0, 0, "security: " + file + ": " + reason);
}

std::string OpenSslError() {
  const unsigned long code = ERR_get_error();
  ERR_clear_error();
  if (code == 0) return "unknown OpenSSL error";
  std::array<char, 256> text{};
  ERR_error_string_n(code, text.data(), text.size());
  return text.data();
}

Bio OpenFile(const std::string& file) {
  Bio bio(BIO_new_file(file.c_str(), "r"));
  if (!bio) Fail(file, "cannot be read");
  return bio;
}

Cert ReadCertificate(const std::string& file) {
  Bio bio = OpenFile(file);
  Cert cert(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
  if (!cert) Fail(file, "not a PEM certificate (" + OpenSslError() + ")");
  return cert;
}

std::string TimeText(const ASN1_TIME* t) {
  Bio mem(BIO_new(BIO_s_mem()));
  ASN1_TIME_print(mem.get(), t);
  char* data = nullptr;
  const long size = BIO_get_mem_data(mem.get(), &data);
  return std::string(data, static_cast<std::size_t>(size));
}

std::string NameText(const X509_NAME* name) {
  Bio mem(BIO_new(BIO_s_mem()));
  X509_NAME_print_ex(mem.get(), name, 0, XN_FLAG_RFC2253);
  char* data = nullptr;
  const long size = BIO_get_mem_data(mem.get(), &data);
  return std::string(data, static_cast<std::size_t>(size));
}

void CheckValidNow(const std::string& file, X509* cert) {
  if (X509_cmp_current_time(X509_get0_notAfter(cert)) <= 0) {
    Fail(file, "certificate expired on " + TimeText(X509_get0_notAfter(cert)));
  }
  if (X509_cmp_current_time(X509_get0_notBefore(cert)) > 0) {
    Fail(file, "certificate is not valid before " + TimeText(X509_get0_notBefore(cert)));
  }
}

Store StoreOf(X509* ca) {
  Store store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca);
  return store;
}

void CheckIssuedBy(const SecurityFiles& files, X509* cert, X509* ca) {
  Store store = StoreOf(ca);
  std::unique_ptr<X509_STORE_CTX, StoreCtxFree> ctx(X509_STORE_CTX_new());
  X509_STORE_CTX_init(ctx.get(), store.get(), cert, nullptr);
  if (X509_verify_cert(ctx.get()) == 1) return;
  const int error = X509_STORE_CTX_get_error(ctx.get());
  switch (error) {
    case X509_V_ERR_UNABLE_TO_GET_ISSUER_CERT_LOCALLY:
    case X509_V_ERR_UNABLE_TO_VERIFY_LEAF_SIGNATURE:
    case X509_V_ERR_CERT_SIGNATURE_FAILURE:
      Fail(files.certificate, "certificate was not issued by the identity CA " +
                                  files.identity_ca + " (its issuer is '" +
                                  NameText(X509_get_issuer_name(cert)) +
                                  "', a CA of another folder?)");
    default:
      Fail(files.certificate, std::string("certificate does not verify against ") +
                                  files.identity_ca + ": " +
                                  X509_verify_cert_error_string(error));
  }
}

void CheckPrivateKey(const SecurityFiles& files, X509* cert) {
  struct stat info {};
  if (::stat(files.private_key.c_str(), &info) != 0) Fail(files.private_key, "cannot be read");
  if ((info.st_mode & 077) != 0) {
    std::array<char, 8> mode{};
    std::snprintf(mode.data(), mode.size(), "%03o", info.st_mode & 0777);
    Fail(files.private_key, std::string("private key has mode ") + mode.data() +
                                ": others may read it; it must be 0600 (chmod 600)");
  }
  Bio bio = OpenFile(files.private_key);
  Key key(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
  if (!key) Fail(files.private_key, "not a PEM private key (" + OpenSslError() + ")");
  if (X509_check_private_key(cert, key.get()) != 1) {
    ERR_clear_error();
    Fail(files.private_key, "private key does not belong to the certificate " + files.certificate);
  }
}

// The signed document's content, once its S/MIME signature verified against the CA.
std::string VerifiedContent(const std::string& file, X509* ca, const std::string& ca_file) {
  Bio bio = OpenFile(file);
  BIO* detached = nullptr;
  std::unique_ptr<PKCS7, Pkcs7Free> p7(SMIME_read_PKCS7(bio.get(), &detached));
  Bio content_in(detached);
  if (!p7) Fail(file, "not an S/MIME signed document (" + OpenSslError() + ")");
  Store store = StoreOf(ca);
  X509_STORE_set_purpose(store.get(), X509_PURPOSE_ANY);
  Bio out(BIO_new(BIO_s_mem()));
  if (PKCS7_verify(p7.get(), nullptr, store.get(), content_in.get(), out.get(), PKCS7_TEXT) != 1) {
    Fail(file, "S/MIME signature does not verify against the permissions CA " + ca_file + " (" +
                   OpenSslError() + ")");
  }
  char* data = nullptr;
  const long size = BIO_get_mem_data(out.get(), &data);
  return std::string(data, static_cast<std::size_t>(size));
}

std::string Element(const std::string& xml, const std::string& name) {
  const std::string open = "<" + name + ">";
  const std::size_t begin = xml.find(open);
  if (begin == std::string::npos) return {};
  const std::size_t end = xml.find("</" + name + ">", begin);
  if (end == std::string::npos) return {};
  return xml.substr(begin + open.size(), end - begin - open.size());
}

void CheckGrant(const SecurityFiles& files, const std::string& permissions, X509* cert) {
  const std::string subject = Element(permissions, "subject_name");
  const std::string holder = NameText(X509_get_subject_name(cert));
  if (subject != holder) {
    Fail(files.permissions, "grants '" + subject + "', not the certificate's subject '" + holder +
                                "' (" + files.certificate + ")");
  }
  const std::string not_after = Element(permissions, "not_after");
  std::tm tm{};
  if (not_after.empty() || strptime(not_after.c_str(), "%Y-%m-%dT%H:%M:%S", &tm) == nullptr) {
    Fail(files.permissions, "grant has no readable validity/not_after");
  }
  if (timegm(&tm) <= std::time(nullptr)) {
    Fail(files.permissions, "grant expired on " + not_after + " UTC");
  }
}

}  // namespace

std::string SecurityRoleOf(std::string_view node_name, std::string_view explicit_role) {
  if (!explicit_role.empty()) return std::string(explicit_role);
  for (std::string_view role : {"vision", "estimator", "controller", "hal", "simulation",
                                "console", "recorder", "monitor"}) {
    if (node_name == role) return std::string(role);
  }
  if (node_name == "health_monitor" || node_name == "bridge") return "monitor";
  throw std::invalid_argument("node.security_role: node '" +
                              std::string(node_name) +
                              "' has no default security role; give one with --security-role");
}

SecurityFiles FindSecurityFiles(const std::string& dir, const std::string& role) {
  const fs::path root = fs::absolute(dir).lexically_normal();
  if (!fs::is_directory(root)) {
    throw ConfigError(dir, 0, 0,
                      "security: " + dir +
                          ": no such folder (make one with deploy/security/make-keys " + dir + ")");
  }
  SecurityFiles files;
  files.role = role;
  files.identity_ca = (root / "identity_ca.pem").string();
  files.permissions_ca = (root / "permissions_ca.pem").string();
  files.governance = (root / "governance.p7s").string();
  files.certificate = (root / role / "cert.pem").string();
  files.private_key = (root / role / "key.pem").string();
  files.permissions = (root / role / "permissions.p7s").string();
  for (const std::string* file : {&files.identity_ca, &files.permissions_ca, &files.governance,
                                  &files.certificate, &files.private_key, &files.permissions}) {
    if (!fs::is_regular_file(*file)) {
      Fail(*file, "missing (role '" + role + "'; deploy/security/make-keys --role " + role + " " +
                      dir + " makes it)");
    }
  }
  return files;
}

void CheckSecurityFiles(const SecurityFiles& files) {
  const Cert identity_ca = ReadCertificate(files.identity_ca);
  CheckValidNow(files.identity_ca, identity_ca.get());
  const Cert permissions_ca = ReadCertificate(files.permissions_ca);
  CheckValidNow(files.permissions_ca, permissions_ca.get());
  const Cert cert = ReadCertificate(files.certificate);
  CheckValidNow(files.certificate, cert.get());
  CheckIssuedBy(files, cert.get(), identity_ca.get());
  CheckPrivateKey(files, cert.get());
  VerifiedContent(files.governance, permissions_ca.get(), files.permissions_ca);
  const std::string permissions =
      VerifiedContent(files.permissions, permissions_ca.get(), files.permissions_ca);
  CheckGrant(files, permissions, cert.get());
}

void EnableSecurity(const SecurityFiles& files, eprosima::fastdds::dds::DomainParticipantQos* qos) {
  auto& properties = qos->properties().properties();
  const auto set = [&](const std::string& name, const std::string& value) {
    properties.emplace_back(name, value);
  };
  const std::string auth = "dds.sec.auth.builtin.PKI-DH.";
  const std::string access = "dds.sec.access.builtin.Access-Permissions.";
  set("dds.sec.auth.plugin", "builtin.PKI-DH");
  set(auth + "identity_ca", "file://" + files.identity_ca);
  set(auth + "identity_certificate", "file://" + files.certificate);
  set(auth + "private_key", "file://" + files.private_key);
  set("dds.sec.access.plugin", "builtin.Access-Permissions");
  set(access + "permissions_ca", "file://" + files.permissions_ca);
  set(access + "governance", "file://" + files.governance);
  set(access + "permissions", "file://" + files.permissions);
  set("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace flowindi::runtime
