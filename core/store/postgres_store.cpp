// MapStore on PostgreSQL 15 + PostGIS 3: the store several servers share.
// Same semantics as the SQLite store (a session becomes visible atomically
// on commit, a batch is all or nothing, an identical re-send is a no-op, an
// Ok is durable: synchronous_commit stays on). Footprints are PostGIS boxes
// with a GiST index for region queries; the schema is versioned in
// schema_version with forward-only migrations. libpqxx stays in this file.
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <pqxx/pqxx>
#include <sys/socket.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>

#include "common/crc32.h"
#include "store/map_store.h"

namespace cairn {
namespace {

// Migration i brings the schema from version i to i + 1. Append only.
// `@` stands for the store's schema name.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE @.sessions(
  id TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  sensor TEXT NOT NULL,
  state SMALLINT NOT NULL,          -- 0 open, 1 committed
  created_ns BIGINT NOT NULL,
  committed_ns BIGINT
);
CREATE TABLE @.submaps(
  id TEXT PRIMARY KEY,
  session_id TEXT NOT NULL REFERENCES @.sessions(id) ON DELETE CASCADE,
  tx DOUBLE PRECISION NOT NULL, ty DOUBLE PRECISION NOT NULL, tz DOUBLE PRECISION NOT NULL,
  qx DOUBLE PRECISION NOT NULL, qy DOUBLE PRECISION NOT NULL, qz DOUBLE PRECISION NOT NULL,
  qw DOUBLE PRECISION NOT NULL,
  min_x DOUBLE PRECISION NOT NULL, min_y DOUBLE PRECISION NOT NULL, min_z DOUBLE PRECISION NOT NULL,
  max_x DOUBLE PRECISION NOT NULL, max_y DOUBLE PRECISION NOT NULL, max_z DOUBLE PRECISION NOT NULL,
  point_count BIGINT NOT NULL,
  time_ns BIGINT NOT NULL,
  geometry BYTEA NOT NULL,
  geometry_crc BIGINT NOT NULL,
  footprint public.geometry(Polygon, 0) NOT NULL  -- map-frame x/y box
);
CREATE INDEX submaps_by_session ON @.submaps(session_id);
CREATE INDEX submaps_footprint ON @.submaps USING GIST(footprint);
-- role 1: descriptor, 2: local features.
CREATE TABLE @.submap_blobs(
  submap_id TEXT NOT NULL REFERENCES @.submaps(id) ON DELETE CASCADE,
  role SMALLINT NOT NULL,
  kind TEXT NOT NULL,
  data BYTEA NOT NULL,
  crc BIGINT NOT NULL,
  PRIMARY KEY(submap_id, role, kind)
);
)sql",
    // 2: the change cursor servers follow (commit_seq per commit, epoch per removal).
    R"sql(
ALTER TABLE @.sessions ADD COLUMN commit_seq BIGINT;
CREATE TABLE @.map_changes(id INTEGER PRIMARY KEY CHECK(id = 0), epoch BIGINT NOT NULL, commit_seq BIGINT NOT NULL);
INSERT INTO @.map_changes VALUES(0, 0, 0);
)sql",
};
constexpr int kSchemaVersion = sizeof(kMigrations) / sizeof(kMigrations[0]);
constexpr int kDescriptorRole = 1, kLocalFeatureRole = 2;
constexpr const char* kSubmapColumns =
    "m.id, m.session_id, m.tx, m.ty, m.tz, m.qx, m.qy, m.qz, m.qw, m.min_x, m.min_y, m.min_z, m.max_x, m.max_y, "
    "m.max_z, m.point_count, m.time_ns";

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string Bytes(const pqxx::field& f) {
  const pqxx::binarystring b(f);
  return b.str();
}

std::string WithSchema(std::string sql, const std::string& schema) {
  for (size_t at = sql.find('@'); at != std::string::npos; at = sql.find('@', at + schema.size()))
    sql.replace(at, 1, schema);
  return sql;
}

Session ReadSession(const pqxx::row& r) {
  Session s;
  s.id = r[0].as<std::string>();
  s.name = r[1].as<std::string>();
  s.sensor = r[2].as<std::string>();
  s.state = r[3].as<int>() == 1 ? SessionState::kCommitted : SessionState::kOpen;
  s.created_ns = r[4].as<int64_t>();
  return s;
}

