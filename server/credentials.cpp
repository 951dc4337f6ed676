#include "server/credentials.h"

#include <sstream>

#include <grpcpp/security/tls_certificate_provider.h>
#include <grpcpp/security/tls_credentials_options.h>

#include <fstream>

namespace cairn::server {
namespace {

Status Readable(const std::string& path, const char* key) {
  std::ifstream f(path);
  if (!f) return MakeError(std::string(key) + ": cannot read " + path);
  return Status::Ok();
}

}  // namespace

bool IsLoopbackAddress(const std::string& listen) {
  std::string host = listen;
  for (const char* scheme : {"ipv4:", "ipv6:"})
    if (host.rfind(scheme, 0) == 0) host = host.substr(5);
  if (!host.empty() && host.front() == '[')
    host = host.substr(1, host.find(']') - 1);  // [v6]:port
  else if (host.find(':') == host.rfind(':'))
    host = host.substr(0, host.rfind(':'));  // host:port (a bare v6 address has several ':')
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

Result<AuthConfig> MakeAuthConfig(const ServerConfig& c) {
  AuthConfig a;
  // "old.pem,new.pem": both verify during a key rotation.
  std::stringstream paths(c.auth_token_key);
  for (std::string path; std::getline(paths, path, ',');) {
    if (path.empty()) continue;
    auto key = LoadTokenKey(path);
    if (!key) return MakeError("auth_token_key: " + key.error());
    if (key->kind != TokenKey::Kind::kHmac && key->bytes.find("PRIVATE KEY") != std::string::npos)
      return MakeError("auth_token_key: " + path +
                       " is a private key; give the server the public key (openssl pkey -pubout)");
    a.keys.push_back(std::move(key).value());
  }
  a.enabled = !a.keys.empty() || !c.tls_client_ca.empty();
  a.check.issuer = c.auth_issuer;
  a.check.leeway_s = c.auth_leeway_s;
  a.rate_per_s = c.rate_limit_per_s;
  a.rate_burst = c.rate_limit_burst;
  return a;
}

Result<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const ServerConfig& c, const Authorizer& auth) {
  if (c.tls_cert.empty() != c.tls_key.empty()) return MakeError("tls_cert and tls_key go together; set both or none");
  if (c.tls_cert.empty()) {
    if (!c.tls_client_ca.empty()) return MakeError("tls_client_ca needs TLS: set tls_cert and tls_key too");
    if (!IsLoopbackAddress(c.listen) && !c.insecure_plaintext)
      return MakeError("listen " + c.listen +
                       " is not a loopback address and no TLS is configured: set tls_cert and tls_key, or "
                       "insecure_plaintext: true where the network is trusted (e.g. behind a mesh sidecar)");
    return grpc::InsecureServerCredentials();
  }
  for (const auto& [path, key] : {std::pair{c.tls_cert, "tls_cert"}, {c.tls_key, "tls_key"}})
    if (auto st = Readable(path, key); !st) return MakeError(st.error());
  if (!c.tls_client_ca.empty())
    if (auto st = Readable(c.tls_client_ca, "tls_client_ca"); !st) return MakeError(st.error());
  auto provider = std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
      c.tls_key, c.tls_cert, c.tls_client_ca, static_cast<unsigned>(c.tls_reload_s));
  grpc::experimental::TlsServerCredentialsOptions options(provider);
  options.watch_identity_key_cert_pairs();
  if (!c.tls_client_ca.empty()) {
    options.watch_root_certs();
    options.set_cert_request_type(GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  } else {
    options.set_cert_request_type(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  }
  auto creds = grpc::experimental::TlsServerCredentials(options);
  if (!creds) return MakeError("cannot make TLS credentials from tls_cert / tls_key");
  if (auto processor = auth.MakeProcessor()) creds->SetAuthMetadataProcessor(processor);
  return creds;
}

}  // namespace cairn::server
