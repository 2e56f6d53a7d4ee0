#include "uni_nav/phone/tls.h"

#include <fcntl.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace uni_nav {
namespace phone {

namespace {

std::string opensslError() {
  std::string out;
  unsigned long e;
  while ((e = ERR_get_error()) != 0) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof(buf));
    if (!out.empty()) out += "; ";
    out += buf;
  }
  return out.empty() ? "unknown OpenSSL error" : out;
}

bool fileExists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

Status makeDirs(const std::string& dir) {
  std::string cur;
  size_t pos = 0;
  while (pos <= dir.size()) {
    size_t next = dir.find('/', pos);
    if (next == std::string::npos) next = dir.size();
    cur = dir.substr(0, next);
    if (!cur.empty() && ::mkdir(cur.c_str(), 0700) != 0 && errno != EEXIST) {
      return Status(StatusCode::kIoError, "cannot create " + cur + ": " + std::strerror(errno));
    }
    pos = next + 1;
  }
  return Status::ok();
}

// Writes through `write` to path.partial (mode), then renames it to path.
template <typename F>
Status writeFileAtomically(const std::string& path, mode_t mode, F&& write) {
  const std::string partial = path + ".partial";
  ::unlink(partial.c_str());
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
  if (fd < 0) return Status(StatusCode::kIoError, "cannot create " + partial + ": " + std::strerror(errno));
  FILE* f = ::fdopen(fd, "w");
  if (!f) {
    ::close(fd);
    return Status(StatusCode::kIoError, "cannot open " + partial);
  }
  const bool ok = write(f);
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) {
    ::unlink(partial.c_str());
    return Status(StatusCode::kIoError, "cannot write " + partial + ": " + opensslError());
  }
  if (::rename(partial.c_str(), path.c_str()) != 0) {
    ::unlink(partial.c_str());
    return Status(StatusCode::kIoError, "cannot rename " + partial + ": " + std::strerror(errno));
  }
  return Status::ok();
}

// Server-side TLS over two memory BIOs: what the socket reads goes into `in_`, what TLS writes comes out of `out_`.
class TlsFilter : public StreamFilter {
 public:
  explicit TlsFilter(SSL_CTX* ctx) {
    ssl_ = SSL_new(ctx);
    BIO* in = BIO_new(BIO_s_mem());
    BIO* out = BIO_new(BIO_s_mem());
    BIO_set_mem_eof_return(in, -1);  // "no data yet", not EOF
    SSL_set_bio(ssl_, in, out);      // ssl_ owns both
    in_ = in;
    out_ = out;
    SSL_set_accept_state(ssl_);
  }
  ~TlsFilter() override { SSL_free(ssl_); }

  Status receive(const uint8_t* data, size_t size, std::vector<uint8_t>* app, std::vector<uint8_t>* wire) override {
    if (failed_) return Status(StatusCode::kMalformed, "TLS: session failed");
    if (size > 0 && BIO_write(in_, data, static_cast<int>(size)) != static_cast<int>(size)) {
      failed_ = true;
      return Status(StatusCode::kIoError, "TLS: buffer write failed");
    }
    Status result;
    if (!SSL_is_init_finished(ssl_)) {
      const int r = SSL_do_handshake(ssl_);
      if (r != 1) result = check(r, "handshake");
      if (result && SSL_is_init_finished(ssl_)) {
        for (const auto& m : held_) write(m.data(), m.size());
        held_.clear();
      }
    }
    uint8_t buf[16384];
    while (result && SSL_is_init_finished(ssl_)) {
      const int n = SSL_read(ssl_, buf, sizeof(buf));
      if (n > 0) {
        app->insert(app->end(), buf, buf + n);
        continue;
      }
      result = check(n, "read");
      break;
    }
    drain(wire);
    return result;
  }

