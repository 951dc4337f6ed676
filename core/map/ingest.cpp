#include "map/ingest.h"

#include <cstdio>

namespace cairn {

std::string SubmapId(const std::string& session_id, uint64_t sequence) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "/%06llu", static_cast<unsigned long long>(sequence));
  return session_id + buf;
}

Result<SubmapRecord> MakeSubmapRecord(const BuiltSubmap& built, const std::string& session_id,
                                      const DracoEncodeConfig& codec) {
  auto geometry = EncodeDraco(built.cloud, codec);
  if (!geometry) return MakeError(geometry.error());
  SubmapRecord r;
  r.meta.id = SubmapId(session_id, built.sequence);
  r.meta.session_id = session_id;
  r.meta.origin = built.origin;
  r.meta.bounds_map = MapBounds(Bounds(built.cloud), built.origin);
  r.meta.point_count = built.cloud.size();
  r.meta.time_ns = built.time_ns;
  r.geometry = std::move(geometry).value();
  return r;
}

}  // namespace cairn