Submap ReadSubmap(const pqxx::row& r) {
  Submap m;
  m.id = r[0].as<std::string>();
  m.session_id = r[1].as<std::string>();
  const Eigen::Quaterniond q(r[8].as<double>(), r[5].as<double>(), r[6].as<double>(), r[7].as<double>());
  m.origin = PoseFromQuaternion(q, Eigen::Vector3d(r[2].as<double>(), r[3].as<double>(), r[4].as<double>()));
  m.bounds_map.min = Eigen::Vector3d(r[9].as<double>(), r[10].as<double>(), r[11].as<double>()).cast<float>();
  m.bounds_map.max = Eigen::Vector3d(r[12].as<double>(), r[13].as<double>(), r[14].as<double>()).cast<float>();
  m.point_count = r[15].as<uint64_t>();
  m.time_ns = r[16].as<int64_t>();
  return m;
}

using Clock = std::chrono::steady_clock;

// Milliseconds since the socket last received data, or -1 when the kernel
// cannot tell (a Unix socket).
int64_t SilentMs(int fd) {
  tcp_info info{};
  socklen_t len = sizeof(info);
  if (getsockopt(fd, IPPROTO_TCP, TCP_INFO, &info, &len) != 0) return -1;
  return info.tcpi_last_data_recv;
}

// A database that stops answering (SIGSTOP, a hung host, a cut network
// path that still ACKs) leaves a libpq call blocked forever: TCP keepalives
// pass while the kernel answers for a stopped process. The watchdog cuts
// the socket of a call that has heard nothing from the database for
// `silence`, so the call fails as a lost connection (retryable) and the
// next one reconnects. It watches for silence, not call length: streaming
// a large map for minutes is fine as long as bytes keep arriving.
class CallWatchdog {
 public:
  explicit CallWatchdog(std::chrono::milliseconds silence) : silence_(silence), thread_([this] { Loop(); }) {}
  ~CallWatchdog() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  void Begin(int fd) {
    std::lock_guard lock(mu_);
    fd_ = fd;
    since_ = Clock::now();
    fired_ = false;
    cv_.notify_all();
  }
  // True when the watchdog cut this call.
  bool End() {
    std::lock_guard lock(mu_);
    fd_ = -1;
    return fired_;
  }
  std::chrono::milliseconds silence() const { return silence_; }

 private:
  void Loop() {
    std::unique_lock lock(mu_);
    while (!stop_) {
      if (fd_ < 0) {
        cv_.wait(lock);
        continue;
      }
      cv_.wait_for(lock, std::chrono::milliseconds(100));
      if (fd_ < 0 || Clock::now() - since_ < silence_) continue;
      const int64_t silent = SilentMs(fd_);
      if (silent >= 0 && silent < silence_.count()) continue;  // still receiving
      ::shutdown(fd_, SHUT_RDWR);  // the blocked recv returns; the fd stays libpq's to close
      fired_ = true;
      fd_ = -1;
    }
  }

  const std::chrono::milliseconds silence_;
  std::mutex mu_;
  std::condition_variable cv_;
  int fd_ = -1;
  Clock::time_point since_;
  bool fired_ = false;
  bool stop_ = false;
  std::thread thread_;
};

// libpq's connect_timeout bounds a connection attempt to a database that
// accepts TCP but never answers; the URL's own value wins.
std::string WithConnectTimeout(const std::string& url, int seconds) {
  if (seconds <= 0 || url.find("connect_timeout") != std::string::npos) return url;
  const std::string kv = "connect_timeout=" + std::to_string(seconds);
  if (url.rfind("postgresql://", 0) == 0 || url.rfind("postgres://", 0) == 0)
    return url + (url.find('?') == std::string::npos ? "?" : "&") + kv;
  return url + " " + kv;  // key=value form
}

class PostgresStore final : public MapStore {
 public:
  PostgresStore(std::unique_ptr<pqxx::connection> conn, const PostgresStoreConfig& config, std::string url,
                std::string where)
      : conn_(std::move(conn)),
        url_(std::move(url)),
        schema_(config.schema),
        where_(std::move(where)),
        watchdog_(std::chrono::milliseconds(config.silence_timeout_ms)),
        mutex_wait_(std::chrono::milliseconds(config.silence_timeout_ms) * 2) {}

