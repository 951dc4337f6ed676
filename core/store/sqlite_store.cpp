// Embedded MapStore on SQLite: one file, WAL journal, foreign keys, schema
// versioned in PRAGMA user_version with forward-only migrations.
#include <sqlite3.h>

#include <chrono>
#include <cstring>
#include <mutex>
#include <set>
#include <unordered_map>

#include "common/crc32.h"
#include "store/map_store.h"

namespace cairn {
namespace {

// Migration i brings the schema from version i to i + 1. Append only.
const char* const kMigrations[] = {
    R"sql(
CREATE TABLE sessions(
  id TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  sensor TEXT NOT NULL,
  state INTEGER NOT NULL,          -- 0 open, 1 committed
  created_ns INTEGER NOT NULL,
  committed_ns INTEGER
);
CREATE TABLE submaps(
  id TEXT PRIMARY KEY,
  session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  tx REAL NOT NULL, ty REAL NOT NULL, tz REAL NOT NULL,
  qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
  min_x REAL NOT NULL, min_y REAL NOT NULL, min_z REAL NOT NULL,
  max_x REAL NOT NULL, max_y REAL NOT NULL, max_z REAL NOT NULL,
  point_count INTEGER NOT NULL,
  time_ns INTEGER NOT NULL,
  geometry BLOB NOT NULL,
  geometry_crc INTEGER NOT NULL
);
CREATE INDEX submaps_by_session ON submaps(session_id);
-- role 1: descriptor, 2: local features.
CREATE TABLE submap_blobs(
  submap_id TEXT NOT NULL REFERENCES submaps(id) ON DELETE CASCADE,
  role INTEGER NOT NULL,
  kind TEXT NOT NULL,
  data BLOB NOT NULL,
  crc INTEGER NOT NULL,
  PRIMARY KEY(submap_id, role, kind)
) WITHOUT ROWID;
CREATE VIRTUAL TABLE submap_extent USING rtree(rid, min_x, max_x, min_y, max_y);
CREATE TRIGGER submaps_extent_insert AFTER INSERT ON submaps BEGIN
  INSERT INTO submap_extent VALUES(new.rowid, new.min_x, new.max_x, new.min_y, new.max_y);
END;
CREATE TRIGGER submaps_extent_delete AFTER DELETE ON submaps BEGIN
  DELETE FROM submap_extent WHERE rid = old.rowid;
END;
)sql",
    // 2: the change cursor servers follow (commit_seq per commit, epoch per removal).
    R"sql(
ALTER TABLE sessions ADD COLUMN commit_seq INTEGER;
CREATE TABLE map_changes(id INTEGER PRIMARY KEY CHECK(id = 0), epoch INTEGER NOT NULL, commit_seq INTEGER NOT NULL);
UPDATE sessions SET commit_seq = rowid WHERE state = 1;
INSERT INTO map_changes VALUES(0, 0, (SELECT coalesce(max(commit_seq), 0) FROM sessions));
)sql",
};
constexpr int kSchemaVersion = sizeof(kMigrations) / sizeof(kMigrations[0]);
constexpr int kDescriptorRole = 1, kLocalFeatureRole = 2;

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) != SQLITE_OK) s_ = nullptr;
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  bool ok() const { return s_ != nullptr; }
  Stmt& Bind(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& BindBlob(int i, const std::string& v) {
    sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_STATIC);
    return *this;
  }
  Stmt& Bind(int i, int64_t v) {
    sqlite3_bind_int64(s_, i, v);
    return *this;
  }
  Stmt& Bind(int i, double v) {
    sqlite3_bind_double(s_, i, v);
    return *this;
  }
  // SQLITE_ROW, SQLITE_DONE or an error code.
  int Step() { return sqlite3_step(s_); }
  int64_t Int(int c) const { return sqlite3_column_int64(s_, c); }
  double Real(int c) const { return sqlite3_column_double(s_, c); }
  std::string Text(int c) const {
    const auto* p = sqlite3_column_text(s_, c);
    return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(s_, c)) : std::string();
  }
  std::string Blob(int c) const {
    const void* p = sqlite3_column_blob(s_, c);
    return p ? std::string(static_cast<const char*>(p), sqlite3_column_bytes(s_, c)) : std::string();
  }
  std::string Error() const { return sqlite3_errmsg(db_); }

 private:
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
};

