#pragma once
// The map store keeps sessions, submap records and their blobs. It knows no
// algorithms: geometry, descriptors and local features are opaque bytes
// tagged by kind. Backends: SQLite (embedded, one machine, the default) and
// PostgreSQL + PostGIS (shared by several servers); both pass one suite.
//
// Ingest semantics:
//  - a session is created open, receives submaps, and becomes visible to
//    queries only when committed (atomically);
//  - submap ids are client-given: re-sending an identical submap is a no-op,
//    a different one under the same id is an error;
//  - an open session can be resumed (CreateSession again with the same
//    fields) or aborted (deletes it and everything in it);
//  - a call that returned Ok is durable.
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "map/types.h"

namespace cairn {

struct SubmapRecord {
  Submap meta;
  std::string geometry;                               // Draco blob (codec/draco_codec.h)
  std::map<std::string, std::string> descriptors;     // kind -> blob, e.g. "scan_context"
  std::map<std::string, std::string> local_features;  // kind -> blob, e.g. "fpfh"
};

enum class PutOutcome { kStored, kAlreadyPresent };

// Whether a re-sent record is the stored one (an idempotent re-send): the
// same bytes, and the same pose and bounds up to what the backends' columns
// round (quaternions, doubles).
bool SameSubmapRecord(const SubmapRecord& a, const SubmapRecord& b);

struct SubmapFilter {
  std::optional<std::string> session_id;
  std::optional<Aabb> intersects;    // map-frame box; only x and y are tested
  bool include_uncommitted = false;  // ingest tools see open sessions; queries never do
  // Blob kinds ListSubmapBlobs leaves out: large derived blobs that are read
  // one submap at a time when needed (a prepared registration cloud).
  std::vector<std::string> skip_kinds;
};

struct StoreSummary {
  size_t sessions_committed = 0;
  size_t sessions_open = 0;
  size_t submaps = 0;           // in committed sessions
  uint64_t points = 0;          // in committed sessions
  uint64_t geometry_bytes = 0;  // in committed sessions
  uint64_t descriptor_bytes = 0;
  uint64_t local_feature_bytes = 0;
  uint64_t file_bytes = 0;
  std::vector<std::string> descriptor_kinds;
  std::optional<Aabb> extent;  // of committed submaps, map frame; unset when there are none
};

// Where the map stands, for servers that follow changes made by others:
// commit_seq grows with every commit (each committed session carries the
// value its commit set), epoch with every removal of committed data.
struct ChangeCursor {
  uint64_t epoch = 0;
  uint64_t commit_seq = 0;
  bool operator==(const ChangeCursor&) const = default;
};

class MapStore {
 public:
  virtual ~MapStore() = default;

  // Creates an open session, or resumes it when an open session with the
  // same id, name and sensor exists. Errors when the id is committed or
  // taken with different fields.
  virtual Result<Session> CreateSession(const Session& session) = 0;
  virtual Result<Session> GetSession(const std::string& id) = 0;
  virtual Result<std::vector<Session>> ListSessions() = 0;
  virtual Status CommitSession(const std::string& id) = 0;
  virtual Status AbortSession(const std::string& id) = 0;   // open sessions only
  virtual Status DeleteSession(const std::string& id) = 0;  // any state

  // Stores a batch in one transaction: all or nothing. Every record's
  // session must exist and be open.
  virtual Result<std::vector<PutOutcome>> PutSubmaps(const std::vector<SubmapRecord>& batch) = 0;
  // Adds or replaces a descriptor blob of an existing submap (descriptors
  // are derived data and may be recomputed by a newer algorithm).
  virtual Status PutDescriptor(const std::string& submap_id, const std::string& kind, const std::string& blob) = 0;

  virtual Result<SubmapRecord> GetSubmap(const std::string& id, bool include_uncommitted = false) = 0;
  virtual Result<std::vector<Submap>> ListSubmaps(const SubmapFilter& filter = {}) = 0;
  // Records with their descriptor and local-feature blobs but without
  // geometry, in one pass: what an index rebuild at start-up needs.
  virtual Result<std::vector<SubmapRecord>> ListSubmapBlobs(const SubmapFilter& filter = {}) = 0;
  // with_blob_stats false: leaves descriptor and local-feature bytes and
  // kinds out (they read every blob row: O(map) work a frequent caller such
  // as GetMapInfo does not need).
  virtual Result<StoreSummary> Summary(bool with_blob_stats = true) = 0;
  // The current cursor (one small read: servers poll it).
  virtual Result<ChangeCursor> Changes() = 0;
  // Sessions whose commit came after `commit_seq`, in commit order.
  virtual Result<std::vector<std::string>> SessionsCommittedAfter(uint64_t commit_seq) = 0;
  // Backend self-check ("ok" when healthy), e.g. SQLite's integrity_check.
  virtual Result<std::string> IntegrityCheck() = 0;
  // A read replica (a PostgreSQL hot standby): reads work, writes fail.
  virtual bool read_only() const { return false; }
  // On a read replica: how far its data trails the primary, seconds (0 when
  // it has replayed all it received). A primary has no lag: 0.
  virtual Result<double> ReplicationLagSeconds() { return 0.0; }
};

struct SqliteStoreConfig {
  std::string path;            // database file; created if missing
  bool durable = true;         // synchronous=FULL: an acknowledged write survives power loss
  int busy_timeout_ms = 5000;  // wait this long for another process's lock
};

// Opens (and creates or migrates) an embedded store.
Result<std::unique_ptr<MapStore>> OpenSqliteStore(const SqliteStoreConfig& config);

struct PostgresStoreConfig {
  std::string url;               // libpq URL: postgresql://user[:password]@host:port/database[?options]
  std::string schema = "cairn";  // tables live in this schema (created if missing): several maps per database
  // A call that hears nothing from the database this long is abandoned as a
  // lost connection (retryable): a stopped or hung PostgreSQL fails calls
  // instead of hanging them. Silence, not call length: a long result that
  // keeps streaming is never cut.
  int silence_timeout_ms = 10000;
  int connect_timeout_s = 0;  // libpq connect_timeout unless the URL sets one; 0: the silence timeout (>= 2 s)
};

// Connects to PostgreSQL (PostGIS installed, or creatable by this user) and
// creates or migrates the schema. A lost connection is re-established by the
// next call.
Result<std::unique_ptr<MapStore>> OpenPostgresStore(const PostgresStoreConfig& config);

// A store named by one string, as the server and tools take it:
// "postgresql://..." or "postgres://..." -> PostgreSQL (in `pg_schema`);
// "sqlite:PATH" or a plain PATH -> SQLite.
struct StoreConfig {
  std::string spec;
  std::string pg_schema = "cairn";
  bool durable = true;                // SQLite only; PostgreSQL keeps the server's synchronous_commit
  int pg_silence_timeout_ms = 10000;  // PostgresStoreConfig::silence_timeout_ms
};
Result<std::unique_ptr<MapStore>> OpenStore(const StoreConfig& config);
bool IsPostgresSpec(const std::string& spec);

}  // namespace cairn
