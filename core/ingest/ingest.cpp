#include "ingest/ingest.h"

#include <cstdio>

#include "registration/gicp_blob.h"

namespace cairn {

std::string SubmapId(const std::string& session_id, uint64_t sequence) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "/%06llu", static_cast<unsigned long long>(sequence));
  return session_id + buf;
}

Result<SubmapRecord> MakeSubmapRecord(const BuiltSubmap& built, const std::string& session_id,
                                      const DracoEncodeConfig& codec, const PlaceConfig* place,
                                      const std::vector<CameraFrame>* frames) {
  auto geometry = EncodeDraco(built.cloud, codec);
  if (!geometry) return MakeError(geometry.error());
  SubmapRecord r;
  r.meta.id = SubmapId(session_id, built.sequence);
  r.meta.session_id = session_id;
  r.meta.origin = built.origin;
  r.meta.bounds_map = MapBounds(built.cloud, built.origin);
  r.meta.point_count = built.cloud.size();
  r.meta.time_ns = built.time_ns;
  r.geometry = std::move(geometry).value();
  if (place) {
    auto d = ComputeSubmapDescriptors(built.cloud, *place, built.travel_yaw_rad, &built.reference_scan);
    if (!d) return MakeError("submap " + r.meta.id + ": " + d.error());
    r.descriptors = std::move(d->descriptors);
    r.local_features = std::move(d->local_features);
    if (frames && !frames->empty()) {
      auto images = ComputeImageDescriptors(built.cloud, *frames, *place);
      if (!images) return MakeError("submap " + r.meta.id + ": " + images.error());
      r.descriptors.merge(images->descriptors);
      r.local_features.merge(images->local_features);
    }
  }
  return r;
}

Result<GicpCloud> RegistrationTarget(const SubmapRecord& record, const PlaceConfig& config) {
  if (auto it = record.local_features.find(kRegistrationKind); it != record.local_features.end())
    if (auto stored = DeserializeGicpCloud(it->second, config.gicp.voxel_m); stored) return stored;
  auto cloud = DecodeDraco(record.geometry);
  if (!cloud) return MakeError("submap '" + record.meta.id + "': " + cloud.error());
  return PrepareGicpCloud(*cloud, config.gicp);
}

SubmapFilter IndexBlobs() {
  SubmapFilter f;
  f.skip_kinds = {kRegistrationKind};  // read per submap, at a query's cache miss
  return f;
}

Result<std::unique_ptr<PlaceMap>> LoadPlaceMap(MapStore& store, const PlaceConfig& config) {
  auto records = store.ListSubmapBlobs(IndexBlobs());
  if (!records) return MakeError(records.error());
  auto loader = [&store](const std::string& id) -> Result<PointCloud> {
    auto r = store.GetSubmap(id);
    if (!r) return MakeError(r.error());
    return DecodeDraco(r->geometry);
  };
  auto registration = [&store, config](const std::string& id) -> Result<GicpCloud> {
    auto r = store.GetSubmap(id);
    if (!r) return MakeError(r.error());
    return RegistrationTarget(*r, config);
  };
  auto map = std::make_unique<PlaceMap>(config, loader, registration);
  for (const auto& r : *records)
    if (auto st = map->Add(r.meta, r.descriptors, r.local_features); !st) return MakeError(st.error());
  return map;
}

}  // namespace cairn
