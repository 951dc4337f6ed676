// Who may do what, against the real server over TLS on loopback, with a
// throwaway PKI from scripts/make-test-certs.sh:
//  - every MapService RPC x {no credentials, expired token, wrong signature,
//    vehicle, mapper, admin} gets exactly UNAUTHENTICATED,
//    PERMISSION_DENIED or OK;
//  - client certificates carry a role (mTLS); an untrusted or missing one
//    never gets a connection; health answers without credentials;
//  - certificate files renewed on disk are served without a restart;
//  - clock skew (the token issuer under faketime) within the leeway is accepted,
//    beyond it refused with a message naming the problem;
//  - per-caller rate limits answer RESOURCE_EXHAUSTED with a retry hint;
//  - two token keys verify at once (rotation), and the call log names the
//    caller and its role;
//  - a token's session scopes limit which sessions a mapper may write;
//  - plaintext is refused outside loopback unless asked for.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>

#include "api/convert.h"
#include "client/cairn_client.h"
#include "io/text.h"
#include "grpc/reflection/v1/reflection.grpc.pb.h"
#include "server/auth.h"
#include "support/server_process.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

namespace fs = std::filesystem;
using client::Client;
using client::ClientConfig;
using server::Role;
using testing::At;
using testing::Street;
using testing::WireSubmap;

fs::path MakePki(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("cairn-pki-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(dir);
  const std::string cmd =
      std::string(CAIRN_SOURCE_DIR) + "/scripts/make-test-certs.sh " + dir.string() + " > /dev/null 2>&1";
  if (std::system(cmd.c_str()) != 0) return {};
  return dir;
}

std::string Slurp(const fs::path& p) {
  auto bytes = ReadFileBytes(p.string());
  return bytes ? std::move(bytes).value() : std::string();
}

class AuthTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { pki_ = MakePki("suite"); }
  void SetUp() override { ASSERT_FALSE(pki_.empty()) << "scripts/make-test-certs.sh failed (openssl installed?)"; }

  static std::vector<std::string> TlsFlags() {
    return {"--tls-cert", (pki_ / "server.pem").string(), "--tls-key", (pki_ / "server.key").string()};
  }
  static server::TokenKey Secret() { return server::LoadTokenKey((pki_ / "token.secret").string()).value(); }
  static std::string Token(Role role, std::chrono::seconds ttl = std::chrono::seconds(300),
                           std::chrono::seconds issued_offset = std::chrono::seconds(0)) {
    return server::SignToken(Secret(), std::string(server::RoleName(role)) + "-1", role,
                             std::chrono::system_clock::now() + issued_offset, ttl)
        .value();
  }
  ClientConfig Tls(const std::string& target) const {
    ClientConfig cc;
    cc.target = target;
    cc.tls = true;
    cc.tls_ca_pem = Slurp(pki_ / "ca.pem");
    cc.deadline = std::chrono::milliseconds(20'000);
    return cc;
  }
  static fs::path pki_;
};
fs::path AuthTest::pki_;

// One RPC made as `c`, with whatever state it needs set up first by `admin`:
// each returns the call's status.
using Rpc = std::function<grpc::Status(Client& c, Client& admin, const std::string& tag)>;

std::vector<std::pair<std::string, Rpc>> Rpcs() {
  auto open_session = [](Client& admin, const std::string& id) {
    EXPECT_TRUE(admin.CreateSession(id, id, "sim").ok());
  };
  auto scan = [] {
    v1::Scan q;
    *q.mutable_cloud() = api::RawCloud(Street(2000, 41));
    return q;
  };
  return {
      {"CreateSession",
       [](Client& c, Client&, const std::string& tag) { return c.CreateSession("cs-" + tag, "x", "sim"); }},
      {"CommitSession",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "co-" + tag);
         EXPECT_TRUE(
             admin.IngestSubmaps({WireSubmap("co-" + tag + "/0", "co-" + tag, Street(2000, 42), At(500, 0, 0))}).ok());
         return c.CommitSession("co-" + tag);
       }},
      {"AbortSession",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "ab-" + tag);
         return c.AbortSession("ab-" + tag);
       }},
      {"DeleteSession",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "de-" + tag);
         return c.DeleteSession("de-" + tag);
       }},
      {"ListSessions",
       [](Client& c, Client&, const std::string&) {
         std::vector<v1::Session> s;
         return c.ListSessions(&s);
       }},
      {"IngestSubmapsAcked",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "ia-" + tag);
         return c.IngestSubmaps({WireSubmap("ia-" + tag + "/0", "ia-" + tag, Street(2000, 43), At(600, 0, 0))});
       }},
      {"IngestSubmaps",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "is-" + tag);
         auto stub = v1::MapService::NewStub(c.channel());
         grpc::ClientContext ctx;
         if (!c.config().token.empty()) ctx.AddMetadata("authorization", "Bearer " + c.config().token);
         v1::IngestSubmapsResponse resp;
         auto w = stub->IngestSubmaps(&ctx, &resp);
         v1::IngestSubmapsRequest req;
         *req.add_submaps() = WireSubmap("is-" + tag + "/0", "is-" + tag, Street(2000, 44), At(700, 0, 0));
         w->Write(req);
         w->WritesDone();
         return w->Finish();
       }},
      {"IngestScans",
       [open_session](Client& c, Client& admin, const std::string& tag) {
         open_session(admin, "sc-" + tag);
         std::vector<client::PosedScan> scans;
         for (int i = 0; i < 3; ++i) scans.push_back({At(800 + i, 0, 0), int64_t{i} * 100'000'000, Street(2000, 45)});
         return c.IngestScans("sc-" + tag, scans);
       }},
      {"QueryPlace",
       [scan](Client& c, Client&, const std::string&) {
         v1::LocalizationResult r;
         return c.QueryPlace(scan(), &r);
       }},
      {"Localize",
       [scan](Client& c, Client&, const std::string&) {
         auto s = c.OpenLocalize();
         v1::LocalizationResult r;
         if (!s->Send(scan()) || !s->Read(&r)) return s->Finish();
         return s->Finish();
       }},
      {"GetSubmaps",
       [](Client& c, Client&, const std::string&) {
         std::vector<v1::Submap> out;
         return c.GetSubmaps({"base/0"}, &out);
       }},
      {"GetRegion",
       [](Client& c, Client&, const std::string&) {
         v1::GetRegionRequest req;
         req.mutable_circle()->set_radius_m(50);
         std::vector<std::string> drop;
         std::vector<v1::Submap> got;
         return c.GetRegion(req, &drop, &got);
       }},
      {"GetMapInfo",
       [](Client& c, Client&, const std::string&) {
         v1::GetMapInfoResponse info;
         return c.GetMapInfo(&info);
       }},
  };
}