  Status Init() {
    return Guard("opening the store", [&]() -> Status {
      {
        pqxx::nontransaction n(*conn_);
        read_only_ = n.exec1("SELECT pg_is_in_recovery()")[0].as<bool>();
      }
      if (read_only_) return CheckReplicaSchema();
      pqxx::work w(*conn_);
      w.exec0("CREATE SCHEMA IF NOT EXISTS " + schema_);
      if (w.exec1("SELECT count(*) FROM pg_extension WHERE extname = 'postgis'")[0].as<int>() == 0)
        w.exec0("CREATE EXTENSION IF NOT EXISTS postgis");
      w.exec0("CREATE TABLE IF NOT EXISTS " + schema_ + ".schema_version(version INTEGER NOT NULL)");
      // Serialises migrations between servers starting at once.
      w.exec0("LOCK TABLE " + schema_ + ".schema_version IN EXCLUSIVE MODE");
      auto v = w.exec("SELECT version FROM " + schema_ + ".schema_version");
      if (v.empty()) w.exec0("INSERT INTO " + schema_ + ".schema_version VALUES(0)");
      const int version = v.empty() ? 0 : v[0][0].as<int>();
      if (version > kSchemaVersion)
        return MakeError(where_ + ": schema version " + std::to_string(version) + " is newer than this build (" +
                         std::to_string(kSchemaVersion) + "); upgrade cairn");
      for (int i = version; i < kSchemaVersion; ++i) {
        w.exec0(WithSchema(kMigrations[i], schema_));
        w.exec0("UPDATE " + schema_ + ".schema_version SET version = " + std::to_string(i + 1));
      }
      w.commit();
      return Status::Ok();
    });
  }

  bool read_only() const override { return read_only_; }

  Result<Session> CreateSession(const Session& s) override {
    if (s.id.empty()) return MakeError("CreateSession: session id is empty");
    if (read_only_) return ReadOnlyError("CreateSession");
    return GuardResult<Session>("CreateSession", [&]() -> Result<Session> {
      pqxx::work w(*conn_);
      auto existing = w.exec_params(Sql("SELECT id, name, sensor, state, created_ns FROM @.sessions WHERE id = $1 "
                                        "FOR UPDATE"),
                                    s.id);
      if (!existing.empty()) {
        const Session e = ReadSession(existing[0]);
        if (e.state == SessionState::kCommitted)
          return MakeError("CreateSession: session '" + s.id + "' is already committed; use a new session id");
        if (e.name != s.name || e.sensor != s.sensor)
          return MakeError("CreateSession: open session '" + s.id + "' exists with a different name or sensor");
        return e;  // resume
      }
      Session created = s;
      created.state = SessionState::kOpen;
      if (created.created_ns == 0) created.created_ns = NowNs();
      // ON CONFLICT: another server created it between our read and write.
      auto inserted =
          w.exec_params(Sql("INSERT INTO @.sessions(id, name, sensor, state, created_ns) VALUES($1, $2, $3, 0, $4) "
                            "ON CONFLICT (id) DO NOTHING"),
                        created.id, created.name, created.sensor, created.created_ns);
      if (inserted.affected_rows() == 0)
        return MakeError("CreateSession: session '" + s.id + "' was created concurrently; retry to resume it");
      w.commit();
      return created;
    });
  }

  Result<Session> GetSession(const std::string& id) override {
    return GuardResult<Session>("GetSession", [&]() -> Result<Session> {
      pqxx::read_transaction r(*conn_);
      return GetSessionIn(r, id);
    });
  }

  Result<std::vector<Session>> ListSessions() override {
    return GuardResult<std::vector<Session>>("ListSessions", [&]() -> Result<std::vector<Session>> {
      pqxx::read_transaction r(*conn_);
      std::vector<Session> out;
      for (const auto& row : r.exec(Sql("SELECT id, name, sensor, state, created_ns FROM @.sessions "
                                        "ORDER BY created_ns, id")))
        out.push_back(ReadSession(row));
      return out;
    });
  }

  Status CommitSession(const std::string& id) override {
    if (read_only_) return ReadOnlyError("CommitSession");
    return Guard("CommitSession", [&]() -> Status {
      pqxx::work w(*conn_);
      auto s = GetSessionIn(w, id, /*lock=*/true);
      if (!s) return MakeError("CommitSession: " + s.error());
      if (s->state == SessionState::kCommitted) return Status::Ok();  // idempotent
      // The cursor row serialises commits: commit_seq order is commit order.
      const auto seq = w.exec1(Sql("UPDATE @.map_changes SET commit_seq = commit_seq + 1 RETURNING commit_seq"));
      w.exec_params0(Sql("UPDATE @.sessions SET state = 1, committed_ns = $1, commit_seq = $2 WHERE id = $3 "
                         "AND state = 0"),
                     NowNs(), seq[0].as<int64_t>(), id);
      w.commit();
      return Status::Ok();
    });
  }

  Status AbortSession(const std::string& id) override {
    if (read_only_) return ReadOnlyError("AbortSession");
    return Guard("AbortSession", [&]() -> Status {
      pqxx::work w(*conn_);
      auto s = GetSessionIn(w, id, /*lock=*/true);
      if (!s) return MakeError("AbortSession: " + s.error());
      if (s->state == SessionState::kCommitted)
        return MakeError("AbortSession: session '" + id + "' is committed; use DeleteSession to remove it");
      w.exec_params0(Sql("DELETE FROM @.sessions WHERE id = $1"), id);  // cascades
      w.commit();
      return Status::Ok();
    });
  }