class SqliteStore final : public MapStore {
 public:
  SqliteStore(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  ~SqliteStore() override { sqlite3_close_v2(db_); }

  Status Init(const SqliteStoreConfig& config) {
    sqlite3_busy_timeout(db_, config.busy_timeout_ms);
    auto st = Exec("PRAGMA journal_mode=WAL");
    if (!st) return st;
    if (!(st = Exec(config.durable ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL"))) return st;
    if (!(st = Exec("PRAGMA foreign_keys=ON"))) return st;
    Stmt v(db_, "PRAGMA user_version");
    if (v.Step() != SQLITE_ROW) return Fail("reading schema version");
    const int version = static_cast<int>(v.Int(0));
    if (version > kSchemaVersion)
      return MakeError(path_ + ": schema version " + std::to_string(version) + " is newer than this build (" +
                       std::to_string(kSchemaVersion) + "); upgrade cairn");
    for (int i = version; i < kSchemaVersion; ++i) {
      // Each migration and its version bump commit together.
      if (!(st = Exec("BEGIN IMMEDIATE"))) return st;
      if (!(st = Exec(kMigrations[i])) || !(st = Exec(("PRAGMA user_version=" + std::to_string(i + 1)).c_str()))) {
        (void)Exec("ROLLBACK");  // best effort; the error above is what matters
        return MakeError(path_ + ": migration to schema " + std::to_string(i + 1) + " failed: " + st.error());
      }
      if (!(st = Exec("COMMIT"))) return st;
    }
    return Status::Ok();
  }

  Result<Session> CreateSession(const Session& s) override {
    if (s.id.empty()) return MakeError("CreateSession: session id is empty");
    std::lock_guard lock(mu_);
    auto existing = GetSessionLocked(s.id);
    if (existing.ok()) {
      const Session& e = *existing;
      if (e.state == SessionState::kCommitted)
        return MakeError("CreateSession: session '" + s.id + "' is already committed; use a new session id");
      if (e.name != s.name || e.sensor != s.sensor)
        return MakeError("CreateSession: open session '" + s.id + "' exists with a different name or sensor");
      return e;  // resume
    }
    Session created = s;
    created.state = SessionState::kOpen;
    if (created.created_ns == 0) created.created_ns = NowNs();
    Stmt st(db_, "INSERT INTO sessions(id, name, sensor, state, created_ns) VALUES(?, ?, ?, 0, ?)");
    st.Bind(1, created.id).Bind(2, created.name).Bind(3, created.sensor).Bind(4, created.created_ns);
    if (st.Step() != SQLITE_DONE) return WriteError("CreateSession: " + st.Error());
    return created;
  }

  Result<Session> GetSession(const std::string& id) override {
    std::lock_guard lock(mu_);
    return GetSessionLocked(id);
  }

  Result<std::vector<Session>> ListSessions() override {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT id, name, sensor, state, created_ns FROM sessions ORDER BY created_ns, id");
    std::vector<Session> out;
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) out.push_back(ReadSession(st));
    if (rc != SQLITE_DONE) return MakeError("ListSessions: " + st.Error());
    return out;
  }

  Status CommitSession(const std::string& id) override {
    std::lock_guard lock(mu_);
    auto s = GetSessionLocked(id);
    if (!s) return MakeError("CommitSession: " + s.error());
    if (s->state == SessionState::kCommitted) return Status::Ok();  // idempotent
    if (auto b = Exec("BEGIN IMMEDIATE"); !b) return WriteError("CommitSession: " + b.error());
    Stmt seq(db_, "UPDATE map_changes SET commit_seq = commit_seq + 1");
    Stmt st(db_,
            "UPDATE sessions SET state = 1, committed_ns = ?, commit_seq = (SELECT commit_seq FROM map_changes) "
            "WHERE id = ? AND state = 0");
    st.Bind(1, NowNs()).Bind(2, id);
    if (seq.Step() != SQLITE_DONE || st.Step() != SQLITE_DONE) {
      const Error err = WriteError("CommitSession: " + st.Error());
      (void)Exec("ROLLBACK");
      return err;
    }
    if (auto c = Exec("COMMIT"); !c) {
      const Error err = WriteError("CommitSession: " + c.error());
      (void)Exec("ROLLBACK");
      return err;
    }
    return Status::Ok();
  }

  Status AbortSession(const std::string& id) override {
    std::lock_guard lock(mu_);
    auto s = GetSessionLocked(id);
    if (!s) return MakeError("AbortSession: " + s.error());
    if (s->state == SessionState::kCommitted)
      return MakeError("AbortSession: session '" + id + "' is committed; use DeleteSession to remove it");
    return DeleteSessionLocked(id);
  }

  Status DeleteSession(const std::string& id) override {
    std::lock_guard lock(mu_);
    auto s = GetSessionLocked(id);
    if (!s) return MakeError("DeleteSession: " + s.error());
    return DeleteSessionLocked(id);
  }

  Result<std::vector<PutOutcome>> PutSubmaps(const std::vector<SubmapRecord>& batch) override {
    std::lock_guard lock(mu_);
    if (auto st = Exec("BEGIN IMMEDIATE"); !st) return WriteError("PutSubmaps: " + st.error());
    std::vector<PutOutcome> outcomes;
    std::set<std::string> open_checked;
    for (const SubmapRecord& r : batch) {
      auto outcome = PutOneLocked(r, &open_checked);
      if (!outcome) {
        const Error err = WriteError("PutSubmaps: submap '" + r.meta.id + "': " + outcome.error());
        (void)Exec("ROLLBACK");  // best effort; the error above is what matters
        return err;
      }
      outcomes.push_back(*outcome);
    }
    if (auto st = Exec("COMMIT"); !st) {
      const Error err = WriteError("PutSubmaps: commit failed: " + st.error());
      (void)Exec("ROLLBACK");
      return err;
    }
    return outcomes;
  }

  Status PutDescriptor(const std::string& submap_id, const std::string& kind, const std::string& blob) override {
    if (kind.empty()) return MakeError("PutDescriptor: kind is empty");
    std::lock_guard lock(mu_);
    Stmt st(db_,
            "INSERT OR REPLACE INTO submap_blobs(submap_id, role, kind, data, crc) "
            "SELECT id, ?, ?, ?, ? FROM submaps WHERE id = ?");
    st.Bind(1, int64_t{kDescriptorRole})
        .Bind(2, kind)
        .BindBlob(3, blob)
        .Bind(4, int64_t{Crc32(blob)})
        .Bind(5, submap_id);
    if (st.Step() != SQLITE_DONE) return MakeError("PutDescriptor: " + st.Error());
    if (sqlite3_changes(db_) == 0) return MakeError("PutDescriptor: no submap '" + submap_id + "'");
    return Status::Ok();
  }

  Result<SubmapRecord> GetSubmap(const std::string& id, bool include_uncommitted) override {
    std::lock_guard lock(mu_);
    auto r = GetSubmapLocked(id);
    if (!r) return r;
    if (!include_uncommitted) {
      auto s = GetSessionLocked(r->meta.session_id);
      if (!s || s->state != SessionState::kCommitted)
        return MakeError("GetSubmap: no submap '" + id + "' in a committed session");
    }
    return r;
  }

  Result<std::vector<Submap>> ListSubmaps(const SubmapFilter& f) override {
    std::lock_guard lock(mu_);
    std::string sql =
        std::string("SELECT ") + kSubmapColumns + " FROM submaps m JOIN sessions s ON s.id = m.session_id WHERE 1";
    if (!f.include_uncommitted) sql += " AND s.state = 1";
    if (f.session_id) sql += " AND m.session_id = ?1";
    if (f.intersects)
      sql +=
          " AND m.rowid IN (SELECT rid FROM submap_extent WHERE max_x >= ?2 AND min_x <= ?3 AND max_y >= ?4 AND "
          "min_y <= ?5)";
    sql += " ORDER BY m.session_id, m.time_ns, m.id";
    Stmt st(db_, sql.c_str());
    if (!st.ok()) return MakeError("ListSubmaps: " + std::string(sqlite3_errmsg(db_)));
    if (f.session_id) st.Bind(1, *f.session_id);
    if (f.intersects) {
      st.Bind(2, double{f.intersects->min.x()}).Bind(3, double{f.intersects->max.x()});
      st.Bind(4, double{f.intersects->min.y()}).Bind(5, double{f.intersects->max.y()});
    }
    std::vector<Submap> out;
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) out.push_back(ReadSubmap(st));
    if (rc != SQLITE_DONE) return MakeError("ListSubmaps: " + st.Error());
    return out;
  }

  Result<std::vector<SubmapRecord>> ListSubmapBlobs(const SubmapFilter& f) override {
    auto metas = ListSubmaps(f);
    if (!metas) return MakeError(metas.error());
    std::lock_guard lock(mu_);
    std::unordered_map<std::string, size_t> slot;
    std::vector<SubmapRecord> out(metas->size());
    for (size_t i = 0; i < metas->size(); ++i) {
      out[i].meta = (*metas)[i];
      slot.emplace(out[i].meta.id, i);
    }
    // A session's blobs only, when asked for one session: what a server
    // indexing a new commit reads, so it costs that session, not the map.
    std::string sql = f.session_id ? "SELECT b.submap_id, b.role, b.kind, b.data, b.crc FROM submap_blobs b "
                                     "JOIN submaps m ON m.id = b.submap_id WHERE m.session_id = ?1"
                                   : "SELECT b.submap_id, b.role, b.kind, b.data, b.crc FROM submap_blobs b WHERE 1";
    for (size_t k = 0; k < f.skip_kinds.size(); ++k) sql += " AND b.kind <> ?" + std::to_string(k + 2);
    Stmt st(db_, sql.c_str());
    if (!st.ok()) return MakeError("ListSubmapBlobs: " + std::string(sqlite3_errmsg(db_)));
    if (f.session_id) st.Bind(1, *f.session_id);
    for (size_t k = 0; k < f.skip_kinds.size(); ++k) st.Bind(static_cast<int>(k + 2), f.skip_kinds[k]);
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) {
      auto it = slot.find(st.Text(0));
      if (it == slot.end()) continue;
      std::string data = st.Blob(3);
      if (Crc32(data) != static_cast<uint32_t>(st.Int(4)))
        return MakeError("submap '" + it->first + "': stored blob '" + st.Text(2) + "' fails its checksum");
      (st.Int(1) == kDescriptorRole ? out[it->second].descriptors : out[it->second].local_features)[st.Text(2)] =
          std::move(data);
    }
    if (rc != SQLITE_DONE) return MakeError("ListSubmapBlobs: " + st.Error());
    return out;
  }

  Result<StoreSummary> Summary(bool with_blob_stats) override {
    std::lock_guard lock(mu_);
    StoreSummary s;
    Stmt a(db_, "SELECT SUM(state = 1), SUM(state = 0) FROM sessions");
    if (a.Step() == SQLITE_ROW) s.sessions_committed = a.Int(0), s.sessions_open = a.Int(1);
    Stmt b(db_,
           "SELECT COUNT(*), TOTAL(point_count), TOTAL(LENGTH(geometry)) FROM submaps m JOIN sessions s "
           "ON s.id = m.session_id WHERE s.state = 1");
    if (b.Step() == SQLITE_ROW)
      s.submaps = b.Int(0), s.points = static_cast<uint64_t>(b.Real(1)),
      s.geometry_bytes = static_cast<uint64_t>(b.Real(2));
    if (with_blob_stats) {
      Stmt c(db_,
             "SELECT b.role, b.kind, TOTAL(LENGTH(b.data)) FROM submap_blobs b JOIN submaps m ON m.id = b.submap_id "
             "JOIN sessions s ON s.id = m.session_id WHERE s.state = 1 GROUP BY b.role, b.kind ORDER BY b.kind");
      while (c.Step() == SQLITE_ROW) {
        const auto bytes = static_cast<uint64_t>(c.Real(2));
        if (c.Int(0) == kDescriptorRole) {
          s.descriptor_bytes += bytes;
          s.descriptor_kinds.push_back(c.Text(1));
        } else {
          s.local_feature_bytes += bytes;
        }
      }
    }
    Stmt e(db_,
           "SELECT min(min_x), min(min_y), min(min_z), max(max_x), max(max_y), max(max_z) FROM submaps m JOIN "
           "sessions s ON s.id = m.session_id WHERE s.state = 1");
    if (s.submaps > 0 && e.Step() == SQLITE_ROW)
      s.extent = Aabb{Eigen::Vector3d(e.Real(0), e.Real(1), e.Real(2)).cast<float>(),
                      Eigen::Vector3d(e.Real(3), e.Real(4), e.Real(5)).cast<float>()};
    Stmt d(db_, "SELECT page_count * page_size FROM pragma_page_count(), pragma_page_size()");
    if (d.Step() == SQLITE_ROW) s.file_bytes = d.Int(0);
    return s;
  }

  Result<ChangeCursor> Changes() override {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT epoch, commit_seq FROM map_changes");
    if (st.Step() != SQLITE_ROW) return MakeError("Changes: " + st.Error());
    return ChangeCursor{static_cast<uint64_t>(st.Int(0)), static_cast<uint64_t>(st.Int(1))};
  }

  Result<std::vector<std::string>> SessionsCommittedAfter(uint64_t commit_seq) override {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT id FROM sessions WHERE state = 1 AND commit_seq > ? ORDER BY commit_seq");
    st.Bind(1, static_cast<int64_t>(commit_seq));
    std::vector<std::string> out;
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) out.push_back(st.Text(0));
    if (rc != SQLITE_DONE) return MakeError("SessionsCommittedAfter: " + st.Error());
    return out;
  }