TEST_F(AuthTest, EveryRpcGetsExactlyUnauthenticatedPermissionDeniedOrSuccessPerCredential) {
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--auth-token-key", (pki_ / "token.secret").string()});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();

  ClientConfig admin_cc = Tls(server.target());
  admin_cc.token = Token(Role::kAdmin);
  Client admin(admin_cc);
  ASSERT_TRUE(admin.CreateSession("base", "base", "sim").ok());
  ASSERT_TRUE(admin.IngestSubmaps({WireSubmap("base/0", "base", Street(2000, 41), At(0, 0, 0))}).ok());
  ASSERT_TRUE(admin.CommitSession("base").ok());

  // A token signed with another secret of the same length.
  server::TokenKey other = Secret();
  other.bytes[0] = other.bytes[0] == 'a' ? 'b' : 'a';
  struct Credential {
    std::string name;
    std::string token;
    Role role;  // kNone: must be UNAUTHENTICATED
  };
  const std::vector<Credential> creds = {
      {"none", "", Role::kNone},
      {"expired", Token(Role::kAdmin, std::chrono::seconds(60), std::chrono::seconds(-3600)), Role::kNone},
      {"wrong-signature",
       server::SignToken(other, "admin-1", Role::kAdmin, std::chrono::system_clock::now(), std::chrono::seconds(300))
           .value(),
       Role::kNone},
      {"vehicle", Token(Role::kVehicle), Role::kVehicle},
      {"mapper", Token(Role::kMapper), Role::kMapper},
      {"admin", Token(Role::kAdmin), Role::kAdmin},
  };
  int checked = 0;
  for (const auto& cred : creds) {
    ClientConfig cc = Tls(server.target());
    cc.token = cred.token;
    cc.ingest_retries = 0;
    Client c(cc);
    for (const auto& [method, rpc] : Rpcs()) {
      const grpc::Status st = rpc(c, admin, cred.name);
      const Role need = server::RequiredRole(method);
      grpc::StatusCode want = grpc::StatusCode::OK;
      if (cred.role == Role::kNone)
        want = grpc::StatusCode::UNAUTHENTICATED;
      else if (cred.role < need)
        want = grpc::StatusCode::PERMISSION_DENIED;
      EXPECT_EQ(st.error_code(), want) << method << " as " << cred.name << ": " << st.error_message();
      if (want == grpc::StatusCode::PERMISSION_DENIED) {
        EXPECT_NE(st.error_message().find(server::RoleName(need)), std::string::npos) << st.error_message();
      }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 6 * 13);
  // Health answers without credentials (probes, load balancers).
  Client anonymous(Tls(server.target()));
  int health = -1;
  ASSERT_TRUE(anonymous.HealthCheck("", &health).ok());
  EXPECT_EQ(health, 1);
}

TEST_F(AuthTest, ClientCertificatesCarryARoleAndUntrustedOnesNeverConnect) {
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--tls-client-ca", (pki_ / "ca.pem").string()});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  auto as = [&](const std::string& who) {
    ClientConfig cc = Tls(server.target());
    cc.deadline = std::chrono::milliseconds(5'000);
    if (!who.empty()) {
      cc.tls_cert_pem = Slurp(pki_ / (who + ".pem"));
      cc.tls_key_pem = Slurp(pki_ / (who + ".key"));
    }
    return std::make_unique<Client>(cc);
  };
  v1::GetMapInfoResponse info;
  EXPECT_TRUE(as("vehicle")->GetMapInfo(&info).ok());
  auto st = as("vehicle")->CreateSession("v", "v", "sim");
  EXPECT_EQ(st.error_code(), grpc::StatusCode::PERMISSION_DENIED) << st.error_message();
  EXPECT_NE(st.error_message().find("car-1"), std::string::npos) << "names the certificate's identity";
  EXPECT_TRUE(as("mapper")->CreateSession("m", "m", "sim").ok());
  st = as("mapper")->DeleteSession("m");
  EXPECT_EQ(st.error_code(), grpc::StatusCode::PERMISSION_DENIED) << st.error_message();
  EXPECT_TRUE(as("admin")->DeleteSession("m").ok());
  st = as("norole")->GetMapInfo(&info);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED) << st.error_message();
  EXPECT_NE(st.error_message().find("OU"), std::string::npos) << st.error_message();
  // No certificate, or one from a CA the server does not trust: no TLS session.
  for (const char* who : {"", "intruder"}) {
    st = as(who)->GetMapInfo(&info);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << who << ": " << st.error_message();
  }
}

