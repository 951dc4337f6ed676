#pragma once
// The store backends every store test runs against: SQLite in a temporary
// file, and PostgreSQL in a fresh schema of the server scripts/with-postgres.sh
// started (CAIRN_POSTGRES_URL). Without that server the PostgreSQL cases skip
// visibly, or fail under CAIRN_REQUIRE_POSTGRES=1 (CI).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "store/map_store.h"

namespace cairn::testing {

inline const char* PostgresUrl() {
  const char* v = std::getenv("CAIRN_POSTGRES_URL");
  return v && *v ? v : nullptr;
}

inline bool PostgresRequired() {
  const char* v = std::getenv("CAIRN_REQUIRE_POSTGRES");
  return v && std::strcmp(v, "1") == 0;
}

// A schema name no other test process uses.
inline std::string FreshSchema() {
  std::random_device rd;
  return "t" + std::to_string(getpid()) + "_" + std::to_string(rd() % 1000000);
}

// Where one test's store lives: reopening the same location gives the same
// store (restart tests).
struct StoreLocation {
  std::string backend;  // "sqlite" or "postgresql"
  StoreConfig config;
};

inline std::string BackendName(const ::testing::TestParamInfo<std::string>& info) { return info.param; }

}  // namespace cairn::testing

// In SetUp of a backend-parameterised test: skips (or fails when required)
// a PostgreSQL case without a server.
#define CAIRN_NEED_BACKEND(backend)                                                                          \
  do {                                                                                                       \
    if ((backend) == "postgresql" && !::cairn::testing::PostgresUrl()) {                                     \
      if (::cairn::testing::PostgresRequired()) FAIL() << "CAIRN_REQUIRE_POSTGRES=1 but no CAIRN_POSTGRES_URL"; \
      GTEST_SKIP() << "no PostgreSQL: run under scripts/with-postgres.sh (sets CAIRN_POSTGRES_URL)";        \
    }                                                                                                        \
  } while (0)