  void send(const uint8_t* data, size_t size, std::vector<uint8_t>* wire) override {
    if (failed_ || shut_) return;
    if (!SSL_is_init_finished(ssl_)) {
      held_.emplace_back(data, data + size);
      return;
    }
    write(data, size);
    drain(wire);
  }

  void finish(const std::string&, std::vector<uint8_t>* wire) override {
    if (!failed_ && !shut_ && SSL_is_init_finished(ssl_)) {
      SSL_shutdown(ssl_);  // our close_notify; we do not wait for theirs
      drain(wire);
    }
    shut_ = true;
  }

  bool isOpen() const override { return !failed_ && !shut_ && SSL_is_init_finished(ssl_); }

 private:
  // The status for an SSL_* return r <= 0: ok when it only needs more input.
  Status check(int r, const char* what) {
    const int e = SSL_get_error(ssl_, r);
    if (e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE) {
      ERR_clear_error();
      return Status::ok();
    }
    if (e == SSL_ERROR_ZERO_RETURN) return Status(StatusCode::kClosed, "TLS: the peer closed (close_notify)");
    failed_ = true;
    return Status(StatusCode::kMalformed, std::string("TLS ") + what + " failed: " + opensslError());
  }

  void write(const uint8_t* data, size_t size) {
    // Memory BIOs grow: SSL_write writes everything at once.
    if (size > 0 && SSL_write(ssl_, data, static_cast<int>(size)) <= 0) {
      failed_ = true;
      ERR_clear_error();
    }
  }

  void drain(std::vector<uint8_t>* wire) {
    char* p = nullptr;
    const long n = BIO_get_mem_data(out_, &p);
    if (n > 0) {
      wire->insert(wire->end(), reinterpret_cast<uint8_t*>(p), reinterpret_cast<uint8_t*>(p) + n);
      (void)BIO_reset(out_);
    }
  }

  SSL* ssl_ = nullptr;
  BIO* in_ = nullptr;
  BIO* out_ = nullptr;
  bool failed_ = false;
  bool shut_ = false;
  std::vector<std::vector<uint8_t>> held_;
};

}  // namespace

struct TlsServerContext::Ctx {
  SSL_CTX* ctx = nullptr;
  ~Ctx() { SSL_CTX_free(ctx); }
};

TlsServerContext::~TlsServerContext() = default;

Status TlsServerContext::create(const std::string& cert_file, const std::string& key_file,
                                std::shared_ptr<TlsServerContext>* out) {
  ERR_clear_error();
  std::shared_ptr<TlsServerContext> t(new TlsServerContext());
  t->ctx_ = std::make_unique<Ctx>();
  t->ctx_->ctx = SSL_CTX_new(TLS_server_method());
  SSL_CTX* ctx = t->ctx_->ctx;
  if (!ctx) return Status(StatusCode::kIoError, "SSL_CTX_new: " + opensslError());
  SSL_CTX_set_min_proto_version(ctx, TLS1_2_VERSION);
  SSL_CTX_set_options(ctx, SSL_OP_NO_RENEGOTIATION);
  SSL_CTX_set_mode(ctx, SSL_MODE_RELEASE_BUFFERS);
  if (SSL_CTX_use_certificate_chain_file(ctx, cert_file.c_str()) != 1) {
    return Status(StatusCode::kInvalidArgument, "certificate " + cert_file + ": " + opensslError());
  }
  if (SSL_CTX_use_PrivateKey_file(ctx, key_file.c_str(), SSL_FILETYPE_PEM) != 1) {
    return Status(StatusCode::kInvalidArgument, "private key " + key_file + ": " + opensslError());
  }
  if (SSL_CTX_check_private_key(ctx) != 1) {
    return Status(StatusCode::kInvalidArgument,
                  "private key " + key_file + " does not match certificate " + cert_file + ": " + opensslError());
  }
  X509* cert = SSL_CTX_get0_certificate(ctx);
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int md_len = 0;
  if (!cert || X509_digest(cert, EVP_sha256(), md, &md_len) != 1) {
    return Status(StatusCode::kInvalidArgument, "certificate " + cert_file + ": no digest");
  }
  static const char hex[] = "0123456789ABCDEF";
  for (unsigned int i = 0; i < md_len; ++i) {
    if (i) t->fingerprint_ += ':';
    t->fingerprint_ += hex[md[i] >> 4];
    t->fingerprint_ += hex[md[i] & 15];
  }
  *out = std::move(t);
  return Status::ok();
}