  Status DeleteSession(const std::string& id) override {
    if (read_only_) return ReadOnlyError("DeleteSession");
    return Guard("DeleteSession", [&]() -> Status {
      pqxx::work w(*conn_);
      auto s = GetSessionIn(w, id, /*lock=*/true);
      if (!s) return MakeError("DeleteSession: " + s.error());
      // Removing committed data moves the epoch: followers rebuild their index.
      if (s->state == SessionState::kCommitted) w.exec0(Sql("UPDATE @.map_changes SET epoch = epoch + 1"));
      w.exec_params0(Sql("DELETE FROM @.sessions WHERE id = $1"), id);  // cascades to submaps and blobs
      w.commit();
      return Status::Ok();
    });
  }

  Result<std::vector<PutOutcome>> PutSubmaps(const std::vector<SubmapRecord>& batch) override {
    if (read_only_) return ReadOnlyError("PutSubmaps");
    return GuardResult<std::vector<PutOutcome>>("PutSubmaps", [&]() -> Result<std::vector<PutOutcome>> {
      pqxx::work w(*conn_);
      std::vector<PutOutcome> outcomes;
      std::set<std::string> open_checked;
      for (const SubmapRecord& r : batch) {
        auto outcome = PutOne(w, r, &open_checked);
        if (!outcome) return MakeError("PutSubmaps: submap '" + r.meta.id + "': " + outcome.error());  // rolls back
        outcomes.push_back(*outcome);
      }
      w.commit();
      return outcomes;
    });
  }

  Status PutDescriptor(const std::string& submap_id, const std::string& kind, const std::string& blob) override {
    if (kind.empty()) return MakeError("PutDescriptor: kind is empty");
    if (read_only_) return ReadOnlyError("PutDescriptor");
    return Guard("PutDescriptor", [&]() -> Status {
      pqxx::work w(*conn_);
      auto r = w.exec_params(Sql("INSERT INTO @.submap_blobs(submap_id, role, kind, data, crc) "
                                 "SELECT id, $1, $2, $3, $4 FROM @.submaps WHERE id = $5 "
                                 "ON CONFLICT (submap_id, role, kind) DO UPDATE SET data = EXCLUDED.data, "
                                 "crc = EXCLUDED.crc"),
                             kDescriptorRole, kind, pqxx::binarystring(blob), int64_t{Crc32(blob)}, submap_id);
      if (r.affected_rows() == 0) return MakeError("PutDescriptor: no submap '" + submap_id + "'");
      w.commit();
      return Status::Ok();
    });
  }

  Result<SubmapRecord> GetSubmap(const std::string& id, bool include_uncommitted) override {
    return GuardResult<SubmapRecord>("GetSubmap", [&]() -> Result<SubmapRecord> {
      pqxx::read_transaction t(*conn_);
      auto r = GetSubmapIn(t, id);
      if (!r) return r;
      if (!include_uncommitted) {
        auto s = GetSessionIn(t, r->meta.session_id);
        if (!s || s->state != SessionState::kCommitted)
          return MakeError("GetSubmap: no submap '" + id + "' in a committed session");
      }
      return r;
    });
  }

  Result<std::vector<Submap>> ListSubmaps(const SubmapFilter& f) override {
    return GuardResult<std::vector<Submap>>("ListSubmaps", [&]() -> Result<std::vector<Submap>> {
      pqxx::read_transaction t(*conn_);
      return ListIn(t, f);
    });
  }

  Result<std::vector<SubmapRecord>> ListSubmapBlobs(const SubmapFilter& f) override {
    using Records = std::vector<SubmapRecord>;
    return GuardResult<Records>("ListSubmapBlobs", [&]() -> Result<Records> {
      // One snapshot for the records and their blobs.
      pqxx::transaction<pqxx::repeatable_read, pqxx::read_only> t(*conn_);
      auto metas = ListIn(t, f);
      if (!metas) return MakeError(metas.error());
      std::unordered_map<std::string, size_t> slot;
      Records out(metas->size());
      for (size_t i = 0; i < metas->size(); ++i) {
        out[i].meta = (*metas)[i];
        slot.emplace(out[i].meta.id, i);
      }
      // A session's blobs only, when asked for one session: what a server
      // indexing a new commit reads, so it costs that session, not the map.
      std::string skip;
      for (const auto& kind : f.skip_kinds) skip += " AND b.kind <> " + t.quote(kind);
      const pqxx::result blobs =
          f.session_id ? t.exec_params(Sql("SELECT b.submap_id, b.role, b.kind, b.data, b.crc FROM @.submap_blobs b "
                                           "JOIN @.submaps m ON m.id = b.submap_id WHERE m.session_id = $1" + skip),
                                       *f.session_id)
                       : t.exec(Sql("SELECT b.submap_id, b.role, b.kind, b.data, b.crc FROM @.submap_blobs b WHERE true" + skip));
      for (const auto& row : blobs) {
        auto it = slot.find(row[0].as<std::string>());
        if (it == slot.end()) continue;
        std::string data = Bytes(row[3]);
        if (Crc32(data) != static_cast<uint32_t>(row[4].as<int64_t>()))
          return MakeError("submap '" + it->first + "': stored blob '" + row[2].as<std::string>() +
                           "' fails its checksum");
        (row[1].as<int>() == kDescriptorRole ? out[it->second].descriptors
                                             : out[it->second].local_features)[row[2].as<std::string>()] =
            std::move(data);
      }
      return out;
    });
  }

