#pragma once
// Copies a map between stores of either backend: every committed session
// with its submaps, geometry, descriptors and local features, unchanged.
// It is the backup (PostgreSQL or SQLite -> one SQLite file), the restore
// (the file -> a store) and the migration from one machine to a fleet
// (SQLite -> PostgreSQL). Runs online: committed sessions are immutable, so
// each is copied consistently while servers go on reading and ingesting;
// open sessions (ingests in progress) are left out. Rerunning an
// interrupted copy resumes it: identical submaps are skipped and a session
// already committed in the target is checked, not copied again.
#include <cstddef>
#include <functional>
#include <string>

#include "common/result.h"
#include "store/map_store.h"

namespace cairn {

struct CopyMapConfig {
  size_t batch_submaps = 16;  // submaps per target transaction
};

struct CopyReport {
  size_t sessions_copied = 0;
  size_t sessions_already_there = 0;
  size_t sessions_open_skipped = 0;
  size_t submaps_copied = 0;
  size_t submaps_already_there = 0;
  uint64_t bytes = 0;  // geometry + descriptor + local-feature bytes copied
};

// `progress(done, total)` after each batch, in submaps over all sessions.
Result<CopyReport> CopyMap(MapStore& from, MapStore& to, const CopyMapConfig& config = {},
                           const std::function<void(size_t, size_t)>& progress = {});

}  // namespace cairn