// Kubernetes' gRPC probes cannot speak TLS: health_listen serves health
// alone in plaintext, and nothing else.
TEST_F(AuthTest, AHealthOnlyPlaintextPortAnswersProbesAndNothingElse) {
  const int port = ::cairn::testing::FreeLoopbackPort();
  ASSERT_GT(port, 0);
  const std::string health = "127.0.0.1:" + std::to_string(port);
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--tls-client-ca", (pki_ / "ca.pem").string(), "--health-listen", health});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  ClientConfig cc;
  cc.target = health;
  Client probe(cc);
  int status = -1;
  ASSERT_TRUE(probe.HealthCheck("", &status).ok());
  EXPECT_EQ(status, 1);
  ASSERT_TRUE(probe.HealthCheck("cairn.v1.MapService", &status).ok());
  EXPECT_EQ(status, 1);
  v1::GetMapInfoResponse info;
  EXPECT_EQ(probe.GetMapInfo(&info).error_code(), grpc::StatusCode::UNIMPLEMENTED);
}

TEST_F(AuthTest, RenewedCertificateFilesAreServedWithoutARestart) {
  const fs::path dir = fs::temp_directory_path() / ("cairn-live-certs-" + std::to_string(getpid()));
  fs::create_directories(dir);
  fs::copy_file(pki_ / "server.pem", dir / "server.pem", fs::copy_options::overwrite_existing);
  fs::copy_file(pki_ / "server.key", dir / "server.key", fs::copy_options::overwrite_existing);
  ::cairn::testing::ServerProcess server(
      {"--tls-cert", (dir / "server.pem").string(), "--tls-key", (dir / "server.key").string(), "--tls-reload-s", "1"});
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(Client(Tls(server.target())).GetMapInfo(&info).ok());

  const fs::path renewed = MakePki("renewed");  // a new CA and server certificate
  ASSERT_FALSE(renewed.empty());
  ClientConfig new_ca = Tls(server.target());
  new_ca.tls_ca_pem = Slurp(renewed / "ca.pem");
  new_ca.deadline = std::chrono::milliseconds(3'000);
  EXPECT_FALSE(Client(new_ca).GetMapInfo(&info).ok()) << "the renewed CA does not vouch for the old certificate";
  // Key first, then the chain, each by rename: the watcher never reads a half file.
  fs::copy_file(renewed / "server.key", dir / "server.key.new");
  fs::rename(dir / "server.key.new", dir / "server.key");
  fs::copy_file(renewed / "server.pem", dir / "server.pem.new");
  fs::rename(dir / "server.pem.new", dir / "server.pem");
  bool served = false;
  for (int i = 0; i < 50 && !served; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    served = Client(new_ca).GetMapInfo(&info).ok();
  }
  EXPECT_TRUE(served) << "the renewed certificate is served within 10 s (reload every 1 s)";
  fs::remove_all(renewed);
  fs::remove_all(dir);
}

// The token issuer's clock is off (cairn-token run under faketime) against
// the server's: within the leeway (30 s) the token is taken, beyond it the
// server says what is wrong.
TEST_F(AuthTest, ClockSkewWithinTheLeewayIsAcceptedBeyondItRefused) {
  if (std::system("command -v faketime > /dev/null 2>&1") != 0) {
    if (const char* req = std::getenv("CAIRN_REQUIRE_DATA"); req && std::string(req) == "1")
      FAIL() << "faketime is not installed (scripts/setup.sh installs it)";
    GTEST_SKIP() << "faketime is not installed (apt-get install faketime)";
  }
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--auth-token-key", (pki_ / "token.secret").string(), "--auth-leeway-s", "30"});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  struct Case {
    const char* offset;
    bool accepted;
    const char* says;
  };
  for (const Case& k : {Case{"+20s", true, ""}, Case{"-20s", true, ""}, Case{"-120s", false, "expired"},
                        Case{"+120s", false, "future"}}) {
    const std::string cmd = std::string("faketime -f ") + k.offset + " " + CAIRN_TOKEN_BIN + " --key " +
                            (pki_ / "token.secret").string() + " --subject car-9 --role vehicle --ttl-s 60";
    FILE* p = popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    char buf[2048] = {0};
    const size_t n = fread(buf, 1, sizeof buf - 1, p);
    ASSERT_EQ(pclose(p), 0) << cmd;
    std::string token(buf, n);
    while (!token.empty() && (token.back() == '\n' || token.back() == ' ')) token.pop_back();
    ClientConfig cc = Tls(server.target());
    cc.token = token;
    v1::GetMapInfoResponse info;
    const auto st = Client(cc).GetMapInfo(&info);
    if (k.accepted) {
      EXPECT_TRUE(st.ok()) << "issuer clock " << k.offset << ": " << st.error_message();
    } else {
      EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED) << k.offset;
      EXPECT_NE(st.error_message().find(k.says), std::string::npos) << k.offset << ": " << st.error_message();
    }
  }
}