  Result<std::string> IntegrityCheck() override {
    std::lock_guard lock(mu_);
    Stmt st(db_, "PRAGMA integrity_check");
    std::string out;
    while (st.Step() == SQLITE_ROW) out += (out.empty() ? "" : "\n") + st.Text(0);
    Stmt fk(db_, "PRAGMA foreign_key_check");
    if (fk.Step() == SQLITE_ROW) out += "\nforeign key violation in table " + fk.Text(0);
    return out;
  }

 private:
  static constexpr const char* kSubmapColumns =
      "m.id, m.session_id, m.tx, m.ty, m.tz, m.qx, m.qy, m.qz, m.qw, m.min_x, m.min_y, m.min_z, m.max_x, m.max_y, "
      "m.max_z, m.point_count, m.time_ns";

  Status Exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
      std::string msg = err ? err : sqlite3_errmsg(db_);
      sqlite3_free(err);
      return MakeError(path_ + ": " + msg);
    }
    return Status::Ok();
  }
  // A write that failed for a reason outside the map (the disk full, an I/O
  // error, the file locked past busy_timeout) may succeed once that has
  // passed: retryable, so the server answers UNAVAILABLE and clients retry.
  // Read sqlite3_errcode before any ROLLBACK replaces it.
  Error WriteError(std::string message) const {
    const int code = sqlite3_errcode(db_) & 0xff;
    Error e{std::move(message), code == SQLITE_FULL || code == SQLITE_IOERR || code == SQLITE_BUSY ||
                                    code == SQLITE_LOCKED};
    if (code == SQLITE_FULL) e.message += " (the disk holding " + path_ + " is full; free space, then retry)";
    return e;
  }
  Status Fail(const std::string& what) { return MakeError(path_ + ": " + what + ": " + sqlite3_errmsg(db_)); }

  static Session ReadSession(const Stmt& st) {
    Session s;
    s.id = st.Text(0);
    s.name = st.Text(1);
    s.sensor = st.Text(2);
    s.state = st.Int(3) == 1 ? SessionState::kCommitted : SessionState::kOpen;
    s.created_ns = st.Int(4);
    return s;
  }

  static Submap ReadSubmap(const Stmt& st) {
    Submap m;
    m.id = st.Text(0);
    m.session_id = st.Text(1);
    const Eigen::Quaterniond q(st.Real(8), st.Real(5), st.Real(6), st.Real(7));
    m.origin = PoseFromQuaternion(q, Eigen::Vector3d(st.Real(2), st.Real(3), st.Real(4)));
    m.bounds_map.min = Eigen::Vector3d(st.Real(9), st.Real(10), st.Real(11)).cast<float>();
    m.bounds_map.max = Eigen::Vector3d(st.Real(12), st.Real(13), st.Real(14)).cast<float>();
    m.point_count = static_cast<uint64_t>(st.Int(15));
    m.time_ns = st.Int(16);
    return m;
  }

  Result<Session> GetSessionLocked(const std::string& id) {
    Stmt st(db_, "SELECT id, name, sensor, state, created_ns FROM sessions WHERE id = ?");
    st.Bind(1, id);
    const int rc = st.Step();
    if (rc == SQLITE_ROW) return ReadSession(st);
    if (rc == SQLITE_DONE) return MakeError("no session '" + id + "'");
    return MakeError("reading session '" + id + "': " + st.Error());
  }

  Status DeleteSessionLocked(const std::string& id) {
    // Removing committed data moves the epoch: followers rebuild their index.
    if (auto b = Exec("BEGIN IMMEDIATE"); !b) return MakeError("deleting session '" + id + "': " + b.error());
    Stmt epoch(db_,
               "UPDATE map_changes SET epoch = epoch + 1 WHERE EXISTS (SELECT 1 FROM sessions WHERE id = ? "
               "AND state = 1)");
    epoch.Bind(1, id);
    Stmt st(db_, "DELETE FROM sessions WHERE id = ?");  // cascades to submaps and blobs
    st.Bind(1, id);
    if (epoch.Step() != SQLITE_DONE || st.Step() != SQLITE_DONE) {
      const std::string err = st.Error();
      (void)Exec("ROLLBACK");
      return MakeError("deleting session '" + id + "': " + err);
    }
    if (auto c = Exec("COMMIT"); !c) {
      (void)Exec("ROLLBACK");
      return MakeError("deleting session '" + id + "': " + c.error());
    }
    return Status::Ok();
  }

  Result<SubmapRecord> GetSubmapLocked(const std::string& id) {
    Stmt st(db_,
            (std::string("SELECT ") + kSubmapColumns + ", m.geometry, m.geometry_crc FROM submaps m WHERE m.id = ?")
                .c_str());
    st.Bind(1, id);
    const int rc = st.Step();
    if (rc == SQLITE_DONE) return MakeError("no submap '" + id + "'");
    if (rc != SQLITE_ROW) return MakeError("reading submap '" + id + "': " + st.Error());
    SubmapRecord r;
    r.meta = ReadSubmap(st);
    r.geometry = st.Blob(17);
    if (Crc32(r.geometry) != static_cast<uint32_t>(st.Int(18)))
      return MakeError("submap '" + id + "': stored geometry fails its checksum; the store file is damaged");
    Stmt b(db_, "SELECT role, kind, data, crc FROM submap_blobs WHERE submap_id = ? ORDER BY role, kind");
    b.Bind(1, id);
    while (b.Step() == SQLITE_ROW) {
      std::string data = b.Blob(2);
      if (Crc32(data) != static_cast<uint32_t>(b.Int(3)))
        return MakeError("submap '" + id + "': stored blob '" + b.Text(1) + "' fails its checksum");
      (b.Int(0) == kDescriptorRole ? r.descriptors : r.local_features)[b.Text(1)] = std::move(data);
    }
    return r;
  }

  Result<PutOutcome> PutOneLocked(const SubmapRecord& r, std::set<std::string>* open_checked) {
    const Submap& m = r.meta;
    if (m.id.empty()) return MakeError("id is empty");
    if (r.geometry.empty()) return MakeError("geometry blob is empty");
    if (!open_checked->count(m.session_id)) {
      auto s = GetSessionLocked(m.session_id);
      if (!s) return MakeError(s.error() + "; create the session first");
      if (s->state != SessionState::kOpen)
        return MakeError("session '" + m.session_id + "' is committed and cannot be written to");
      open_checked->insert(m.session_id);
    }
    if (auto existing = GetSubmapLocked(m.id); existing.ok()) {
      if (SameSubmapRecord(*existing, r)) return PutOutcome::kAlreadyPresent;
      return MakeError("a different submap is already stored under this id (ids are client-given and immutable)");
    }
    const Eigen::Quaterniond q(m.origin.linear());
    const Eigen::Vector3d t = m.origin.translation();
    Stmt st(db_,
            "INSERT INTO submaps(id, session_id, tx, ty, tz, qx, qy, qz, qw, min_x, min_y, min_z, max_x, max_y, "
            "max_z, point_count, time_ns, geometry, geometry_crc) VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
    st.Bind(1, m.id).Bind(2, m.session_id).Bind(3, t.x()).Bind(4, t.y()).Bind(5, t.z());
    st.Bind(6, q.x()).Bind(7, q.y()).Bind(8, q.z()).Bind(9, q.w());
    for (int k = 0; k < 3; ++k) st.Bind(10 + k, double{m.bounds_map.min[k]}).Bind(13 + k, double{m.bounds_map.max[k]});
    st.Bind(16, static_cast<int64_t>(m.point_count)).Bind(17, m.time_ns).BindBlob(18, r.geometry);
    st.Bind(19, int64_t{Crc32(r.geometry)});
    if (st.Step() != SQLITE_DONE) return MakeError(st.Error());
    for (int role : {kDescriptorRole, kLocalFeatureRole}) {
      for (const auto& [kind, data] : role == kDescriptorRole ? r.descriptors : r.local_features) {
        Stmt b(db_, "INSERT INTO submap_blobs(submap_id, role, kind, data, crc) VALUES(?, ?, ?, ?, ?)");
        b.Bind(1, m.id).Bind(2, int64_t{role}).Bind(3, kind).BindBlob(4, data).Bind(5, int64_t{Crc32(data)});
        if (b.Step() != SQLITE_DONE) return MakeError("blob '" + kind + "': " + b.Error());
      }
    }
    return PutOutcome::kStored;
  }

  std::mutex mu_;  // one connection, serialised; SQLite has one writer anyway
  sqlite3* db_;
  std::string path_;
};

}  // namespace

Result<std::unique_ptr<MapStore>> OpenSqliteStore(const SqliteStoreConfig& config) {
  if (config.path.empty()) return MakeError("OpenSqliteStore: path is empty");
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(config.path.c_str(), &db,
                                 SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close_v2(db);
    return MakeError(config.path + ": cannot open store: " + msg);
  }
  auto store = std::make_unique<SqliteStore>(db, config.path);
  if (auto st = store->Init(config); !st) return MakeError(st.error());
  return std::unique_ptr<MapStore>(std::move(store));
}

}  // namespace cairn