std::unique_ptr<StreamFilter> TlsServerContext::newSession() const {
  return std::make_unique<TlsFilter>(ctx_->ctx);
}

Status ensureSelfSignedCertificate(const SelfSignedOptions& o, CertificatePaths* out) {
  out->cert_file = o.dir + "/phone_web_cert.pem";
  out->key_file = o.dir + "/phone_web_key.pem";
  out->generated = false;
  if (fileExists(out->cert_file) && fileExists(out->key_file)) return Status::ok();
  if (o.dir.empty()) return Status(StatusCode::kInvalidArgument, "no directory for the certificate");
  Status s = makeDirs(o.dir);
  if (!s) return s;
  ERR_clear_error();
  EVP_PKEY* key = EVP_EC_gen("P-256");
  if (!key) return Status(StatusCode::kIoError, "key generation failed: " + opensslError());
  X509* x = X509_new();
  bool ok = x != nullptr;
  if (ok) {
    X509_set_version(x, 2);
    uint8_t serial[16];
    ok = RAND_bytes(serial, sizeof(serial)) == 1;
    serial[0] &= 0x7F;  // positive
    BIGNUM* bn = BN_bin2bn(serial, sizeof(serial), nullptr);
    ok = ok && bn && BN_to_ASN1_INTEGER(bn, X509_get_serialNumber(x)) != nullptr;
    BN_free(bn);
    X509_gmtime_adj(X509_getm_notBefore(x), -3600);
    X509_gmtime_adj(X509_getm_notAfter(x), static_cast<long>(o.valid_days) * 86400);
    X509_set_pubkey(x, key);
    X509_NAME* name = X509_get_subject_name(x);
    X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8,
                               reinterpret_cast<const unsigned char*>(o.common_name.c_str()), -1, -1, 0);
    X509_set_issuer_name(x, name);
    std::string san = "IP:127.0.0.1";
    for (const auto& ip : o.ip_addresses)
      if (ip != "127.0.0.1") san += ",IP:" + ip;
    for (const auto& d : o.dns_names) san += ",DNS:" + d;
    X509V3_CTX v3;
    X509V3_set_ctx_nodb(&v3);
    X509V3_set_ctx(&v3, x, x, nullptr, nullptr, 0);
    for (const auto& [nid, value] : std::vector<std::pair<int, std::string>>{
             {NID_subject_alt_name, san},
             {NID_basic_constraints, "critical,CA:FALSE"},
             {NID_key_usage, "critical,digitalSignature"},
             {NID_ext_key_usage, "serverAuth"}}) {
      X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &v3, nid, value.c_str());
      ok = ok && ext && X509_add_ext(x, ext, -1) == 1;
      X509_EXTENSION_free(ext);
    }
    ok = ok && X509_sign(x, key, EVP_sha256()) > 0;
  }
  if (!ok) {
    X509_free(x);
    EVP_PKEY_free(key);
    return Status(StatusCode::kIoError, "certificate generation failed: " + opensslError());
  }
  s = writeFileAtomically(out->key_file, 0600, [&](FILE* f) {
    return PEM_write_PrivateKey(f, key, nullptr, nullptr, 0, nullptr, nullptr) == 1;
  });
  if (s) s = writeFileAtomically(out->cert_file, 0644, [&](FILE* f) { return PEM_write_X509(f, x) == 1; });
  X509_free(x);
  EVP_PKEY_free(key);
  if (s) out->generated = true;
  return s;
}

}  // namespace phone
}  // namespace uni_nav
