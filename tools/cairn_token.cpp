// cairn-token: signs a bearer token for cairn-server (a JWT with sub, role,
// iat, exp and optionally iss and sessions). The key is the HS256 secret file the server
// has as auth_token_key, or the issuer's PEM private key (RS256, or ES256
// for an "EC PRIVATE KEY") whose public key the server has.
//
//   cairn-token --key secret --subject rig-7 --role mapper --ttl-s 3600 > rig-7.token
//   cairn --token-file rig-7.token --tls-ca ca.pem --server maps.example:50051 sessions
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>

#include "server/auth.h"

int main(int argc, char** argv) {
  CLI::App app{"cairn-token: sign a bearer token (JWT) for cairn-server"};
  std::string key_path, subject, role_name = "vehicle", issuer, sessions;
  int64_t ttl_s = 3600, offset_s = 0;
  app.add_option("--key", key_path, "HS256 secret file, or PEM private key (RS256 / ES256)")->required();
  app.add_option("--subject", subject, "who the token is for (sub), e.g. a vehicle or rig id")->required();
  app.add_option("--role", role_name, "vehicle, mapper or admin")
      ->capture_default_str()
      ->check(CLI::IsMember({"vehicle", "mapper", "admin"}));
  app.add_option("--ttl-s", ttl_s, "lifetime, seconds")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--issuer", issuer, "issuer (iss), if the server requires one");
  app.add_option("--sessions", sessions,
                 "only these sessions may be written: comma-separated ids or prefixes ending in '*' (rig-7-*)");
  app.add_option("--issued-offset-s", offset_s, "shift the issue time (tests of expiry and clock skew)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  auto key = cairn::server::LoadTokenKey(key_path);
  if (!key) {
    std::fprintf(stderr, "cairn-token: %s\n", key.error().c_str());
    return 2;
  }
  auto token = cairn::server::SignToken(*key, subject, *cairn::server::ParseRole(role_name),
                                        std::chrono::system_clock::now() + std::chrono::seconds(offset_s),
                                        std::chrono::seconds(ttl_s), issuer, sessions);
  if (!token) {
    std::fprintf(stderr, "cairn-token: %s\n", token.error().c_str());
    return 1;
  }
  std::printf("%s\n", token->c_str());
  return 0;
}
