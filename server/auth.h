#pragma once
// Who may call what. A caller is known by a signed bearer token (a JWT in
// the `authorization: Bearer ...` header, HS256 with a shared secret or
// RS256/ES256 with the issuer's public key) or by its TLS client
// certificate (role in the subject's OU, identity in its CN). Roles nest:
// vehicle (queries and map reads) < mapper (sessions, ingest) < admin
// (DeleteSession). Health needs no credentials; reflection, when on, neither.
//
// Tokens are checked twice: once per call in an AuthMetadataProcessor
// (TLS only: a bad or expired token ends the call UNAUTHENTICATED before
// any handler runs) and again by Authorize() at the top of every handler,
// which derives the role per call (gRPC's AuthContext is shared by every
// call on a connection, so it cannot carry a per-call role) and applies
// the per-identity rate limit.
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <grpcpp/security/auth_metadata_processor.h>

#include "common/result.h"

namespace cairn::server {

enum class Role { kNone = 0, kVehicle = 1, kMapper = 2, kAdmin = 3 };
const char* RoleName(Role r);
std::optional<Role> ParseRole(const std::string& name);

// The role each MapService method needs ("CreateSession" -> kMapper).
Role RequiredRole(const std::string& method);

struct Caller {
  Role role = Role::kNone;
  std::string identity;  // token `sub` or certificate CN; empty: anonymous
  // The sessions this caller may write (create, ingest into, commit, abort,
  // delete): the token's `sessions` claim, comma-separated ids or prefixes
  // ending in '*' ("rig-7-*,shared"). Empty: any session.
  std::vector<std::string> session_scopes;
};

// OK, or PERMISSION_DENIED naming the caller, the session and its scopes.
grpc::Status CheckSessionScope(const Caller& caller, const std::string& session_id, const std::string& field);

// A token's key, read from a PEM public key (RS256/ES256) or a file whose
// bytes are the HS256 secret (at least 32 bytes).
struct TokenKey {
  enum class Kind { kHmac, kRsa, kEc } kind = Kind::kHmac;
  std::string bytes;
};
Result<TokenKey> LoadTokenKey(const std::string& path);

struct TokenCheck {
  std::string issuer;  // required `iss` when not empty
  int leeway_s = 30;   // clock skew allowed on exp / nbf / iat
};

// Verifies signature, algorithm (must match the key's kind: no alg
// confusion), exp (required), nbf, iat, iss, and the role claim. With
// several keys (rotation: the new key beside the old one until every token
// signed with the old one has expired) a token signed by any of them passes.
Result<Caller> VerifyToken(const std::vector<TokenKey>& keys, const TokenCheck& check, const std::string& token,
                           std::chrono::system_clock::time_point now = std::chrono::system_clock::now());
inline Result<Caller> VerifyToken(const TokenKey& key, const TokenCheck& check, const std::string& token,
                                  std::chrono::system_clock::time_point now = std::chrono::system_clock::now()) {
  return VerifyToken(std::vector<TokenKey>{key}, check, token, now);
}

// Signs a token (tools/cairn-token, tests): `key` a HS256 secret or a PEM
// private key (RS256 / ES256 by its kind).
// `sessions`: the session scopes claim (see Caller), empty: none.
Result<std::string> SignToken(const TokenKey& key, const std::string& subject, Role role,
                              std::chrono::system_clock::time_point issued, std::chrono::seconds ttl,
                              const std::string& issuer = {}, const std::string& sessions = {});

// Per-identity token buckets (anonymous callers by peer address).
class RateLimiter {
 public:
  RateLimiter(double per_s, double burst) : per_s_(per_s), burst_(burst) {}
  // 0 when the call may go; otherwise the milliseconds until it could.
  int64_t Take(const std::string& who);

 private:
  struct Bucket {
    double tokens;
    std::chrono::steady_clock::time_point at;
  };
  double per_s_, burst_;
  std::mutex mu_;
  std::unordered_map<std::string, Bucket> buckets_;
};

struct AuthConfig {
  bool enabled = false;  // token key or client CA configured: every MapService call needs a role
  std::vector<TokenKey> keys;  // any of them verifies a token; empty: no tokens
  TokenCheck check;
  double rate_per_s = 0;  // 0: no rate limit
  double rate_burst = 0;
};

class Authorizer {
 public:
  explicit Authorizer(AuthConfig config);
  bool enabled() const { return config_.enabled; }
  // OK, UNAUTHENTICATED (no / bad credentials), PERMISSION_DENIED (role too
  // low) or RESOURCE_EXHAUSTED (rate limit, with the wait in the message and
  // in the `cairn-retry-after-ms` trailer). `caller` gets who it was.
  grpc::Status Authorize(grpc::CallbackServerContext* ctx, const char* method, Caller* caller = nullptr);
  // For gRPC's TLS credentials: rejects a present but invalid token.
  std::shared_ptr<grpc::AuthMetadataProcessor> MakeProcessor() const;

 private:
  Result<Caller> Identify(const grpc::ServerContextBase& ctx) const;
  AuthConfig config_;
  std::unique_ptr<RateLimiter> limiter_;
};

}  // namespace cairn::server
