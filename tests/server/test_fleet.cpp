// Several cairn-server processes on one PostgreSQL map (started by
// scripts/with-postgres.sh): a commit through one server becomes queryable
// on the other without a restart, concurrent ingest through both stores
// every submap once and intact, and a server killed mid-ingest loses
// nothing it acknowledged. Without PostgreSQL the cases skip visibly (fail
// under CAIRN_REQUIRE_POSTGRES=1).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <chrono>
#include <set>
#include <thread>

#include "api/convert.h"
#include "client/cairn_client.h"
#include "support/server_process.h"
#include "support/store_backends.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

using client::Client;
using client::ClientConfig;
using testing::At;
using testing::Street;
using testing::WireSubmap;
using Clock = std::chrono::steady_clock;

class FleetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CAIRN_NEED_BACKEND(std::string("postgresql"));
    schema_ = ::cairn::testing::FreshSchema();
    for (int i = 0; i < 2; ++i) StartServer(i);
  }
  void StartServer(int i) {
    servers_[i] = std::make_unique<::cairn::testing::ServerProcess>(std::vector<std::string>{
        "--store", ::cairn::testing::PostgresUrl(), "--store-schema", schema_, "--follow-ms", "100"});
    ASSERT_TRUE(servers_[i]->started()) << servers_[i]->error();
    ClientConfig cc;
    cc.target = servers_[i]->target();
    clients_[i] = std::make_unique<Client>(cc);
    ASSERT_TRUE(clients_[i]->WaitConnected(std::chrono::seconds(10)));
  }
  uint64_t Indexed(int i) {
    v1::GetMapInfoResponse info;
    auto st = clients_[i]->GetMapInfo(&info);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return info.indexed_submaps();
  }
  // Seconds until server i indexes `want` submaps (functional bound of 20 s).
  double WaitIndexed(int i, uint64_t want) {
    const auto t0 = Clock::now();
    while (Indexed(i) < want && Clock::now() - t0 < std::chrono::seconds(20))
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return std::chrono::duration<double>(Clock::now() - t0).count();
  }

  std::string schema_;
  std::unique_ptr<::cairn::testing::ServerProcess> servers_[2];
  std::unique_ptr<Client> clients_[2];
};

TEST_F(FleetTest, ACommitThroughOneServerIsQueryableOnTheOther) {
  ASSERT_TRUE(clients_[0]->CreateSession("drive", "drive", "sim").ok());
  std::vector<v1::Submap> submaps;
  for (int i = 0; i < 4; ++i)
    submaps.push_back(WireSubmap("drive/" + std::to_string(i), "drive", Street(3000, 20 + i), At(40.0 * i, 0, 0)));
  ASSERT_TRUE(clients_[0]->IngestSubmaps(submaps).ok());
  EXPECT_EQ(Indexed(1), 0u);
  ASSERT_TRUE(clients_[0]->CommitSession("drive").ok());
  EXPECT_EQ(Indexed(0), 4u) << "the committing server answers once it indexed";
  const double seconds = WaitIndexed(1, 4);
  ASSERT_EQ(Indexed(1), 4u) << "the other server never picked the commit up";
  std::printf("commit through server 0 queryable on server 1 after %.3f s\n", seconds);
  RecordProperty("commit_to_queryable_s", std::to_string(seconds));

  // The other server answers a query with the right submap.
  v1::Scan q;
  *q.mutable_cloud() = api::RawCloud(Street(3000, 22));
  v1::LocalizationResult r;
  auto st = clients_[1]->QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GT(r.candidates_size(), 0);
  EXPECT_EQ(r.candidates(0).submap_id(), "drive/2");

  // A removal through server 1 leaves server 0's index too.
  ASSERT_TRUE(clients_[1]->DeleteSession("drive").ok());
  const auto t0 = Clock::now();
  while (Indexed(0) != 0 && Clock::now() - t0 < std::chrono::seconds(20))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(Indexed(0), 0u);
}

