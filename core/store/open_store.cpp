#include "store/map_store.h"

namespace cairn {

bool IsPostgresSpec(const std::string& spec) {
  return spec.rfind("postgresql://", 0) == 0 || spec.rfind("postgres://", 0) == 0;
}

Result<std::unique_ptr<MapStore>> OpenStore(const StoreConfig& config) {
  if (IsPostgresSpec(config.spec)) return OpenPostgresStore({config.spec, config.pg_schema});
  std::string path = config.spec;
  if (path.rfind("sqlite:", 0) == 0) path = path.substr(7);
  SqliteStoreConfig sqlite;
  sqlite.path = path;
  sqlite.durable = config.durable;
  return OpenSqliteStore(sqlite);
}

}  // namespace cairn
