#include "server/auth.h"

#include <jwt.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "io/text.h"

namespace cairn::server {
namespace {

using SysClock = std::chrono::system_clock;

struct JwtFree {
  void operator()(jwt_t* j) const { jwt_free(j); }
};
using JwtPtr = std::unique_ptr<jwt_t, JwtFree>;

bool IsPem(const std::string& bytes) { return bytes.rfind("-----BEGIN ", 0) == 0; }

std::string Trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// "CN=rig-7,OU=mapper,O=Cairn" -> the OU value.
std::string SubjectField(const std::string& subject, const std::string& field) {
  std::stringstream ss(subject);
  std::string part;
  while (std::getline(ss, part, ',')) {
    while (!part.empty() && part.front() == ' ') part.erase(part.begin());
    if (part.rfind(field + "=", 0) == 0) return part.substr(field.size() + 1);
  }
  return {};
}

const std::map<std::string, Role>& MethodRoles() {
  static const std::map<std::string, Role> roles = {
      {"QueryPlace", Role::kVehicle},   {"Localize", Role::kVehicle},          {"GetSubmaps", Role::kVehicle},
      {"GetRegion", Role::kVehicle},    {"GetMapInfo", Role::kVehicle},        {"ListSessions", Role::kMapper},
      {"CreateSession", Role::kMapper}, {"CommitSession", Role::kMapper},      {"AbortSession", Role::kMapper},
      {"IngestSubmaps", Role::kMapper}, {"IngestSubmapsAcked", Role::kMapper}, {"IngestScans", Role::kMapper},
      {"DeleteSession", Role::kAdmin},
  };
  return roles;
}

std::optional<std::string> BearerToken(const std::multimap<grpc::string_ref, grpc::string_ref>& md, bool* malformed) {
  *malformed = false;
  auto it = md.find("authorization");
  if (it == md.end()) return std::nullopt;
  const std::string v(it->second.data(), it->second.size());
  if (v.rfind("Bearer ", 0) != 0 || v.size() <= 7) {
    *malformed = true;
    return std::nullopt;
  }
  return v.substr(7);
}

class TokenProcessor final : public grpc::AuthMetadataProcessor {
 public:
  TokenProcessor(std::vector<TokenKey> keys, TokenCheck check) : keys_(std::move(keys)), check_(std::move(check)) {}
  bool IsBlocking() const override { return false; }  // an HMAC or signature check, no I/O
  grpc::Status Process(const InputMetadata& md, grpc::AuthContext*, OutputMetadata*, OutputMetadata*) override {
    bool malformed = false;
    auto token = BearerToken(md, &malformed);
    if (malformed) return {grpc::StatusCode::UNAUTHENTICATED, "the authorization header must be 'Bearer <token>'"};
    if (!token) return grpc::Status::OK;  // anonymous: health answers; the handlers refuse MapService calls
    auto caller = VerifyToken(keys_, check_, *token);
    if (!caller) return {grpc::StatusCode::UNAUTHENTICATED, caller.error()};
    return grpc::Status::OK;
  }

