#pragma once
// Turns built submaps into store records: Draco-encoded geometry plus the
// metadata the store indexes. Shared by the ingest tools and (later) the
// server's IngestScans, so both store byte-identical records for the same
// scans, which is what makes re-running an ingest idempotent.
#include <string>

#include "codec/draco_codec.h"
#include "map/submap_builder.h"
#include "store/map_store.h"

namespace cairn {

// "<session>/<sequence as 6 digits>": stable, sortable, client-reproducible.
std::string SubmapId(const std::string& session_id, uint64_t sequence);

Result<SubmapRecord> MakeSubmapRecord(const BuiltSubmap& built, const std::string& session_id,
                                      const DracoEncodeConfig& codec = {});

}  // namespace cairn