  Result<StoreSummary> Summary(bool with_blob_stats) override {
    return GuardResult<StoreSummary>("Summary", [&]() -> Result<StoreSummary> {
      pqxx::read_transaction t(*conn_);
      StoreSummary s;
      auto a =
          t.exec1(Sql("SELECT count(*) FILTER (WHERE state = 1), count(*) FILTER (WHERE state = 0) "
                      "FROM @.sessions"));
      s.sessions_committed = a[0].as<size_t>();
      s.sessions_open = a[1].as<size_t>();
      auto b =
          t.exec1(Sql("SELECT count(*), coalesce(sum(point_count), 0), coalesce(sum(length(geometry)), 0) "
                      "FROM @.submaps m JOIN @.sessions s ON s.id = m.session_id WHERE s.state = 1"));
      s.submaps = b[0].as<size_t>();
      s.points = b[1].as<uint64_t>();
      s.geometry_bytes = b[2].as<uint64_t>();
      if (with_blob_stats) {
        for (const auto& row :
             t.exec(Sql("SELECT b.role, b.kind, sum(length(b.data)) FROM @.submap_blobs b JOIN @.submaps m ON "
                        "m.id = b.submap_id JOIN @.sessions s ON s.id = m.session_id WHERE s.state = 1 "
                        "GROUP BY b.role, b.kind ORDER BY b.kind"))) {
          const auto bytes = row[2].as<uint64_t>();
          if (row[0].as<int>() == kDescriptorRole) {
            s.descriptor_bytes += bytes;
            s.descriptor_kinds.push_back(row[1].as<std::string>());
          } else {
            s.local_feature_bytes += bytes;
          }
        }
      }
      if (s.submaps > 0) {
        const auto e =
            t.exec1(Sql("SELECT min(min_x), min(min_y), min(min_z), max(max_x), max(max_y), "
                        "max(max_z) FROM @.submaps m JOIN @.sessions s ON s.id = m.session_id "
                        "WHERE s.state = 1"));
        s.extent = Aabb{Eigen::Vector3d(e[0].as<double>(), e[1].as<double>(), e[2].as<double>()).cast<float>(),
                        Eigen::Vector3d(e[3].as<double>(), e[4].as<double>(), e[5].as<double>()).cast<float>()};
      }
      s.file_bytes =
          t.exec1(Sql("SELECT coalesce(sum(pg_total_relation_size(c.oid)), 0) FROM pg_class c "
                      "JOIN pg_namespace n ON n.oid = c.relnamespace WHERE n.nspname = '@' "
                      "AND c.relkind = 'r'"))[0]
              .as<uint64_t>();
      return s;
    });
  }

  Result<ChangeCursor> Changes() override {
    return GuardResult<ChangeCursor>("Changes", [&]() -> Result<ChangeCursor> {
      pqxx::read_transaction t(*conn_);
      const auto r = t.exec1(Sql("SELECT epoch, commit_seq FROM @.map_changes"));
      return ChangeCursor{r[0].as<uint64_t>(), r[1].as<uint64_t>()};
    });
  }

  Result<double> ReplicationLagSeconds() override {
    if (!read_only_) return 0.0;
    return GuardResult<double>("ReplicationLagSeconds", [&]() -> Result<double> {
      pqxx::read_transaction t(*conn_);
      // Caught up: everything received is replayed. Otherwise the age of
      // the last transaction replayed.
      const auto r = t.exec1(
          "SELECT CASE WHEN pg_last_wal_receive_lsn() = pg_last_wal_replay_lsn() THEN 0 "
          "ELSE COALESCE(EXTRACT(EPOCH FROM clock_timestamp() - pg_last_xact_replay_timestamp()), 0) END");
      return r[0].as<double>();
    });
  }