TEST_F(AuthTest, RateLimitsAnswerResourceExhaustedWithARetryHint) {
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--auth-token-key", (pki_ / "token.secret").string(), "--rate-limit-per-s", "2",
                             "--rate-limit-burst", "3"});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  auto stub_call = [&](const std::string& token, std::string* retry_after) {
    ClientConfig cc = Tls(server.target());
    cc.token = token;
    Client c(cc);
    auto stub = v1::MapService::NewStub(c.channel());
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer " + token);
    v1::GetMapInfoRequest req;
    v1::GetMapInfoResponse resp;
    auto st = stub->GetMapInfo(&ctx, req, &resp);
    auto it = ctx.GetServerTrailingMetadata().find("cairn-retry-after-ms");
    if (it != ctx.GetServerTrailingMetadata().end()) *retry_after = std::string(it->second.data(), it->second.size());
    return st;
  };
  const std::string car = Token(Role::kVehicle);
  int ok = 0, limited = 0;
  std::string hint, message;
  for (int i = 0; i < 8; ++i) {
    auto st = stub_call(car, &hint);
    if (st.ok()) ++ok;
    if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      ++limited;
      message = st.error_message();
    }
  }
  EXPECT_GE(ok, 3) << "the burst goes through";
  EXPECT_GE(limited, 1);
  EXPECT_EQ(ok + limited, 8);
  EXPECT_NE(message.find("retry in"), std::string::npos) << message;
  ASSERT_FALSE(hint.empty()) << "cairn-retry-after-ms trailer";
  EXPECT_GT(std::stoi(hint), 0);
  // Another caller has its own bucket.
  std::string unused;
  EXPECT_TRUE(stub_call(server::SignToken(Secret(), "car-2", Role::kVehicle, std::chrono::system_clock::now(),
                                          std::chrono::seconds(60))
                            .value(),
                        &unused)
                  .ok());
}

