// TLS for the phone page and its WebSocket (OpenSSL; docs/phone-protocol.md, "WebSocket transport"). Phones grant
// the camera only to secure pages, hence HTTPS; the protocol's own authentication (HMAC with the pre-shared key)
// does not depend on it. The certificate is the user's, or a self-signed one made on first start.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "uni_nav/phone/status.h"
#include "uni_nav/phone/websocket.h"

namespace uni_nav {
namespace phone {

/// Where the self-signed identity lives and what it was made for.
struct SelfSignedOptions {
  std::string dir;                        ///< created (0700) if missing; holds phone_web_cert.pem, phone_web_key.pem
  std::string common_name = "uni_nav phone receiver";
  std::vector<std::string> ip_addresses;  ///< subjectAltName IP entries (127.0.0.1 is always added)
  std::vector<std::string> dns_names;     ///< subjectAltName DNS entries
  int valid_days = 825;
};

struct CertificatePaths {
  std::string cert_file, key_file;
  bool generated = false;  ///< made now (else it existed)
};

/// Makes a self-signed ECDSA P-256 certificate and key under options.dir unless both files exist (the key 0600,
/// written to .partial files then renamed). kIoError naming the path when it cannot.
Status ensureSelfSignedCertificate(const SelfSignedOptions& options, CertificatePaths* out);

/// A server TLS context (TLS 1.2 or later) with one certificate and key.
class TlsServerContext {
 public:
  /// Loads a PEM certificate (chain) and its PEM private key; kInvalidArgument naming the file on any problem
  /// (unreadable, not PEM, key not matching the certificate).
  static Status create(const std::string& cert_file, const std::string& key_file,
                       std::shared_ptr<TlsServerContext>* out);
  ~TlsServerContext();
  /// "AB:CD:..." SHA-256 of the certificate (DER), what a phone's browser shows.
  const std::string& fingerprint() const { return fingerprint_; }
  /// A filter that runs one server-side TLS session over memory buffers.
  std::unique_ptr<StreamFilter> newSession() const;

 private:
  TlsServerContext() = default;
  struct Ctx;
  std::unique_ptr<Ctx> ctx_;
  std::string fingerprint_;
};

}  // namespace phone
}  // namespace uni_nav