  Result<std::vector<std::string>> SessionsCommittedAfter(uint64_t commit_seq) override {
    using Ids = std::vector<std::string>;
    return GuardResult<Ids>("SessionsCommittedAfter", [&]() -> Result<Ids> {
      pqxx::read_transaction t(*conn_);
      Ids out;
      for (const auto& row : t.exec_params(Sql("SELECT id FROM @.sessions WHERE state = 1 AND commit_seq > $1 "
                                               "ORDER BY commit_seq"),
                                           static_cast<int64_t>(commit_seq)))
        out.push_back(row[0].as<std::string>());
      return out;
    });
  }

  Result<std::string> IntegrityCheck() override {
    return GuardResult<std::string>("IntegrityCheck", [&]() -> Result<std::string> {
      pqxx::read_transaction t(*conn_);
      // Foreign keys are enforced by the server; what can go wrong is a
      // blob that no longer matches its checksum (checked here: PostgreSQL
      // has no CRC-32 of its own).
      std::string out;
      auto note = [&](const std::string& m) { out += (out.empty() ? "" : "\n") + m; };
      for (const auto& row : t.exec(Sql("SELECT id, geometry, geometry_crc FROM @.submaps")))
        if (Crc32(Bytes(row[1])) != static_cast<uint32_t>(row[2].as<int64_t>()))
          note("geometry of " + row[0].as<std::string>() + " fails its checksum");
      for (const auto& row : t.exec(Sql("SELECT submap_id, kind, data, crc FROM @.submap_blobs")))
        if (Crc32(Bytes(row[2])) != static_cast<uint32_t>(row[3].as<int64_t>()))
          note("blob " + row[1].as<std::string>() + " of " + row[0].as<std::string>() + " fails its checksum");
      return out.empty() ? std::string("ok") : out;
    });
  }

 private:
  std::string Sql(const std::string& sql) const { return WithSchema(sql, schema_); }

  Error ReadOnlyError(const char* what) const {
    return MakeError(std::string(what) + ": " + where_ +
                     " is a read-only replica (PostgreSQL in recovery); send writes to a server on the primary");
  }

  // A standby cannot migrate: its schema must already be this build's.
  Status CheckReplicaSchema() {
    pqxx::read_transaction r(*conn_);
    const auto exists = r.exec_params1("SELECT to_regclass($1) IS NOT NULL", schema_ + ".schema_version");
    if (!exists[0].as<bool>())
      return MakeError(where_ +
                       ": read-only replica without the map's schema; start a server on the primary "
                       "first so it creates it");
    const int version = r.exec1("SELECT version FROM " + schema_ + ".schema_version")[0].as<int>();
    if (version != kSchemaVersion)
      return MakeError(where_ + ": read-only replica with schema version " + std::to_string(version) +
                       ", this build needs " + std::to_string(kSchemaVersion) +
                       "; migrate by starting this build on the primary");
    return Status::Ok();
  }

  // libpqxx reports failures as exceptions: turn them into errors naming
  // the operation and the store, and mark a lost connection so the next call
  // reconnects.
  template <class Fn>
  Status Guard(const char* what, Fn fn) {
    // Calls queue behind a call stuck on a silent database at most until the
    // watchdog cuts it (plus its reconnect attempt), not forever.
    std::unique_lock lock(mu_, std::defer_lock);
    if (!lock.try_lock_for(mutex_wait_))
      return MakeRetryableError(std::string(what) + ": " + where_ +
                                ": the store connection is busy with a call the "
                                "database has not answered; retry when PostgreSQL answers again");
    bool cut = false;
    try {
      if (auto st = EnsureConnected(what); !st) return st;
      watchdog_.Begin(conn_->sock());
      Status st = fn();
      cut = watchdog_.End();
      if (cut) broken_ = true;
      return st;
    } catch (const pqxx::broken_connection& e) {
      cut = watchdog_.End();
      broken_ = true;
      if (cut) return SilentError(what);
      return MakeRetryableError(std::string(what) + ": " + where_ + ": the database connection is lost (" + e.what() +
                                "); retry when PostgreSQL is back");
    } catch (const std::exception& e) {
      cut = watchdog_.End();
      if (cut) {
        broken_ = true;
        return SilentError(what);
      }
      // A statement cut by a server shutdown or restart is worth a retry too.
      if (!conn_ || !conn_->is_open()) {
        broken_ = true;
        return MakeRetryableError(std::string(what) + ": " + where_ + ": the database went away (" + e.what() +
                                  "); retry when PostgreSQL is back");
      }
      return MakeError(std::string(what) + ": " + where_ + ": " + e.what());
    }
  }
  Error SilentError(const char* what) const {
    return MakeRetryableError(std::string(what) + ": " + where_ + ": the database sent nothing for " +
                              std::to_string(watchdog_.silence().count()) +
                              " ms (stopped, overloaded or cut off?); the call was abandoned; retry when PostgreSQL "
                              "answers again");
  }
  template <class T, class Fn>
  Result<T> GuardResult(const char* what, Fn fn) {
    std::optional<Result<T>> out;
    const Status st = Guard(what, [&]() -> Status {
      out.emplace(fn());
      return Status::Ok();
    });
    if (!st) return Error{st.error(), st.retryable()};
    return std::move(*out);
  }