TEST_F(AuthTest, TwoTokenKeysVerifyDuringARotationAndTheCallLogNamesTheCaller) {
  auto flags = TlsFlags();
  flags.insert(flags.end(),
               {"--auth-token-key", (pki_ / "token.secret").string() + "," + (pki_ / "token-rsa.pub").string()});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  auto map_info = [&](const std::string& token) {
    ClientConfig cc = Tls(server.target());
    cc.token = token;
    v1::GetMapInfoResponse info;
    return Client(cc).GetMapInfo(&info);
  };
  const auto now = std::chrono::system_clock::now();
  const auto rsa = server::LoadTokenKey((pki_ / "token-rsa.key").string()).value();
  const auto old_key = server::SignToken(Secret(), "car-old", Role::kVehicle, now, std::chrono::seconds(300)).value();
  const auto new_key = server::SignToken(rsa, "car-new", Role::kVehicle, now, std::chrono::seconds(300)).value();
  EXPECT_TRUE(map_info(old_key).ok()) << "a token of the old key";
  EXPECT_TRUE(map_info(new_key).ok()) << "a token of the new key";
  server::TokenKey third = Secret();
  third.bytes[1] = third.bytes[1] == 'a' ? 'b' : 'a';
  const auto st = map_info(server::SignToken(third, "car-x", Role::kVehicle, now, std::chrono::seconds(300)).value());
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED) << st.error_message();
  ClientConfig cc = Tls(server.target());
  cc.token = old_key;
  EXPECT_EQ(Client(cc).DeleteSession("nope").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  server.Stop();
  const std::string log = server.Log();
  EXPECT_NE(log.find("method=GetMapInfo peer=\"ipv4:127.0.0.1:"), std::string::npos) << log;
  EXPECT_NE(log.find("caller=\"car-old\" role=vehicle status=OK"), std::string::npos) << log;
  EXPECT_NE(log.find("caller=\"car-new\" role=vehicle status=OK"), std::string::npos) << log;
  EXPECT_NE(log.find("method=DeleteSession peer="), std::string::npos) << log;
  EXPECT_NE(log.find("caller=\"car-old\" role=vehicle status=PERMISSION_DENIED"), std::string::npos) << log;
}

