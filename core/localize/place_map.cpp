#include "localize/place_map.h"

#include "geometry/ground.h"
#include "geometry/voxel.h"

namespace cairn {

PointCloud LevelledPlaceCloud(const PointCloud& cloud, const PlaceConfig& config) {
  const PointCloud clean = RemoveIsolatedPoints(cloud, config.isolated_cell_m, config.isolated_min_points);
  const Eigen::Matrix3f level = EstimateLeveling(clean).cast<float>();
  PointCloud levelled;
  levelled.reserve(clean.size());
  const float r2 = config.query_radius_m * config.query_radius_m;
  for (size_t i = 0; i < clean.size(); ++i) {
    const Eigen::Vector3f p = level * clean.xyz[i];
    if (p.head<2>().squaredNorm() <= r2) levelled.push_back(p, clean.intensity[i]);
  }
  return levelled;
}

Result<SubmapDescriptors> ComputeSubmapDescriptors(const PointCloud& cloud, const PlaceConfig& config) {
  SubmapDescriptors out;
  // Scan Context of the gravity-aligned cloud without isolated returns, as for queries.
  const PointCloud levelled = LevelledPlaceCloud(cloud, config);
  const ScanContext sc = ComputeScanContext(levelled, config.scan_context);
  out.descriptors[kScanContextKind] = SerializeScanContext(sc, config.scan_context.max_radius_m);
  auto f = ComputeFpfh(cloud, config.fpfh);
  if (!f) return MakeError(f.error());
  out.local_features[kFpfhKind] = SerializeLocalFeatures(*f);
  return out;
}

PlaceMap::PlaceMap(const PlaceConfig& config, GeometryLoader loader)
    : config_(config), loader_(std::move(loader)), ring_index_(RingKeySize(config.scan_context), config.hnsw) {}

Status PlaceMap::Add(const Submap& meta, const std::map<std::string, std::string>& descriptors,
                     const std::map<std::string, std::string>& local_features) {
  const auto sc_blob = descriptors.find(kScanContextKind);
  const auto lf_blob = local_features.find(kFpfhKind);
  if (sc_blob == descriptors.end() || lf_blob == local_features.end())
    return MakeError("submap '" + meta.id + "' lacks its scan_context descriptor or fpfh features; re-ingest it");
  auto sc = DeserializeScanContext(sc_blob->second, config_.scan_context.ring_key_harmonics);
  if (!sc) return MakeError("submap '" + meta.id + "': " + sc.error());
  if (sc->bins.rows() != config_.scan_context.rings || sc->bins.cols() != config_.scan_context.sectors)
    return MakeError("submap '" + meta.id + "': scan context shape differs from the configured one");
  auto lf = DeserializeLocalFeatures(lf_blob->second);
  if (!lf) return MakeError("submap '" + meta.id + "': " + lf.error());
  if (ring_index_.label(meta.id) >= 0) return MakeError("submap '" + meta.id + "' is already in the place map");
  if (auto st = ring_index_.Add(meta.id, sc->ring_key); !st) return st;
  submaps_.push_back({meta, std::move(sc).value(), std::move(lf).value()});
  return Status::Ok();
}

std::vector<uint32_t> PlaceMap::Near(double x, double y, double radius_m) const {
  std::vector<uint32_t> out;
  const double r2 = radius_m * radius_m;
  for (uint32_t l = 0; l < submaps_.size(); ++l) {
    const Eigen::Vector3d p = submaps_[l].meta.origin.translation();
    if ((p.x() - x) * (p.x() - x) + (p.y() - y) * (p.y() - y) <= r2) out.push_back(l);
  }
  return out;
}

Result<std::shared_ptr<const GicpCloud>> PlaceMap::Geometry(uint32_t label) const {
  {
    std::lock_guard lock(cache_mu_);
    auto it = cache_.find(label);
    if (it != cache_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.second);
      return it->second.first;
    }
  }
  if (!loader_) return MakeError("place map has no geometry loader");
  auto cloud = loader_(submaps_[label].meta.id);  // decode outside the lock
  if (!cloud) return MakeError(cloud.error());
  auto prepared = std::make_shared<const GicpCloud>(PrepareGicpCloud(*cloud, config_.gicp));
  std::lock_guard lock(cache_mu_);
  if (auto it = cache_.find(label); it != cache_.end()) return it->second.first;  // raced: keep the first
  lru_.push_front(label);
  cache_.emplace(label, std::make_pair(prepared, lru_.begin()));
  while (cache_.size() > config_.geometry_cache_submaps) {
    cache_.erase(lru_.back());
    lru_.pop_back();
  }
  return std::shared_ptr<const GicpCloud>(prepared);
}

}  // namespace cairn
