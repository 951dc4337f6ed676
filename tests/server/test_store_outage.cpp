// PostgreSQL crashes under a running cairn-server and comes back: while it
// is down, calls that need the store fail UNAVAILABLE with a message that
// says so (not NOT_FOUND, not INTERNAL), the server stays up, and it
// recovers on its own once PostgreSQL is back. The same for a PostgreSQL
// that stops answering (SIGSTOP). Runs alone (RUN_SERIAL): it
// stops the PostgreSQL that scripts/with-postgres.sh started for the suite.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <memory>
#include <thread>

#include "client/cairn_client.h"
#include "support/server_process.h"
#include "support/store_backends.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

using Clock = std::chrono::steady_clock;

bool RunScript(const char* script) {
  const int rc = std::system((std::string(script) + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) && WEXITSTATUS(rc) == 0;
}

// A server on a fresh schema of the suite's PostgreSQL holding one
// committed submap, `session`/0, and a client of it.
class StoreOutage : public ::testing::Test {
 protected:
  void Start(std::vector<std::string> extra, const std::string& session, uint32_t seed,
             std::chrono::milliseconds deadline) {
    std::vector<std::string> flags = {"--store",        ::cairn::testing::PostgresUrl(),
                                      "--store-schema", ::cairn::testing::FreshSchema(),
                                      "--follow-ms",    "100"};
    flags.insert(flags.end(), extra.begin(), extra.end());
    server_ = std::make_unique<::cairn::testing::ServerProcess>(flags);
    ASSERT_TRUE(server_->started()) << server_->error();
    client::ClientConfig cc;
    cc.target = server_->target();
    cc.deadline = deadline;
    client_ = std::make_unique<client::Client>(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
    ASSERT_TRUE(client_->CreateSession(session, session, "sim").ok());
    sent_ = ::cairn::testing::WireSubmap(session + "/0", session, ::cairn::testing::Street(2000, seed),
                                         ::cairn::testing::At(0, 0, 0));
    ASSERT_TRUE(client_->IngestSubmaps({sent_}).ok());
    ASSERT_TRUE(client_->CommitSession(session).ok());
  }
  // Retries `call` every 20 ms until it succeeds or `limit` has passed;
  // its last status, and in `seconds` how long that took.
  template <class Call>
  static grpc::Status UntilOk(Call call, std::chrono::seconds limit, double* seconds) {
    const auto t0 = Clock::now();
    grpc::Status st;
    while (Clock::now() - t0 < limit) {
      st = call();
      if (st.ok()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    *seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return st;
  }
  std::unique_ptr<::cairn::testing::ServerProcess> server_;
  std::unique_ptr<client::Client> client_;
  v1::Submap sent_;
};

TEST_F(StoreOutage, CallsAreUnavailableWhilePostgresIsDownAndTheServerRecoversOnItsOwn) {
  CAIRN_NEED_BACKEND(std::string("postgresql"));
  const char* kill_pg = std::getenv("CAIRN_POSTGRES_KILL");
  const char* start_pg = std::getenv("CAIRN_POSTGRES_START");
  if (!kill_pg || !start_pg) {
    if (::cairn::testing::PostgresRequired()) FAIL() << "CAIRN_REQUIRE_POSTGRES=1 but no CAIRN_POSTGRES_KILL/START";
    GTEST_SKIP() << "no restartable PostgreSQL: run under scripts/with-postgres.sh";
  }
  ASSERT_NO_FATAL_FAILURE(Start({}, "up", 900, std::chrono::milliseconds(10'000)));
  client::Client& c = *client_;
  const v1::Submap& sent = sent_;

  ASSERT_TRUE(RunScript(kill_pg)) << "could not stop PostgreSQL";
  auto st = c.CreateSession("down", "down", "sim");
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  EXPECT_NE(st.error_message().find("retry when PostgreSQL is back"), std::string::npos) << st.error_message();
  std::vector<v1::Submap> got;
  st = c.GetSubmaps({"up/0"}, &got);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  int health = -1;
  ASSERT_TRUE(c.HealthCheck("", &health).ok()) << "the server stays up";

  ASSERT_TRUE(RunScript(start_pg)) << "could not start PostgreSQL again";
  double recovered_s = 0;
  const grpc::Status again =
      UntilOk([&] { return c.CreateSession("down", "down", "sim"); }, std::chrono::seconds(20), &recovered_s);
  ASSERT_TRUE(again.ok()) << again.error_message();
  std::printf("recovered %.3f s after PostgreSQL was back\n", recovered_s);
  got.clear();
  ASSERT_TRUE(c.GetSubmaps({"up/0"}, &got).ok());
  EXPECT_EQ(got.at(0).geometry().draco().blob(), sent.geometry().draco().blob()) << "nothing acknowledged is lost";
  ASSERT_TRUE(c.IngestSubmaps({::cairn::testing::WireSubmap("down/0", "down", ::cairn::testing::Street(2000, 901),
                                                            ::cairn::testing::At(100, 0, 0))})
                  .ok());
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(c.CommitSession("down", &commit).ok());
  EXPECT_EQ(commit.indexed_submaps(), 2u);
}

// A stopped PostgreSQL (SIGSTOP: the kernel still accepts and ACKs, nothing
// answers) must not hang calls: they fail UNAVAILABLE once the store has
// heard nothing for --store-silence-ms, and the server recovers after SIGCONT.
TEST_F(StoreOutage, CallsFailUnavailableWhilePostgresIsStoppedAndRecoverAfterItContinues) {
  CAIRN_NEED_BACKEND(std::string("postgresql"));
  const char* freeze = std::getenv("CAIRN_POSTGRES_FREEZE");
  const char* thaw = std::getenv("CAIRN_POSTGRES_THAW");
  if (!freeze || !thaw) {
    if (::cairn::testing::PostgresRequired()) FAIL() << "CAIRN_REQUIRE_POSTGRES=1 but no CAIRN_POSTGRES_FREEZE/THAW";
    GTEST_SKIP() << "no stoppable PostgreSQL: run under scripts/with-postgres.sh";
  }
  ASSERT_NO_FATAL_FAILURE(Start({"--store-silence-ms", "1500"}, "before", 902, std::chrono::milliseconds(20'000)));
  client::Client& c = *client_;
  const v1::Submap& sent = sent_;

  struct Thaw {  // never leave the suite's PostgreSQL stopped
    const char* script;
    ~Thaw() { RunScript(script); }
  } thaw_guard{thaw};
  ASSERT_TRUE(RunScript(freeze)) << "could not stop PostgreSQL";
  const auto stopped = Clock::now();
  auto st = c.CreateSession("during", "during", "sim");
  const double failed_after_s = std::chrono::duration<double>(Clock::now() - stopped).count();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  EXPECT_NE(st.error_message().find("retry when PostgreSQL"), std::string::npos) << st.error_message();
  std::vector<v1::Submap> got;
  st = c.GetSubmaps({"before/0"}, &got);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  int health = -1;
  ASSERT_TRUE(c.HealthCheck("", &health).ok()) << "the server stays up";
  std::printf("a call failed UNAVAILABLE %.3f s after PostgreSQL stopped (silence limit 1.5 s)\n", failed_after_s);

  ASSERT_TRUE(RunScript(thaw)) << "could not continue PostgreSQL";
  double recovered_s = 0;
  const grpc::Status again =
      UntilOk([&] { return c.CreateSession("during", "during", "sim"); }, std::chrono::seconds(30), &recovered_s);
  ASSERT_TRUE(again.ok()) << again.error_message();
  std::printf("recovered %.3f s after PostgreSQL continued\n", recovered_s);
  got.clear();
  ASSERT_TRUE(c.GetSubmaps({"before/0"}, &got).ok());
  EXPECT_EQ(got.at(0).geometry().draco().blob(), sent.geometry().draco().blob()) << "nothing acknowledged is lost";
}

}  // namespace
}  // namespace cairn
