#pragma once
// The query-side view of a map: each committed submap's place descriptors
// and local features in memory, an ANN index over Scan Context ring keys,
// and a small cache of decoded geometry prepared for registration.
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "descriptors/local_features.h"
#include "descriptors/scan_context.h"
#include "index/descriptor_index.h"
#include "map/types.h"
#include "registration/gicp.h"

namespace cairn {

// Descriptor kinds as stored in the map store.
inline constexpr const char* kScanContextKind = "scan_context";
inline constexpr const char* kFpfhKind = "fpfh";

struct PlaceConfig {
  // Scan Context over the submap crop radius, so queries and submaps cover
  // the same disc (ScanContextConfig's own default is the reference 80 m).
  ScanContextConfig scan_context{20, 60, 40.f};
  FpfhConfig fpfh;
  HnswConfig hnsw;
  GicpConfig gicp;
  size_t geometry_cache_submaps = 256;  // prepared GICP targets kept in memory
};

// Descriptor and local-feature blobs of one submap cloud (in its own frame),
// computed at ingest and stored with the submap.
struct SubmapDescriptors {
  std::map<std::string, std::string> descriptors;
  std::map<std::string, std::string> local_features;
};
Result<SubmapDescriptors> ComputeSubmapDescriptors(const PointCloud& cloud, const PlaceConfig& config = {});

struct MapSubmap {
  Submap meta;
  ScanContext scan_context;
  LocalFeatures features;
};

// Returns the decoded geometry of a submap (in its frame), e.g. from the store.
using GeometryLoader = std::function<Result<PointCloud>(const std::string& submap_id)>;

class PlaceMap {
 public:
  explicit PlaceMap(const PlaceConfig& config = {}, GeometryLoader loader = {});

  // Adds a submap from its stored blobs; both kinds must be present.
  Status Add(const Submap& meta, const std::map<std::string, std::string>& descriptors,
             const std::map<std::string, std::string>& local_features);

  size_t size() const { return submaps_.size(); }
  const MapSubmap& submap(uint32_t label) const { return submaps_[label]; }
  const DescriptorIndex& ring_index() const { return ring_index_; }
  const PlaceConfig& config() const { return config_; }
  // Labels of submaps whose origin lies within radius_m of (x, y).
  std::vector<uint32_t> Near(double x, double y, double radius_m) const;

  // Prepared registration target of a submap; decoded and cached on first use.
  Result<std::shared_ptr<const GicpCloud>> Geometry(uint32_t label) const;

 private:
  PlaceConfig config_;
  GeometryLoader loader_;
  std::vector<MapSubmap> submaps_;  // by label (same labels as ring_index_)
  DescriptorIndex ring_index_;

  mutable std::mutex cache_mu_;
  mutable std::list<uint32_t> lru_;
  mutable std::unordered_map<uint32_t, std::pair<std::shared_ptr<const GicpCloud>, std::list<uint32_t>::iterator>> cache_;
};

}  // namespace cairn