  // After a lost connection (PostgreSQL restarted, a network cut) the next
  // call connects again: servers recover on their own.
  // While PostgreSQL is away, calls within kRetryGap of a failed attempt
  // fail at once instead of each waiting out its own connect_timeout.
  Status EnsureConnected(const char* what) {
    if (!broken_ && conn_ && conn_->is_open()) return Status::Ok();
    constexpr auto kRetryGap = std::chrono::milliseconds(500);
    if (last_connect_failure_ && Clock::now() - *last_connect_failure_ < kRetryGap)
      return MakeRetryableError(std::string(what) + ": " + where_ + ": cannot reach the database (" +
                                last_connect_error_ + "); retry when PostgreSQL is back");
    conn_.reset();
    try {
      conn_ = std::make_unique<pqxx::connection>(url_);
    } catch (const std::exception& e) {
      last_connect_failure_ = Clock::now();
      last_connect_error_ = e.what();
      while (!last_connect_error_.empty() && std::isspace(static_cast<unsigned char>(last_connect_error_.back())))
        last_connect_error_.pop_back();
      throw;
    }
    last_connect_failure_.reset();
    broken_ = false;
    return Status::Ok();
  }

  Result<Session> GetSessionIn(pqxx::transaction_base& t, const std::string& id, bool lock = false) {
    auto r = t.exec_params(Sql(lock ? "SELECT id, name, sensor, state, created_ns FROM @.sessions WHERE id = $1 "
                                      "FOR UPDATE"
                                    : "SELECT id, name, sensor, state, created_ns FROM @.sessions WHERE id = $1"),
                           id);
    if (r.empty()) return MakeError("no session '" + id + "'");
    return ReadSession(r[0]);
  }

  Result<SubmapRecord> GetSubmapIn(pqxx::transaction_base& t, const std::string& id) {
    auto r = t.exec_params(
        Sql(std::string("SELECT ") + kSubmapColumns + ", m.geometry, m.geometry_crc FROM @.submaps m WHERE m.id = $1"),
        id);
    if (r.empty()) return MakeError("no submap '" + id + "'");
    SubmapRecord rec;
    rec.meta = ReadSubmap(r[0]);
    rec.geometry = Bytes(r[0][17]);
    if (Crc32(rec.geometry) != static_cast<uint32_t>(r[0][18].as<int64_t>()))
      return MakeError("submap '" + id + "': stored geometry fails its checksum; the database is damaged");
    for (const auto& b : t.exec_params(Sql("SELECT role, kind, data, crc FROM @.submap_blobs WHERE submap_id = $1 "
                                           "ORDER BY role, kind"),
                                       id)) {
      std::string data = Bytes(b[2]);
      if (Crc32(data) != static_cast<uint32_t>(b[3].as<int64_t>()))
        return MakeError("submap '" + id + "': stored blob '" + b[1].as<std::string>() + "' fails its checksum");
      (b[0].as<int>() == kDescriptorRole ? rec.descriptors : rec.local_features)[b[1].as<std::string>()] =
          std::move(data);
    }
    return rec;
  }

  Result<std::vector<Submap>> ListIn(pqxx::transaction_base& t, const SubmapFilter& f) {
    std::string sql = std::string("SELECT ") + kSubmapColumns +
                      " FROM @.submaps m JOIN @.sessions s ON s.id = m.session_id WHERE true";
    if (!f.include_uncommitted) sql += " AND s.state = 1";
    if (f.intersects) {
      // Numbers, printed exactly; the only client string is bound as $1.
      auto num = [](float v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.9g", double{v});
        return std::string(buf);
      };
      const Aabb& b = *f.intersects;
      sql += " AND m.footprint && public.ST_MakeEnvelope(" + num(b.min.x()) + ", " + num(b.min.y()) + ", " +
             num(b.max.x()) + ", " + num(b.max.y()) + ", 0)";
    }
    if (f.session_id) sql += " AND m.session_id = $1";
    sql += " ORDER BY m.session_id, m.time_ns, m.id";
    const pqxx::result rows = f.session_id ? t.exec_params(Sql(sql), *f.session_id) : t.exec(Sql(sql));
    std::vector<Submap> out;
    out.reserve(rows.size());
    for (const auto& row : rows) out.push_back(ReadSubmap(row));
    return out;
  }

