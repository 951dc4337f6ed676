// cairn-map backup / restore, online, on both backends: a backup taken
// while the server runs and another session is being ingested, restored into
// an empty store, gives a server whose answers are identical: the same
// sessions, the same submap bytes, the same place candidates and scores and
// pose priors. The session still open during the backup is not in it.
#include <google/protobuf/util/field_comparator.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>

#include "api/convert.h"
#include "client/cairn_client.h"
#include "support/server_process.h"
#include "support/store_backends.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

using client::Client;
using testing::At;
using testing::Street;
using testing::WireSubmap;

int RunMap(const std::string& args, std::string* out) {
  const std::string cmd = std::string(CAIRN_MAP_BIN) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out->append(buf, n);
  const int rc = pclose(p);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// Equal up to the last bits of doubles: a pose read back from a store is
// rebuilt from its quaternion, so a copied submap's pose and what is
// computed from it match to ~1e-16, not bit for bit. Bytes, ids, order and
// counts must match exactly.
std::string Differences(const google::protobuf::Message& a, const google::protobuf::Message& b) {
  google::protobuf::util::DefaultFieldComparator cmp;
  cmp.set_float_comparison(google::protobuf::util::DefaultFieldComparator::APPROXIMATE);
  cmp.SetDefaultFractionAndMargin(1e-9, 1e-15);
  google::protobuf::util::MessageDifferencer diff;
  diff.set_field_comparator(&cmp);
  std::string report;
  diff.ReportDifferencesToString(&report);
  return diff.Compare(a, b) ? "" : report;
}

class BackupTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    CAIRN_NEED_BACKEND(GetParam());
    dir_ = std::filesystem::temp_directory_path() / ("cairn-backup-" + ::cairn::testing::FreshSchema());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  // The store argument for the server and cairn-map, and the server flags.
  std::vector<std::string> StoreFlags(const std::string& name, std::string* spec, std::string* schema_flag) {
    if (GetParam() == "sqlite") {
      *spec = (dir_ / (name + ".db")).string();
      schema_flag->clear();
      return {"--store", *spec};
    }
    *spec = ::cairn::testing::PostgresUrl();
    const std::string schema = ::cairn::testing::FreshSchema() + name;
    *schema_flag = " --store-schema " + schema;
    return {"--store", *spec, "--store-schema", schema};
  }
  std::filesystem::path dir_;
};

TEST_P(BackupTest, ARestoredBackupAnswersLikeTheOriginal) {
  std::string spec, schema_flag;
  ::cairn::testing::ServerProcess original(StoreFlags("original", &spec, &schema_flag));
  ASSERT_TRUE(original.started()) << original.error();
  client::ClientConfig cc;
  cc.target = original.target();
  Client a(cc);
  ASSERT_TRUE(a.WaitConnected(std::chrono::seconds(10)));
  std::vector<v1::Submap> sent;
  for (int s = 0; s < 2; ++s) {
    const std::string session = "drive-" + std::to_string(s);
    ASSERT_TRUE(a.CreateSession(session, session, "sim").ok());
    std::vector<v1::Submap> batch;
    for (int i = 0; i < 5; ++i)
      batch.push_back(WireSubmap(session + "/" + std::to_string(i), session, Street(2000, 300 + 10 * s + i),
                                 At(35.0 * i, 60.0 * s, 0, 0.2 * i)));
    ASSERT_TRUE(a.IngestSubmaps(batch).ok());
    ASSERT_TRUE(a.CommitSession(session).ok());
    sent.insert(sent.end(), batch.begin(), batch.end());
  }
  // A mapper is mid-ingest while the backup runs.
  ASSERT_TRUE(a.CreateSession("live", "live", "sim").ok());
  ASSERT_TRUE(a.IngestSubmaps({WireSubmap("live/0", "live", Street(2000, 399), At(0, 200, 0))}).ok());

  const std::string backup = (dir_ / "backup.db").string();
  std::string out;
  ASSERT_EQ(RunMap("backup --store '" + spec + "'" + schema_flag + " --out " + backup, &out), 0) << out;
  EXPECT_NE(out.find("2 sessions copied"), std::string::npos) << out;
  EXPECT_NE(out.find("1 open sessions left out"), std::string::npos) << out;
  ASSERT_TRUE(a.IngestSubmaps({WireSubmap("live/1", "live", Street(2000, 398), At(30, 200, 0))}).ok())
      << "the server went on ingesting";

  std::string restored_spec, restored_schema_flag;
  const auto restored_flags = StoreFlags("restored", &restored_spec, &restored_schema_flag);
  out.clear();
  ASSERT_EQ(RunMap("restore --backup " + backup + " --store '" + restored_spec + "'" + restored_schema_flag, &out), 0)
      << out;
  out.clear();
  ASSERT_EQ(RunMap("restore --backup " + backup + " --store '" + restored_spec + "'" + restored_schema_flag, &out), 0)
      << out;
  EXPECT_NE(out.find("0 sessions copied, 2 already there"), std::string::npos) << "a rerun is a no-op: " << out;

  ::cairn::testing::ServerProcess copy(restored_flags);
  ASSERT_TRUE(copy.started()) << copy.error();
  cc.target = copy.target();
  Client b(cc);
  ASSERT_TRUE(b.WaitConnected(std::chrono::seconds(10)));

  std::vector<v1::Session> sa, sb;
  ASSERT_TRUE(a.ListSessions(&sa).ok());
  ASSERT_TRUE(b.ListSessions(&sb).ok());
  ASSERT_EQ(sb.size(), 2u) << "the open session is not in the backup";
  for (const auto& s : sb) {
    auto it = std::find_if(sa.begin(), sa.end(), [&](const v1::Session& x) { return x.id() == s.id(); });
    ASSERT_NE(it, sa.end());
    EXPECT_EQ(it->DebugString(), s.DebugString());
  }
  std::vector<std::string> ids;
  for (const auto& m : sent) ids.push_back(m.id());
  std::vector<v1::Submap> ga, gb;
  ASSERT_TRUE(a.GetSubmaps(ids, &ga).ok());
  ASSERT_TRUE(b.GetSubmaps(ids, &gb).ok());
  ASSERT_EQ(ga.size(), gb.size());
  for (size_t i = 0; i < ga.size(); ++i) {
    EXPECT_EQ(Differences(ga[i], gb[i]), "") << ids[i];
    EXPECT_EQ(ga[i].geometry().draco().blob(), gb[i].geometry().draco().blob()) << ids[i];
  }

  for (int s = 0; s < 2; ++s)
    for (int i = 0; i < 5; ++i) {
      v1::Scan q;
      *q.mutable_cloud() = api::RawCloud(Street(2000, 300 + 10 * s + i));
      v1::LocalizationResult ra, rb;
      ASSERT_TRUE(a.QueryPlace(q, &ra).ok());
      ASSERT_TRUE(b.QueryPlace(q, &rb).ok());
      ra.clear_timing();
      rb.clear_timing();
      EXPECT_EQ(Differences(ra, rb), "") << "query " << s << "/" << i;
      ASSERT_GT(ra.candidates_size(), 0);
      EXPECT_EQ(ra.candidates(0).submap_id(), "drive-" + std::to_string(s) + "/" + std::to_string(i));
    }
}

INSTANTIATE_TEST_SUITE_P(Backends, BackupTest, ::testing::Values("sqlite", "postgresql"),
                         ::cairn::testing::BackendName);

}  // namespace
}  // namespace cairn