TEST_F(AuthTest, SessionScopesLimitWhichSessionsAMapperMayWrite) {
  auto flags = TlsFlags();
  flags.insert(flags.end(), {"--auth-token-key", (pki_ / "token.secret").string()});
  ::cairn::testing::ServerProcess server(flags);
  ASSERT_TRUE(server.started()) << server.error() << server.Log();
  const auto now = std::chrono::system_clock::now();
  ClientConfig admin_cc = Tls(server.target());
  admin_cc.token = Token(Role::kAdmin);
  Client admin(admin_cc);
  ClientConfig rig_cc = Tls(server.target());
  rig_cc.ingest_retries = 0;
  rig_cc.token =
      server::SignToken(Secret(), "rig-7", Role::kMapper, now, std::chrono::seconds(300), "", "rig-7-*,shared").value();
  Client rig(rig_cc);
  const auto denied = grpc::StatusCode::PERMISSION_DENIED;
  // Its own sessions: everything a mapper may do.
  ASSERT_TRUE(rig.CreateSession("rig-7-a", "a", "sim").ok());
  ASSERT_TRUE(rig.IngestSubmaps({WireSubmap("rig-7-a/0", "rig-7-a", Street(2000, 71), At(0, 0, 0))}).ok());
  ASSERT_TRUE(rig.CommitSession("rig-7-a").ok());
  ASSERT_TRUE(rig.CreateSession("shared", "s", "sim").ok());
  ASSERT_TRUE(rig.AbortSession("shared").ok());
  // Anyone else's: refused, naming the scopes; reads stay open to it.
  const auto st = rig.CreateSession("rig-8-a", "a", "sim");
  EXPECT_EQ(st.error_code(), denied) << st.error_message();
  EXPECT_NE(st.error_message().find("may write sessions rig-7-*,shared, not 'rig-8-a'"), std::string::npos)
      << st.error_message();
  EXPECT_EQ(rig.CreateSession("shared-2", "a", "sim").error_code(), denied) << "'shared' is exact, not a prefix";
  ASSERT_TRUE(admin.CreateSession("other", "o", "sim").ok());
  EXPECT_EQ(rig.IngestSubmaps({WireSubmap("other/0", "other", Street(2000, 72), At(0, 0, 0))}).error_code(), denied);
  std::vector<client::PosedScan> scans;
  for (int i = 0; i < 3; ++i) scans.push_back({At(i, 0, 0), int64_t{i} * 100'000'000, Street(2000, 73)});
  EXPECT_EQ(rig.IngestScans("other", scans).error_code(), denied);
  EXPECT_EQ(rig.CommitSession("other").error_code(), denied);
  EXPECT_EQ(rig.AbortSession("other").error_code(), denied);
  std::vector<v1::Session> sessions;
  EXPECT_TRUE(rig.ListSessions(&sessions).ok());
  // An admin without scopes writes any session.
  EXPECT_TRUE(admin.IngestSubmaps({WireSubmap("other/0", "other", Street(2000, 72), At(0, 0, 0))}).ok());
}

TEST_F(AuthTest, PlaintextOutsideLoopbackIsRefusedUnlessAskedFor) {
  const std::string bin = CAIRN_SERVER_BIN;
  const fs::path dir = fs::temp_directory_path() / ("cairn-plain-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string cmd =
      bin + " --listen 0.0.0.0:0 --store " + (dir / "m.db").string() + " > " + (dir / "log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) != 0);
  const std::string log = Slurp(dir / "log");
  EXPECT_NE(log.find("insecure_plaintext"), std::string::npos) << log;
  fs::remove_all(dir);
  // Reflection can be switched off: the service is then not there at all.
  ::cairn::testing::ServerProcess quiet({"--reflection", "false"});
  ASSERT_TRUE(quiet.started()) << quiet.error();
  ClientConfig cc;
  cc.target = quiet.target();
  Client c(cc);
  auto stub = grpc::reflection::v1::ServerReflection::NewStub(c.channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = stub->ServerReflectionInfo(&ctx);
  grpc::reflection::v1::ServerReflectionRequest req;
  req.set_list_services("");
  stream->Write(req);
  stream->WritesDone();
  grpc::reflection::v1::ServerReflectionResponse resp;
  EXPECT_FALSE(stream->Read(&resp));
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNIMPLEMENTED);
}

}  // namespace
}  // namespace cairn