TEST_F(FleetTest, EightSessionsIngestedAtOnceThroughTwoServersLandOnceAndIntact) {
  constexpr int kSessions = 8, kPerSession = 6;
  std::vector<std::vector<v1::Submap>> sent(kSessions);
  for (int s = 0; s < kSessions; ++s)
    for (int i = 0; i < kPerSession; ++i)
      sent[s].push_back(WireSubmap("s" + std::to_string(s) + "/" + std::to_string(i), "s" + std::to_string(s),
                                   Street(2000, 100 * s + i), At(50.0 * i, 300.0 * s, 0)));
  std::atomic<int> failures{0};
  const auto t0 = Clock::now();
  std::vector<std::thread> mappers;
  for (int s = 0; s < kSessions; ++s)
    mappers.emplace_back([&, s] {
      Client& c = *clients_[s % 2];  // half through each server
      const std::string id = "s" + std::to_string(s);
      if (!c.CreateSession(id, id, "sim").ok() || !c.IngestSubmaps(sent[s]).ok() || !c.CommitSession(id).ok())
        ++failures;
    });
  for (auto& t : mappers) t.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  ASSERT_EQ(failures.load(), 0);
  std::printf("8 sessions x %d submaps through 2 servers: %.2f s, %.1f submaps/s\n", kPerSession, seconds,
              kSessions * kPerSession / seconds);
  for (int i = 0; i < 2; ++i) {
    WaitIndexed(i, kSessions * kPerSession);
    EXPECT_EQ(Indexed(i), uint64_t(kSessions * kPerSession)) << "server " << i;
  }
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(clients_[1]->GetMapInfo(&info).ok());
  EXPECT_EQ(info.submap_count(), uint64_t(kSessions * kPerSession));
  EXPECT_EQ(info.sessions_size(), kSessions);
  // Every stored blob is the one sent, byte for byte.
  for (int s = 0; s < kSessions; ++s) {
    std::vector<std::string> ids;
    for (const auto& m : sent[s]) ids.push_back(m.id());
    std::vector<v1::Submap> got;
    ASSERT_TRUE(clients_[(s + 1) % 2]->GetSubmaps(ids, &got).ok());
    ASSERT_EQ(got.size(), sent[s].size());
    for (size_t i = 0; i < got.size(); ++i)
      EXPECT_EQ(got[i].geometry().draco().blob(), sent[s][i].geometry().draco().blob()) << got[i].id();
  }
}

TEST_F(FleetTest, AServerKilledMidIngestLosesNothingItAcknowledged) {
  ASSERT_TRUE(clients_[0]->CreateSession("bulk", "bulk", "sim").ok());
  std::vector<v1::Submap> submaps;
  for (int i = 0; i < 6; ++i)
    submaps.push_back(WireSubmap("bulk/" + std::to_string(i), "bulk", Street(2000, 300 + i), At(30.0 * i, 0, 0)));
  {  // three acknowledged batches through server 0, then it dies
    auto stub = v1::MapService::NewStub(clients_[0]->channel());
    grpc::ClientContext ctx;
    auto stream = stub->IngestSubmapsAcked(&ctx);
    for (int m = 0; m < 3; ++m) {
      v1::IngestSubmapsRequest req;
      *req.add_submaps() = submaps[m];
      ASSERT_TRUE(stream->Write(req));
      v1::IngestSubmapsAck ack;
      ASSERT_TRUE(stream->Read(&ack));
    }
    servers_[0]->Kill();
    ctx.TryCancel();
    stream->Finish();
  }
  // The mapper goes on through server 1: what server 0 acknowledged is there.
  client::IngestReport report;
  ASSERT_TRUE(clients_[1]->IngestSubmaps(submaps, &report).ok());
  EXPECT_EQ(std::set<std::string>(report.already_present_ids.begin(), report.already_present_ids.end()),
            (std::set<std::string>{"bulk/0", "bulk/1", "bulk/2"}));
  EXPECT_EQ(report.stored_ids.size(), 3u);
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(clients_[1]->CommitSession("bulk", &commit).ok());
  EXPECT_EQ(commit.submap_count(), 6u);
  EXPECT_EQ(commit.indexed_submaps(), 6u);
}