 private:
  std::vector<TokenKey> keys_;
  TokenCheck check_;
};

}  // namespace

const char* RoleName(Role r) {
  switch (r) {
    case Role::kVehicle: return "vehicle";
    case Role::kMapper: return "mapper";
    case Role::kAdmin: return "admin";
    default: return "none";
  }
}

std::optional<Role> ParseRole(const std::string& name) {
  if (name == "vehicle") return Role::kVehicle;
  if (name == "mapper") return Role::kMapper;
  if (name == "admin") return Role::kAdmin;
  return std::nullopt;
}

Role RequiredRole(const std::string& method) {
  auto it = MethodRoles().find(method);
  return it == MethodRoles().end() ? Role::kAdmin : it->second;  // an unlisted method: the highest
}

Result<TokenKey> LoadTokenKey(const std::string& path) {
  auto bytes = ReadFileBytes(path, 1 << 20);
  if (!bytes) return MakeError("token key: " + bytes.error());
  TokenKey key;
  key.bytes = std::move(bytes).value();
  if (IsPem(key.bytes)) {
    // "BEGIN EC PRIVATE KEY" signs ES256; other PEM keys RS256. For
    // verifying, a public key of either kind checks RS* and ES* tokens.
    key.kind = key.bytes.find("BEGIN EC ") != std::string::npos ? TokenKey::Kind::kEc : TokenKey::Kind::kRsa;
    return key;
  }
  key.kind = TokenKey::Kind::kHmac;
  key.bytes = Trimmed(key.bytes);
  if (key.bytes.size() < 32)
    return MakeError("token key " + path + ": an HS256 secret needs at least 32 bytes, this has " +
                     std::to_string(key.bytes.size()) + " (e.g. `openssl rand -hex 32 > " + path + "`)");
  return key;
}

Result<Caller> VerifyToken(const std::vector<TokenKey>& keys, const TokenCheck& check, const std::string& token,
                           SysClock::time_point now) {
  // The first key whose kind fits the token's algorithm and whose signature
  // verifies; a key of the wrong kind never sees the token (no alg confusion).
  JwtPtr jwt;
  std::string why = "the token is malformed or its signature does not verify with this server's key" +
                    std::string(keys.size() > 1 ? "s" : "");
  for (const TokenKey& key : keys) {
    jwt_t* raw = nullptr;
    if (jwt_decode(&raw, token.c_str(), reinterpret_cast<const unsigned char*>(key.bytes.data()),
                   static_cast<int>(key.bytes.size())) != 0 ||
        !raw)
      continue;
    JwtPtr decoded(raw);
    const jwt_alg_t alg = jwt_get_alg(decoded.get());
    const bool hmac = alg == JWT_ALG_HS256 || alg == JWT_ALG_HS384 || alg == JWT_ALG_HS512;
    const bool rsa = alg == JWT_ALG_RS256 || alg == JWT_ALG_RS384 || alg == JWT_ALG_RS512;
    const bool ec = alg == JWT_ALG_ES256 || alg == JWT_ALG_ES384 || alg == JWT_ALG_ES512;
    if ((key.kind == TokenKey::Kind::kHmac && !hmac) || (key.kind != TokenKey::Kind::kHmac && !(rsa || ec))) {
      why = std::string("the token's algorithm ") + jwt_alg_str(alg) + " does not match this server's key";
      continue;
    }
    jwt = std::move(decoded);
    break;
  }
  if (!jwt) return MakeError(why);
  const int64_t t = std::chrono::duration_cast<std::chrono::seconds>(now.time_since_epoch()).count();
  errno = 0;
  const long exp = jwt_get_grant_int(jwt.get(), "exp");
  if (errno == ENOENT) return MakeError("the token has no expiry (exp); tokens must expire");
  if (t > exp + check.leeway_s)
    return MakeError("the token expired " + std::to_string(t - exp) + " s ago; get a new one");
  errno = 0;
  const long nbf = jwt_get_grant_int(jwt.get(), "nbf");
  if (errno != ENOENT && t + check.leeway_s < nbf)
    return MakeError("the token is not valid for another " + std::to_string(nbf - t) + " s (nbf; clocks skewed?)");
  errno = 0;
  const long iat = jwt_get_grant_int(jwt.get(), "iat");
  if (errno != ENOENT && t + check.leeway_s < iat)
    return MakeError("the token was issued " + std::to_string(iat - t) +
                     " s in the future (iat); check the clocks of the issuer and this server");
  if (!check.issuer.empty()) {
    const char* iss = jwt_get_grant(jwt.get(), "iss");
    if (!iss || check.issuer != iss) return MakeError("the token's issuer is not '" + check.issuer + "'");
  }
  const char* role = jwt_get_grant(jwt.get(), "role");
  auto parsed = ParseRole(role ? role : "");
  if (!parsed) return MakeError("the token's role claim must be vehicle, mapper or admin");
  const char* sub = jwt_get_grant(jwt.get(), "sub");
  if (!sub || !*sub) return MakeError("the token has no subject (sub)");
  Caller caller{*parsed, sub, {}};
  errno = 0;
  if (const char* sessions = jwt_get_grant(jwt.get(), "sessions")) {
    std::stringstream ss(sessions);
    for (std::string scope; std::getline(ss, scope, ',');)
      if (!scope.empty()) caller.session_scopes.push_back(scope);
    if (caller.session_scopes.empty()) return MakeError("the token's sessions claim names no session");
  } else if (errno != ENOENT) {
    return MakeError("the token's sessions claim must be a string of comma-separated session ids or prefixes*");
  }
  return caller;
}

Result<std::string> SignToken(const TokenKey& key, const std::string& subject, Role role, SysClock::time_point issued,
                              std::chrono::seconds ttl, const std::string& issuer, const std::string& sessions) {
  jwt_t* raw = nullptr;
  if (jwt_new(&raw) != 0 || !raw) return MakeError("SignToken: out of memory");
  JwtPtr jwt(raw);
  const jwt_alg_t alg = key.kind == TokenKey::Kind::kHmac ? JWT_ALG_HS256
                        : key.kind == TokenKey::Kind::kEc ? JWT_ALG_ES256
                                                          : JWT_ALG_RS256;
  if (jwt_set_alg(jwt.get(), alg, reinterpret_cast<const unsigned char*>(key.bytes.data()),
                  static_cast<int>(key.bytes.size())) != 0)
    return MakeError("SignToken: the key does not fit the algorithm");
  const long iat =
      static_cast<long>(std::chrono::duration_cast<std::chrono::seconds>(issued.time_since_epoch()).count());
  if (jwt_add_grant(jwt.get(), "sub", subject.c_str()) != 0 || jwt_add_grant(jwt.get(), "role", RoleName(role)) != 0 ||
      jwt_add_grant_int(jwt.get(), "iat", iat) != 0 ||
      jwt_add_grant_int(jwt.get(), "exp", iat + static_cast<long>(ttl.count())) != 0 ||
      (!issuer.empty() && jwt_add_grant(jwt.get(), "iss", issuer.c_str()) != 0) ||
      (!sessions.empty() && jwt_add_grant(jwt.get(), "sessions", sessions.c_str()) != 0))
    return MakeError("SignToken: cannot add the claims");
  char* out = jwt_encode_str(jwt.get());
  if (!out) return MakeError("SignToken: signing failed (a private key is needed for RS256/ES256)");
  std::string token(out);
  free(out);
  return token;
}

grpc::Status CheckSessionScope(const Caller& caller, const std::string& session_id, const std::string& field) {
  if (caller.session_scopes.empty()) return grpc::Status::OK;
  std::string list;
  for (const std::string& scope : caller.session_scopes) {
    const bool prefix = scope.back() == '*';
    if (prefix ? session_id.compare(0, scope.size() - 1, scope, 0, scope.size() - 1) == 0 : session_id == scope)
      return grpc::Status::OK;
    list += (list.empty() ? "" : ",") + scope;
  }
  return {grpc::StatusCode::PERMISSION_DENIED, field + ": '" + caller.identity + "' may write sessions " + list +
                                                   ", not '" + session_id + "'"};
}

int64_t RateLimiter::Take(const std::string& who) {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mu_);
  if (buckets_.size() > 100'000) buckets_.clear();  // bounded memory under a flood of identities
  auto [it, fresh] = buckets_.try_emplace(who, Bucket{burst_, now});
  Bucket& b = it->second;
  b.tokens = std::min(burst_, b.tokens + per_s_ * std::chrono::duration<double>(now - b.at).count());
  b.at = now;
  if (b.tokens >= 1.0) {
    b.tokens -= 1.0;
    return 0;
  }
  return static_cast<int64_t>(std::ceil((1.0 - b.tokens) / per_s_ * 1000.0));
}

Authorizer::Authorizer(AuthConfig config) : config_(std::move(config)) {
  if (config_.rate_per_s > 0)
    limiter_ = std::make_unique<RateLimiter>(config_.rate_per_s, std::max(1.0, config_.rate_burst));
}

Result<Caller> Authorizer::Identify(const grpc::ServerContextBase& ctx) const {
  bool malformed = false;
  auto token = BearerToken(ctx.client_metadata(), &malformed);
  if (malformed) return MakeError("the authorization header must be 'Bearer <token>'");
  if (token) {
    if (config_.keys.empty())
      return MakeError("this server takes no tokens (no auth_token_key); use a client certificate");
    return VerifyToken(config_.keys, config_.check, *token);
  }
  auto auth = ctx.auth_context();
  if (auth && auth->IsPeerAuthenticated()) {
    auto subjects = auth->FindPropertyValues(GRPC_X509_SUBJECT_PROPERTY_NAME);
    auto cns = auth->FindPropertyValues(GRPC_X509_CN_PROPERTY_NAME);
    const std::string subject = subjects.empty() ? "" : std::string(subjects[0].data(), subjects[0].size());
    const std::string cn = cns.empty() ? "" : std::string(cns[0].data(), cns[0].size());
    auto role = ParseRole(SubjectField(subject, "OU"));
    if (!role)
      return MakeError("the client certificate (" + subject +
                       ") names no role: its subject's OU must be vehicle, mapper or admin, or send a token");
    return Caller{*role, cn.empty() ? subject : cn};
  }
  return Caller{};
}

grpc::Status Authorizer::Authorize(grpc::CallbackServerContext* ctx, const char* method, Caller* caller) {
  Caller who;
  if (config_.enabled) {
    auto id = Identify(*ctx);
    if (!id) return {grpc::StatusCode::UNAUTHENTICATED, id.error()};
    who = *id;
    if (caller) *caller = who;  // logged even when the role is too low
    if (who.role == Role::kNone)
      return {grpc::StatusCode::UNAUTHENTICATED,
              std::string(method) + " needs credentials: a token (authorization: Bearer ...) or a client certificate"};
    const Role need = RequiredRole(method);
    if (who.role < need)
      return {grpc::StatusCode::PERMISSION_DENIED, "'" + who.identity + "' has role " + RoleName(who.role) + "; " +
                                                       method + " needs " + RoleName(need) + " or above"};
  }
  if (caller) *caller = who;
  if (limiter_) {
    // Anonymous callers are counted by address, without the port.
    const std::string peer = ctx->peer();
    const std::string bucket = who.identity.empty() ? "peer:" + peer.substr(0, peer.rfind(':')) : "id:" + who.identity;
    if (const int64_t wait_ms = limiter_->Take(bucket); wait_ms > 0) {
      ctx->AddTrailingMetadata("cairn-retry-after-ms", std::to_string(wait_ms));
      return {grpc::StatusCode::RESOURCE_EXHAUSTED,
              "rate limit of " + std::to_string(config_.rate_per_s) + " calls/s for " +
                  (who.identity.empty() ? std::string("this address") : "'" + who.identity + "'") + "; retry in " +
                  std::to_string(wait_ms) + " ms"};
    }
  }
  return grpc::Status::OK;
}

std::shared_ptr<grpc::AuthMetadataProcessor> Authorizer::MakeProcessor() const {
  if (config_.keys.empty()) return nullptr;
  return std::make_shared<TokenProcessor>(config_.keys, config_.check);
}

}  // namespace cairn::server
