#include <gtest/gtest.h>

#include <thread>

#include "store_fixture.h"
#include "support/store_backends.h"
#include "test_util.h"

namespace cairn {
namespace {

using test::MakeRecord;

// One suite, every backend: the same semantics on SQLite and PostgreSQL.
class StoreTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    CAIRN_NEED_BACKEND(GetParam());
    if (GetParam() == "postgresql") {
      config_.spec = ::cairn::testing::PostgresUrl();
      config_.pg_schema = ::cairn::testing::FreshSchema();
    } else {
      config_.spec = dir_.file("map.db");
    }
  }
  // The test's store; reopening gives the same one (as after a restart).
  std::unique_ptr<MapStore> Open() {
    auto s = OpenStore(config_);
    EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error());
    return s.ok() ? std::move(s).value() : nullptr;
  }

  test::TempDir dir_;
  StoreConfig config_;
};

Session MakeSession(const std::string& id) { return Session{id, "drive " + id, "HDL-64E"}; }

TEST_P(StoreTest, SessionLifecycleAndVisibility) {
  auto store = Open();
  ASSERT_NE(store, nullptr);
  auto s = store->CreateSession(MakeSession("s1"));
  ASSERT_TRUE(s.ok()) << s.error();
  EXPECT_EQ(s->state, SessionState::kOpen);
  EXPECT_GT(s->created_ns, 0);

  std::vector<SubmapRecord> batch;
  for (int i = 0; i < 5; ++i) batch.push_back(MakeRecord("s1", i));
  auto put = store->PutSubmaps(batch);
  ASSERT_TRUE(put.ok()) << put.error();
  for (auto o : *put) EXPECT_EQ(o, PutOutcome::kStored);

  // Open sessions are invisible to queries.
  EXPECT_EQ(store->ListSubmaps()->size(), 0u);
  EXPECT_FALSE(store->GetSubmap("s1/0").ok());
  SubmapFilter ingest;
  ingest.include_uncommitted = true;
  EXPECT_EQ(store->ListSubmaps(ingest)->size(), 5u);
  EXPECT_EQ(store->Summary()->submaps, 0u);

  ASSERT_TRUE(store->CommitSession("s1").ok());
  ASSERT_TRUE(store->CommitSession("s1").ok());  // idempotent
  EXPECT_EQ(store->ListSubmaps()->size(), 5u);
  auto r = store->GetSubmap("s1/3");
  ASSERT_TRUE(r.ok()) << r.error();
  const SubmapRecord expect = MakeRecord("s1", 3);
  EXPECT_EQ(r->geometry, expect.geometry);
  EXPECT_EQ(r->descriptors, expect.descriptors);
  EXPECT_EQ(r->local_features, expect.local_features);
  EXPECT_LT((r->meta.origin.matrix() - expect.meta.origin.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(r->meta.point_count, expect.meta.point_count);
  ASSERT_TRUE(DecodeDraco(r->geometry).ok());

  // A committed session cannot be written to or resumed.
  auto late = store->PutSubmaps({MakeRecord("s1", 9)});
  ASSERT_FALSE(late.ok());
  EXPECT_NE(late.error().find("committed"), std::string::npos) << late.error();
  EXPECT_FALSE(store->CreateSession(MakeSession("s1")).ok());
  EXPECT_FALSE(store->AbortSession("s1").ok());

  auto summary = store->Summary();
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->sessions_committed, 1u);
  EXPECT_EQ(summary->submaps, 5u);
  EXPECT_EQ(summary->points, 5u * 2000);
  ASSERT_EQ(summary->descriptor_kinds.size(), 1u);
  EXPECT_EQ(summary->descriptor_kinds[0], "test_kind");
  EXPECT_EQ(store->IntegrityCheck().value(), "ok");
}

TEST_P(StoreTest, IdempotentPutsAndConflicts) {
  auto store = Open();
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->CreateSession(MakeSession("s")).ok());
  ASSERT_TRUE(store->PutSubmaps({MakeRecord("s", 0), MakeRecord("s", 1)}).ok());
  auto again = store->PutSubmaps({MakeRecord("s", 1), MakeRecord("s", 2)});
  ASSERT_TRUE(again.ok()) << again.error();
  EXPECT_EQ((*again)[0], PutOutcome::kAlreadyPresent);
  EXPECT_EQ((*again)[1], PutOutcome::kStored);

  SubmapRecord changed = MakeRecord("s", 1);
  changed.meta.time_ns += 1;
  // The batch is all or nothing: the valid record 3 must not land.
  auto conflict = store->PutSubmaps({MakeRecord("s", 3), changed});
  ASSERT_FALSE(conflict.ok());
  EXPECT_NE(conflict.error().find("different submap"), std::string::npos) << conflict.error();
  EXPECT_NE(conflict.error().find("s/1"), std::string::npos);
  SubmapFilter all;
  all.include_uncommitted = true;
  EXPECT_EQ(store->ListSubmaps(all)->size(), 3u);

  SubmapRecord changed_blob = MakeRecord("s", 0);
  changed_blob.descriptors["test_kind"][0] ^= 1;
  EXPECT_FALSE(store->PutSubmaps({changed_blob}).ok());

  auto orphan = store->PutSubmaps({MakeRecord("nosuch", 0)});
  ASSERT_FALSE(orphan.ok());
  EXPECT_NE(orphan.error().find("create the session first"), std::string::npos);
  SubmapRecord empty = MakeRecord("s", 7);
  empty.geometry.clear();
  EXPECT_FALSE(store->PutSubmaps({empty}).ok());
}

