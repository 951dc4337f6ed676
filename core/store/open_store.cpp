#include "store/map_store.h"

namespace cairn {

bool SameSubmapRecord(const SubmapRecord& a, const SubmapRecord& b) {
  const auto& x = a.meta;
  const auto& y = b.meta;
  const bool pose_same = (x.origin.matrix() - y.origin.matrix()).cwiseAbs().maxCoeff() < 1e-9;
  return x.session_id == y.session_id && pose_same && x.point_count == y.point_count && x.time_ns == y.time_ns &&
         (x.bounds_map.min - y.bounds_map.min).cwiseAbs().maxCoeff() < 1e-4f &&
         (x.bounds_map.max - y.bounds_map.max).cwiseAbs().maxCoeff() < 1e-4f && a.geometry == b.geometry &&
         a.descriptors == b.descriptors && a.local_features == b.local_features;
}

bool IsPostgresSpec(const std::string& spec) {
  return spec.rfind("postgresql://", 0) == 0 || spec.rfind("postgres://", 0) == 0;
}

Result<std::unique_ptr<MapStore>> OpenStore(const StoreConfig& config) {
  if (IsPostgresSpec(config.spec)) {
    PostgresStoreConfig pg;
    pg.url = config.spec;
    pg.schema = config.pg_schema;
    pg.silence_timeout_ms = config.pg_silence_timeout_ms;
    return OpenPostgresStore(pg);
  }
  std::string path = config.spec;
  if (path.rfind("sqlite:", 0) == 0) path = path.substr(7);
  SqliteStoreConfig sqlite;
  sqlite.path = path;
  sqlite.durable = config.durable;
  return OpenSqliteStore(sqlite);
}

}  // namespace cairn