// A client given both servers goes on with the other when one is killed:
// queries keep being answered and an ingest resumes through the survivor.
TEST_F(FleetTest, AClientOfBothServersGoesOnWhenOneIsKilled) {
  ClientConfig cc;
  cc.target = servers_[0]->target() + "," + servers_[1]->target();
  cc.retry_backoff = std::chrono::milliseconds(100);
  cc.ingest_retries = 5;
  cc.ingest_batch_submaps = 1;
  Client both(cc);
  ASSERT_TRUE(both.WaitConnected(std::chrono::seconds(10)));
  ASSERT_TRUE(both.CreateSession("d", "d", "sim").ok());
  std::vector<v1::Submap> first, rest;
  for (int i = 0; i < 6; ++i)
    (i < 3 ? first : rest)
        .push_back(WireSubmap("d/" + std::to_string(i), "d", Street(2000, 700 + i), At(30.0 * i, 0, 0)));
  ASSERT_TRUE(both.IngestSubmaps(first).ok());
  ASSERT_NE(servers_[0]->Log().find("method=IngestSubmapsAcked"), std::string::npos)
      << "the client starts on the first address";
  servers_[0]->Kill();
  client::IngestReport report;
  auto st = both.IngestSubmaps(rest, &report);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(report.stored_ids.size() + report.already_present_ids.size(), 3u);
  ASSERT_TRUE(both.CommitSession("d").ok());
  v1::Scan q;
  *q.mutable_cloud() = api::RawCloud(Street(2000, 704));
  v1::LocalizationResult r;
  st = both.QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(r.candidates(0).submap_id(), "d/4");
  EXPECT_EQ(Indexed(1), 6u);
  EXPECT_NE(servers_[1]->Log().find("method=IngestSubmapsAcked"), std::string::npos) << "it went on with the other";
}