TEST_P(StoreTest, ResumeAbortDeleteAndReopen) {
  {
    auto store = Open();
    ASSERT_NE(store, nullptr);
    ASSERT_TRUE(store->CreateSession(MakeSession("a")).ok());
    ASSERT_TRUE(store->PutSubmaps({MakeRecord("a", 0)}).ok());
    ASSERT_TRUE(store->CreateSession(MakeSession("b")).ok());
    ASSERT_TRUE(store->PutSubmaps({MakeRecord("b", 0)}).ok());
  }
  auto store = Open();  // as after a restart
  ASSERT_NE(store, nullptr);
  // Resume needs the same fields.
  Session other = MakeSession("a");
  other.sensor = "OS1-64";
  EXPECT_FALSE(store->CreateSession(other).ok());
  auto resumed = store->CreateSession(MakeSession("a"));
  ASSERT_TRUE(resumed.ok());
  ASSERT_TRUE(store->PutSubmaps({MakeRecord("a", 0), MakeRecord("a", 1)}).ok());
  ASSERT_TRUE(store->CommitSession("a").ok());
  ASSERT_TRUE(store->AbortSession("b").ok());
  EXPECT_FALSE(store->GetSession("b").ok());
  SubmapFilter all;
  all.include_uncommitted = true;
  EXPECT_EQ(store->ListSubmaps(all)->size(), 2u);
  ASSERT_TRUE(store->DeleteSession("a").ok());
  EXPECT_EQ(store->ListSubmaps(all)->size(), 0u);
  EXPECT_EQ(store->IntegrityCheck().value(), "ok");
  EXPECT_FALSE(store->DeleteSession("a").ok());
}

TEST_P(StoreTest, RegionFilterAndDescriptorUpdate) {
  auto store = Open();
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->CreateSession(MakeSession("r")).ok());
  std::vector<SubmapRecord> batch;
  for (int i = 0; i < 20; ++i) batch.push_back(MakeRecord("r", i));  // origins at x = 5 i, extent +-20 m
  ASSERT_TRUE(store->PutSubmaps(batch).ok());
  ASSERT_TRUE(store->CommitSession("r").ok());
  SubmapFilter f;
  f.intersects = Aabb{Eigen::Vector3f(48, -1, -10), Eigen::Vector3f(52, 1, 10)};
  auto hits = store->ListSubmaps(f);
  ASSERT_TRUE(hits.ok()) << hits.error();
  size_t expected = 0;
  for (const auto& r : batch)
    if (r.meta.bounds_map.max.x() >= 48 && r.meta.bounds_map.min.x() <= 52 && r.meta.bounds_map.max.y() >= -1 &&
        r.meta.bounds_map.min.y() <= 1)
      ++expected;
  EXPECT_EQ(hits->size(), expected);
  EXPECT_GE(expected, 6u);
  EXPECT_LT(expected, 20u);

  ASSERT_TRUE(store->PutDescriptor("r/4", "scan_context", "xyz").ok());
  EXPECT_EQ(store->GetSubmap("r/4")->descriptors.at("scan_context"), "xyz");
  EXPECT_FALSE(store->PutDescriptor("r/404", "scan_context", "xyz").ok());
}

// Two handles on one store are two servers on one map: each sees what the
// other committed, batches of different sessions interleave, and the
// handle survives its database connection being cut.
TEST_P(StoreTest, TwoHandlesShareOneMap) {
  auto a = Open(), b = Open();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  ASSERT_TRUE(a->CreateSession(MakeSession("x")).ok());
  ASSERT_TRUE(b->CreateSession(MakeSession("y")).ok());
  Status sa, sb;
  std::thread ta([&] {
    for (int i = 0; i < 6 && sa.ok(); i += 2) {
      auto p = a->PutSubmaps({MakeRecord("x", i), MakeRecord("x", i + 1)});
      if (!p) sa = MakeError(p.error());
    }
  });
  std::thread tb([&] {
    for (int i = 0; i < 6 && sb.ok(); i += 2) {
      auto p = b->PutSubmaps({MakeRecord("y", i), MakeRecord("y", i + 1)});
      if (!p) sb = MakeError(p.error());
    }
  });
  ta.join();
  tb.join();
  ASSERT_TRUE(sa.ok()) << sa.error();
  ASSERT_TRUE(sb.ok()) << sb.error();
  EXPECT_EQ(b->ListSubmaps()->size(), 0u);
  ASSERT_TRUE(a->CommitSession("x").ok());
  EXPECT_EQ(b->ListSubmaps()->size(), 6u) << "a commit through one handle is visible through the other";
  ASSERT_TRUE(b->CommitSession("y").ok());
  auto all = a->ListSubmapBlobs();
  ASSERT_TRUE(all.ok()) << all.error();
  ASSERT_EQ(all->size(), 12u);
  for (const auto& r : *all) {
    const auto dash = r.meta.id.find('/');
    const SubmapRecord expect = MakeRecord(r.meta.id.substr(0, dash), std::stoi(r.meta.id.substr(dash + 1)));
    EXPECT_EQ(r.descriptors, expect.descriptors) << r.meta.id;
  }
  EXPECT_EQ(a->IntegrityCheck().value(), "ok");
}