  Result<PutOutcome> PutOne(pqxx::work& w, const SubmapRecord& r, std::set<std::string>* open_checked) {
    const Submap& m = r.meta;
    if (m.id.empty()) return MakeError("id is empty");
    if (r.geometry.empty()) return MakeError("geometry blob is empty");
    if (!open_checked->count(m.session_id)) {
      // FOR SHARE: a concurrent commit of this session waits for this batch.
      auto s = w.exec_params(Sql("SELECT state FROM @.sessions WHERE id = $1 FOR SHARE"), m.session_id);
      if (s.empty()) return MakeError("no session '" + m.session_id + "'; create the session first");
      if (s[0][0].as<int>() != 0)
        return MakeError("session '" + m.session_id + "' is committed and cannot be written to");
      open_checked->insert(m.session_id);
    }
    if (auto existing = GetSubmapIn(w, m.id); existing.ok()) {
      if (SameSubmapRecord(*existing, r)) return PutOutcome::kAlreadyPresent;
      return MakeError("a different submap is already stored under this id (ids are client-given and immutable)");
    }
    const Eigen::Quaterniond q(m.origin.linear());
    const Eigen::Vector3d t = m.origin.translation();
    const Aabb& b = m.bounds_map;
    w.exec_params0(
        Sql("INSERT INTO @.submaps(id, session_id, tx, ty, tz, qx, qy, qz, qw, min_x, min_y, min_z, max_x, max_y, "
            "max_z, point_count, time_ns, geometry, geometry_crc, footprint) VALUES($1, $2, $3, $4, $5, $6, $7, $8, "
            "$9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, public.ST_MakeEnvelope($10, $11, $13, $14, 0))"),
        m.id, m.session_id, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w(), double{b.min.x()}, double{b.min.y()},
        double{b.min.z()}, double{b.max.x()}, double{b.max.y()}, double{b.max.z()}, static_cast<int64_t>(m.point_count),
        m.time_ns, pqxx::binarystring(r.geometry), int64_t{Crc32(r.geometry)});
    for (int role : {kDescriptorRole, kLocalFeatureRole})
      for (const auto& [kind, data] : role == kDescriptorRole ? r.descriptors : r.local_features)
        w.exec_params0(Sql("INSERT INTO @.submap_blobs(submap_id, role, kind, data, crc) VALUES($1, $2, $3, $4, $5)"),
                       m.id, role, kind, pqxx::binarystring(data), int64_t{Crc32(data)});
    return PutOutcome::kStored;
  }

  std::timed_mutex mu_;  // one connection, used by one call at a time
  std::unique_ptr<pqxx::connection> conn_;
  bool read_only_ = false;
  std::string url_;
  bool broken_ = false;
  std::optional<Clock::time_point> last_connect_failure_;
  std::string last_connect_error_;
  std::string schema_;
  std::string where_;  // the store in messages: host, port, database, schema (no password)
  CallWatchdog watchdog_;
  std::chrono::milliseconds mutex_wait_;
};

bool ValidSchemaName(const std::string& s) {
  if (s.empty() || s.size() > 63 || !(std::islower(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (char c : s)
    if (!(std::islower(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_'))
      return false;
  return true;
}

}  // namespace

Result<std::unique_ptr<MapStore>> OpenPostgresStore(const PostgresStoreConfig& config) {
  if (!ValidSchemaName(config.schema))
    return MakeError("OpenPostgresStore: schema '" + config.schema +
                     "' must be 1-63 characters of [a-z0-9_], starting with a letter or '_'");
  if (config.silence_timeout_ms <= 0)
    return MakeError("OpenPostgresStore: silence_timeout_ms must be positive, not " +
                     std::to_string(config.silence_timeout_ms));
  const int connect_s =
      config.connect_timeout_s > 0 ? config.connect_timeout_s : std::max(2, (config.silence_timeout_ms + 999) / 1000);
  const std::string url = WithConnectTimeout(config.url, connect_s);
  std::unique_ptr<pqxx::connection> conn;
  std::string where = "PostgreSQL";
  try {
    conn = std::make_unique<pqxx::connection>(url);
    auto text = [](const char* s) { return std::string(s ? s : ""); };
    where = "PostgreSQL " + text(conn->hostname()) + ":" + text(conn->port()) + "/" + text(conn->dbname()) +
            " schema " + config.schema;
  } catch (const std::exception& e) {
    return MakeError("OpenPostgresStore: cannot connect (" + std::string(e.what()) +
                     "); check the postgresql:// URL, that the server runs and accepts this user");
  }
  auto store = std::make_unique<PostgresStore>(std::move(conn), config, url, where);
  if (auto st = store->Init(); !st) return MakeError(st.error());
  return std::unique_ptr<MapStore>(std::move(store));
}

}  // namespace cairn