// Vehicles stream Localize and a mapper ingests through server 0 when it is
// SIGKILLed: both go on through server 1 from the same address list (given
// as names, resolved by the client), every scan gets an answer, and every
// submap is stored exactly once.
TEST_F(FleetTest, LocalizeStreamsAndAnIngestGoOnWhenTheirServerIsKilled) {
  ASSERT_TRUE(clients_[0]->CreateSession("base", "base", "sim").ok());
  std::vector<v1::Submap> base;
  for (int i = 0; i < 4; ++i)
    base.push_back(WireSubmap("base/" + std::to_string(i), "base", Street(2000, 800 + i), At(40.0 * i, 0, 0)));
  ASSERT_TRUE(clients_[0]->IngestSubmaps(base).ok());
  ASSERT_TRUE(clients_[0]->CommitSession("base").ok());
  WaitIndexed(1, 4);

  auto port = [](const std::string& target) { return target.substr(target.rfind(':') + 1); };
  ClientConfig cc;
  cc.target = "localhost:" + port(servers_[0]->target()) + ",localhost:" + port(servers_[1]->target());
  cc.retry_backoff = std::chrono::milliseconds(100);
  cc.ingest_retries = 5;
  cc.ingest_batch_submaps = 1;
  cc.localize_reconnects = 5;

  constexpr int kScans = 30;
  std::atomic<int> answered{0}, correct{0}, reconnects{0};
  std::atomic<bool> vehicle_ok{true}, killed{false};
  std::atomic<int64_t> killed_at_ns{0}, first_after_ns{0};
  std::string vehicle_error;
  std::thread vehicle([&] {
    Client c(cc);
    client::ResilientLocalize stream(c);
    for (int k = 0; k < kScans; ++k) {
      const int place = k % 4;
      v1::Scan scan;
      scan.set_sequence(k);
      *scan.mutable_cloud() = api::RawCloud(Street(2000, 800 + place));
      v1::LocalizationResult r;
      auto st = stream.Localize(scan, &r);
      if (!st.ok()) {
        vehicle_ok = false;
        vehicle_error = st.error_message();
        return;
      }
      ++answered;
      if (killed && first_after_ns == 0) first_after_ns = Clock::now().time_since_epoch().count();
      if (r.candidates_size() > 0 && r.candidates(0).submap_id() == "base/" + std::to_string(place)) ++correct;
      // Half of the scans go to server 0 before it dies.
      while (k == kScans / 2 && !killed) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    stream.Finish();
    reconnects = stream.reconnects();
  });

  Client mapper(cc);
  ASSERT_TRUE(mapper.CreateSession("m", "m", "sim").ok());
  std::vector<v1::Submap> first, rest;
  for (int i = 0; i < 8; ++i)
    (i < 4 ? first : rest)
        .push_back(WireSubmap("m/" + std::to_string(i), "m", Street(2000, 900 + i), At(0, 40.0 * i, 0)));
  ASSERT_TRUE(mapper.IngestSubmaps(first).ok());
  while (answered < kScans / 2 && vehicle_ok) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_NE(servers_[0]->Log().find("method=IngestSubmapsAcked"), std::string::npos)
      << "the mapper starts on the first address";
  servers_[0]->Kill();
  killed_at_ns = Clock::now().time_since_epoch().count();
  killed = true;
  const auto mapper_t0 = Clock::now();
  client::IngestReport report;
  auto st = mapper.IngestSubmaps(rest, &report);
  const double mapper_s = std::chrono::duration<double>(Clock::now() - mapper_t0).count();
  vehicle.join();
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_TRUE(vehicle_ok) << vehicle_error;
  EXPECT_EQ(answered, kScans) << "every scan got an answer";
  EXPECT_EQ(correct, kScans) << "and the right submap";
  EXPECT_GE(reconnects, 1) << "the stream moved to the other server";
  std::printf(
      "after SIGKILL of its server: the vehicle's next answer came %.3f s later (via the other server), the "
      "mapper's remaining 4 submaps were acknowledged within %.3f s\n",
      (first_after_ns - killed_at_ns) / 1e9, mapper_s);
  EXPECT_EQ(report.stored_ids.size() + report.already_present_ids.size(), 4u);
  ASSERT_TRUE(mapper.CommitSession("m").ok());
  std::vector<v1::Submap> got;
  std::vector<std::string> ids;
  for (int i = 0; i < 8; ++i) ids.push_back("m/" + std::to_string(i));
  ASSERT_TRUE(clients_[1]->GetSubmaps(ids, &got).ok());
  ASSERT_EQ(got.size(), 8u) << "every submap once";
  for (size_t i = 0; i < got.size(); ++i)
    EXPECT_EQ(got[i].geometry().draco().blob(), (i < 4 ? first[i] : rest[i - 4]).geometry().draco().blob());
  EXPECT_NE(servers_[1]->Log().find("method=Localize"), std::string::npos) << "the vehicle went on with server 1";
}

// A cairn-server on a PostgreSQL hot standby (pg_basebackup -R, started by
// scripts/with-postgres.sh --standby) serves the primary's map read-only.
TEST(FleetReplica, AServerOnAHotStandbyServesQueriesAndRefusesWrites) {
  CAIRN_NEED_BACKEND(std::string("postgresql"));
  const char* standby = std::getenv("CAIRN_POSTGRES_STANDBY_URL");
  if (!standby || !*standby) {
    if (::cairn::testing::PostgresRequired()) FAIL() << "CAIRN_REQUIRE_POSTGRES=1 but no CAIRN_POSTGRES_STANDBY_URL";
    GTEST_SKIP() << "no hot standby: run under scripts/with-postgres.sh --standby";
  }
  const std::string schema = ::cairn::testing::FreshSchema();
  ::cairn::testing::ServerProcess primary(
      {"--store", ::cairn::testing::PostgresUrl(), "--store-schema", schema, "--follow-ms", "100"});
  ASSERT_TRUE(primary.started()) << primary.error();
  ClientConfig pc;
  pc.target = primary.target();
  Client p(pc);
  ASSERT_TRUE(p.WaitConnected(std::chrono::seconds(10)));
  ASSERT_TRUE(p.CreateSession("base", "base", "sim").ok());
  std::vector<v1::Submap> submaps;
  for (int i = 0; i < 4; ++i)
    submaps.push_back(WireSubmap("base/" + std::to_string(i), "base", Street(3000, 40 + i), At(40.0 * i, 0, 0)));
  ASSERT_TRUE(p.IngestSubmaps(submaps).ok());
  ASSERT_TRUE(p.CommitSession("base").ok());

  // The schema reaches the standby by replication: retry until it is there
  // (up to 30 s: after a primary restart the standby reconnects within 5 s).
  std::unique_ptr<::cairn::testing::ServerProcess> replica;
  const int metrics_port = ::cairn::testing::FreeLoopbackPort();
  for (int attempt = 0; attempt < 300 && !(replica && replica->started()); ++attempt) {
    replica = std::make_unique<::cairn::testing::ServerProcess>(
        std::vector<std::string>{"--store", standby, "--store-schema", schema, "--follow-ms", "100",
                                 "--metrics-listen", "127.0.0.1:" + std::to_string(metrics_port)});
    if (!replica->started()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(replica->started()) << replica->error() << "\n" << replica->Log();
  ClientConfig rc;
  rc.target = replica->target();
  Client r(rc);
  ASSERT_TRUE(r.WaitConnected(std::chrono::seconds(10)));
  auto indexed = [&r] {
    v1::GetMapInfoResponse info;
    return r.GetMapInfo(&info).ok() ? info.indexed_submaps() : 0;
  };
  for (int i = 0; i < 2000 && indexed() < 4; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_EQ(indexed(), 4u);

  // The same answers as the primary's.
  v1::Scan q;
  *q.mutable_cloud() = api::RawCloud(Street(3000, 41));
  v1::LocalizationResult on_primary, on_replica;
  ASSERT_TRUE(p.QueryPlace(q, &on_primary).ok());
  ASSERT_TRUE(r.QueryPlace(q, &on_replica).ok());
  ASSERT_EQ(on_primary.candidates_size(), on_replica.candidates_size());
  for (int i = 0; i < on_primary.candidates_size(); ++i)
    EXPECT_EQ(on_primary.candidates(i).submap_id(), on_replica.candidates(i).submap_id());
  EXPECT_EQ(on_replica.candidates(0).submap_id(), "base/1");
  std::vector<v1::Submap> fetched;
  ASSERT_TRUE(r.GetSubmaps({"base/2"}, &fetched).ok());
  EXPECT_EQ(fetched.at(0).geometry().draco().blob(), submaps[2].geometry().draco().blob());

  // Writes are refused, naming the read-only store.
  auto st = r.CreateSession("late", "late", "sim");
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_NE(st.error_message().find("read-only replica"), std::string::npos) << st.error_message();
  EXPECT_EQ(r.IngestSubmaps(submaps).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  // A later commit on the primary reaches the replica's index.
  ASSERT_TRUE(p.CreateSession("more", "more", "sim").ok());
  ASSERT_TRUE(p.IngestSubmaps({WireSubmap("more/0", "more", Street(3000, 60), At(0, 500, 0))}).ok());
  const auto t0 = Clock::now();
  ASSERT_TRUE(p.CommitSession("more").ok());
  while (indexed() < 5 && Clock::now() - t0 < std::chrono::seconds(20))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(indexed(), 5u);
  std::printf("primary commit queryable on the replica's server after %.3f s (replay + one follow period)\n",
              std::chrono::duration<double>(Clock::now() - t0).count());

  // The replica says it is one, and how far it trails (caught up here: a
  // small lag), and how fresh its index is (within a few follow periods).
  const std::string metrics = ::cairn::testing::HttpGet(metrics_port, "/metrics");
  EXPECT_NE(metrics.find("cairn_store_read_only 1"), std::string::npos) << metrics;
  auto gauge = [&metrics](const std::string& name) {
    const size_t at = metrics.find("\n" + name + " ");
    return at == std::string::npos ? -2.0 : std::stod(metrics.substr(at + name.size() + 2));
  };
  const double lag = gauge("cairn_replica_lag_seconds"), age = gauge("cairn_index_age_seconds");
  EXPECT_GE(lag, 0.0) << metrics;
  EXPECT_LT(lag, 30.0) << metrics;
  EXPECT_GE(age, 0.0) << metrics;
  EXPECT_LT(age, 5.0) << metrics;
}

}  // namespace
}  // namespace cairn