// Large derived blobs are read one submap at a time: ListSubmapBlobs leaves
// the kinds it is told to skip out, for the whole map and for one session;
// GetSubmap still returns them.
TEST_P(StoreTest, ListSubmapBlobsSkipsTheKindsItIsToldTo) {
  auto store = Open();
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->CreateSession(MakeSession("k")).ok());
  std::vector<SubmapRecord> batch = {MakeRecord("k", 0), MakeRecord("k", 1)};
  for (auto& r : batch) r.local_features["big_derived"] = std::string(4096, 'z');
  ASSERT_TRUE(store->PutSubmaps(batch).ok());
  ASSERT_TRUE(store->CommitSession("k").ok());
  SubmapFilter f;
  f.skip_kinds = {"big_derived", "no_such_kind"};
  for (bool one_session : {false, true}) {
    if (one_session) f.session_id = "k";
    auto listed = store->ListSubmapBlobs(f);
    ASSERT_TRUE(listed.ok()) << listed.error();
    ASSERT_EQ(listed->size(), 2u);
    for (const auto& r : *listed) {
      EXPECT_EQ(r.local_features.count("big_derived"), 0u) << r.meta.id;
      EXPECT_EQ(r.local_features.count("test_features"), 1u) << r.meta.id;
      EXPECT_EQ(r.descriptors.count("test_kind"), 1u) << r.meta.id;
    }
  }
  auto all = store->ListSubmapBlobs();
  ASSERT_TRUE(all.ok()) << all.error();
  for (const auto& r : *all) EXPECT_EQ(r.local_features.count("big_derived"), 1u) << r.meta.id;
  auto one = store->GetSubmap("k/1");
  ASSERT_TRUE(one.ok()) << one.error();
  EXPECT_EQ(one->local_features.at("big_derived"), std::string(4096, 'z'));
}

// An embedded SQLite store has no connection to lose: PostgreSQL only.
TEST(PostgresStore, RecoversAfterItsDatabaseConnectionIsCut) {
  CAIRN_NEED_BACKEND(std::string("postgresql"));
  // The store's connection carries a name of its own, so only it is cut:
  // other tests share this PostgreSQL.
  const std::string schema = ::cairn::testing::FreshSchema();
  const std::string url = std::string(::cairn::testing::PostgresUrl()) + "?application_name=cut_" + schema;
  auto opened = OpenStore({url, schema});
  ASSERT_TRUE(opened.ok()) << opened.error();
  auto& store = *opened;
  ASSERT_TRUE(store->CreateSession(MakeSession("c")).ok());
  // Cut it from the server side, as a PostgreSQL restart or a dropped link does.
  const std::string cmd = std::string("/usr/lib/postgresql/15/bin/psql -q '") + ::cairn::testing::PostgresUrl() +
                          "' -tAc \"SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity WHERE "
                          "application_name = 'cut_" + schema + "'\" | grep -qx 1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << "the store's connection was not found to cut";
  auto first = store->GetSession("c");
  if (!first.ok()) {
    EXPECT_NE(first.error().find("connection"), std::string::npos) << first.error();
    EXPECT_TRUE(first.retryable()) << "a lost connection is worth a retry";
  }
  auto again = store->GetSession("c");  // reconnected
  ASSERT_TRUE(again.ok()) << again.error();
  EXPECT_EQ(again->id, "c");
}

INSTANTIATE_TEST_SUITE_P(Backends, StoreTest, ::testing::Values("sqlite", "postgresql"),
                         ::cairn::testing::BackendName);

TEST(SqliteStore, RejectsNewerSchemaAndBadPath) {
  test::TempDir dir;
  EXPECT_FALSE(OpenSqliteStore({dir.file("no/such/dir/map.db")}).ok());
  EXPECT_FALSE(OpenSqliteStore({""}).ok());
  EXPECT_FALSE(OpenStore({"postgresql://nobody@127.0.0.1:1/none"}).ok()) << "no server on port 1";
  EXPECT_FALSE(OpenPostgresStore({"postgresql://x@127.0.0.1:1/y", "Bad-Schema"}).ok());
}

}  // namespace
}  // namespace cairn
