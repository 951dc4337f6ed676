// Crash test: a child ingests a session and is killed with SIGKILL at random
// points, repeatedly. After each kill, every submap it was told was stored
// is present and intact, no uncommitted session is visible to queries, and
// the store's integrity check passes; on SQLite and on PostgreSQL.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <set>
#include <sstream>

#include "store_fixture.h"
#include "support/store_backends.h"
#include "test_util.h"

namespace cairn {
namespace {

constexpr int kCount = 120, kBatch = 3;

struct ChildRun {
  std::string output;
  bool killed = false;
  int exit_code = -1;
};

// Runs the child; kills it after `kill_after_us` (0: let it finish).
ChildRun RunChild(const StoreConfig& db, bool commit, useconds_t kill_after_us) {
  int fds[2];
  EXPECT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    close(fds[0]);
    close(fds[1]);
    const std::string count = std::to_string(kCount), batch = std::to_string(kBatch);
    std::vector<const char*> args = {CAIRN_CRASH_CHILD, db.spec.c_str(), db.pg_schema.c_str(), "crash",
                                     count.c_str(), batch.c_str()};
    if (commit) args.push_back("commit");
    args.push_back(nullptr);
    execv(CAIRN_CRASH_CHILD, const_cast<char* const*>(args.data()));
    _exit(127);
  }
  close(fds[1]);
  ChildRun run;
  if (kill_after_us > 0) {
    usleep(kill_after_us);
    run.killed = kill(pid, SIGKILL) == 0;
  }
  char buf[4096];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) run.output.append(buf, static_cast<size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFSIGNALED(status)) {
    run.killed = true;
  } else {
    run.killed = false;
    run.exit_code = WEXITSTATUS(status);
  }
  return run;
}

// Ids acknowledged by complete "ACK a b" lines.
void ParseAcks(const std::string& out, std::set<int>* acked) {
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    if (in.eof()) break;  // a line without its newline was cut by the kill
    int a, b;
    if (std::sscanf(line.c_str(), "ACK %d %d", &a, &b) == 2)
      for (int i = a; i <= b; ++i) acked->insert(i);
  }
}

void VerifyStore(const StoreConfig& db, const std::set<int>& acked, bool committed) {
  auto store = OpenStore(db);
  ASSERT_TRUE(store.ok()) << store.error();
  ASSERT_EQ((*store)->IntegrityCheck().value(), "ok");
  for (int i : acked) {
    const SubmapRecord expect = test::MakeRecord("crash", i, 6000);
    auto r = (*store)->GetSubmap(expect.meta.id, /*include_uncommitted=*/true);
    ASSERT_TRUE(r.ok()) << "acknowledged submap lost: " << r.error();  // checksums are verified on read
    ASSERT_EQ(r->geometry, expect.geometry);
    ASSERT_EQ(r->descriptors, expect.descriptors);
    auto cloud = DecodeDraco(r->geometry);
    ASSERT_TRUE(cloud.ok()) << cloud.error();
    ASSERT_EQ(cloud->size(), 6000u);
  }
  auto visible = (*store)->ListSubmaps();
  ASSERT_TRUE(visible.ok());
  if (committed) {
    EXPECT_EQ(visible->size(), static_cast<size_t>(kCount));
  } else {
    EXPECT_TRUE(visible->empty()) << "an uncommitted session is visible to queries";
  }
}

class StoreCrash : public ::testing::TestWithParam<std::string> {};

TEST_P(StoreCrash, SigkillDuringIngestLosesNothingAcknowledged) {
  CAIRN_NEED_BACKEND(GetParam());
  test::TempDir dir;
  StoreConfig db;
  if (GetParam() == "postgresql") {
    db.spec = ::cairn::testing::PostgresUrl();
    db.pg_schema = ::cairn::testing::FreshSchema();
  } else {
    db.spec = dir.file("crash.db");
  }
  std::mt19937 rng(20261213);
  std::set<int> acked;
  int killed_mid_ingest = 0;
  for (int round = 0; round < 12; ++round) {
    const useconds_t delay = 2000 + rng() % 60000;
    const ChildRun run = RunChild(db, /*commit=*/false, delay);
    const size_t before = acked.size();
    ParseAcks(run.output, &acked);
    if (run.killed && acked.size() < static_cast<size_t>(kCount)) ++killed_mid_ingest;
    VerifyStore(db, acked, /*committed=*/false);
    if (HasFatalFailure()) return;
    EXPECT_GE(acked.size(), before);
  }
  EXPECT_GE(killed_mid_ingest, 6) << "the child finished too fast for the kills to land mid-ingest";
  // A final, uninterrupted run resumes the session and commits it.
  const ChildRun last = RunChild(db, /*commit=*/true, 0);
  ASSERT_EQ(last.exit_code, 0) << last.output;
  ASSERT_NE(last.output.find("COMMITTED"), std::string::npos);
  ParseAcks(last.output, &acked);
  EXPECT_EQ(acked.size(), static_cast<size_t>(kCount));
  VerifyStore(db, acked, /*committed=*/true);
}

INSTANTIATE_TEST_SUITE_P(Backends, StoreCrash, ::testing::Values("sqlite", "postgresql"),
                         ::cairn::testing::BackendName);

}  // namespace
}  // namespace cairn
