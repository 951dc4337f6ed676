#include "localize/place_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iterator>

#include "codec/latent_codec.h"
#include "geometry/ground.h"
#include "geometry/voxel.h"
#include "registration/gicp_blob.h"

namespace cairn {

const char* ToString(DescriptorKind k) {
  switch (k) {
    case DescriptorKind::kScanContext: return kScanContextKind;
    case DescriptorKind::kRetriever: return kRetrieverKind;
    case DescriptorKind::kFusion: return "fusion";
    case DescriptorKind::kImage: return "image";
  }
  return "unknown";
}

Result<DescriptorKind> ParseDescriptorKind(const std::string& name) {
  if (name == kScanContextKind) return DescriptorKind::kScanContext;
  if (name == kRetrieverKind) return DescriptorKind::kRetriever;
  if (name == "fusion") return DescriptorKind::kFusion;
  if (name == "image") return DescriptorKind::kImage;
  return MakeError("unknown descriptor kind '" + name + "'; use scan_context, retriever, fusion or image");
}

Result<std::vector<DescriptorVector>> DeserializeDescriptorVectors(std::string_view blob) {
  std::vector<DescriptorVector> out;
  while (!blob.empty()) {
    if (blob.size() < 12) return MakeError("descriptor vectors: a truncated record");
    uint32_t dim = 0;
    std::memcpy(&dim, blob.data() + 4, 4);
    const size_t n = 12 + 4 * static_cast<size_t>(dim);
    if (dim > (1u << 20) || blob.size() < n) return MakeError("descriptor vectors: a truncated record");
    auto d = DeserializeDescriptorVector(blob.substr(0, n));
    if (!d) return MakeError(d.error());
    out.push_back(std::move(d).value());
    blob.remove_prefix(n);
  }
  return out;
}

std::string ImageBagId(const std::string& submap_id, int k) { return submap_id + "#" + std::to_string(k); }

std::string SubmapOfImageBag(const std::string& bag_id) {
  const size_t at = bag_id.rfind('#');
  return at == std::string::npos ? bag_id : bag_id.substr(0, at);
}

std::string SerializeDescriptorVector(const DescriptorVector& d) {
  std::string out(12 + 4 * d.v.size(), '\0');
  std::memcpy(out.data(), "GDV1", 4);
  const auto dim = static_cast<uint32_t>(d.v.size());
  std::memcpy(out.data() + 4, &dim, 4);
  std::memcpy(out.data() + 8, &d.model, 4);
  std::memcpy(out.data() + 12, d.v.data(), 4 * d.v.size());
  return out;
}

Result<DescriptorVector> DeserializeDescriptorVector(std::string_view blob) {
  if (blob.size() < 12 || std::memcmp(blob.data(), "GDV1", 4) != 0)
    return MakeError("descriptor vector blob lacks its GDV1 header");
  uint32_t dim = 0;
  std::memcpy(&dim, blob.data() + 4, 4);
  if (blob.size() != 12 + 4ull * dim)
    return MakeError("descriptor vector blob holds " + std::to_string(blob.size()) + " bytes, expected " +
                     std::to_string(12 + 4ull * dim) + " for dimension " + std::to_string(dim));
  DescriptorVector d;
  std::memcpy(&d.model, blob.data() + 8, 4);
  d.v.resize(dim);
  std::memcpy(d.v.data(), blob.data() + 12, 4ull * dim);
  if (!d.v.allFinite()) return MakeError("descriptor vector blob holds non-finite values");
  return d;
}

std::string SerializeLeveling(const Eigen::Matrix3f& r) {
  std::string out(4 + 9 * 4, '\0');
  std::memcpy(out.data(), "LEV1", 4);
  const Eigen::Matrix<float, 3, 3, Eigen::RowMajor> rm = r;
  std::memcpy(out.data() + 4, rm.data(), 9 * 4);
  return out;
}

Result<Eigen::Matrix3f> DeserializeLeveling(std::string_view blob) {
  if (blob.size() != 4 + 9 * 4 || std::memcmp(blob.data(), "LEV1", 4) != 0)
    return MakeError("leveling blob is not a LEV1 blob of 40 bytes (" + std::to_string(blob.size()) + " bytes)");
  Eigen::Matrix<float, 3, 3, Eigen::RowMajor> rm;
  std::memcpy(rm.data(), blob.data() + 4, 9 * 4);
  if (!rm.allFinite()) return MakeError("leveling blob holds non-finite values");
  return Eigen::Matrix3f(rm);
}

Eigen::Matrix3f PlaceLeveling(const PointCloud& cloud, const PlaceConfig& config) {
  return PrepareSubmapCloud(cloud, QueryCloud(config)).leveling;
}

QueryCloudConfig QueryCloud(const PlaceConfig& c) {
  QueryCloudConfig q;
  q.voxel_m = c.query_voxel_m;
  q.isolated_cell_m = c.isolated_cell_m;
  q.isolated_min_points = c.isolated_min_points;
  q.radius_m = c.query_radius_m;
  return q;
}

PointCloud LeveledPlaceCloud(const PointCloud& cloud, const PlaceConfig& config) {
  return PrepareSubmapCloud(cloud, QueryCloud(config)).disc;
}

float TravelYaw(double travel_yaw_rad) { return static_cast<float>(std::remainder(travel_yaw_rad, 2 * M_PI)); }

std::string RetrieverDescriptorBlob(const LearnedModel& model, const LatentCloud& latent) {
  return SerializeDescriptorVector({MapRetrieverDescriptor(model, latent), model.fingerprint});
}

namespace {

bool CellLess(const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
  return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
}

// The occupied cells of a cloud, keyed as EncodeCloud keys them, sorted.
std::vector<Eigen::Vector3i> OccupiedCells(const std::vector<Eigen::Vector3f>& points, float voxel_m) {
  std::vector<Eigen::Vector3i> keys;
  keys.reserve(points.size());
  for (const auto& p : points)
    if (p.allFinite())
      keys.emplace_back(static_cast<int>(std::floor(p.x() / voxel_m)), static_cast<int>(std::floor(p.y() / voxel_m)),
                        static_cast<int>(std::floor(p.z() / voxel_m)));
  std::sort(keys.begin(), keys.end(), CellLess);
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

// A latent made elsewhere must be this model's codes of this very cloud:
// codes of another cloud, frame or model would be stored and searched as if
// they were, and nothing downstream could tell.
Status CheckGivenLatent(const GivenLatent& given, const PreparedSubmapCloud& place, const LearnedModel& model,
                        const GivenLatentCheck& check) {
  if (auto st = CheckLatentModel(given.latent, model); !st) return MakeError("the latent cloud was " + st.error());
  if (!given.leveling.allFinite()) return MakeError("its leveling is not finite");
  const Eigen::Matrix3d d = given.leveling.cast<double>() * place.leveling.cast<double>().transpose();
  const double deg = std::acos(std::clamp((d.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
  if (!(deg <= check.max_leveling_deg)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "its leveling is %.2f degrees from the geometry's own (at most %.2f)", deg,
                  check.max_leveling_deg);
    return MakeError(std::string(buf) + "; encode the geometry as the server does (api::EncodeLatentSubmap)");
  }
  const std::vector<Eigen::Vector3i> cells = OccupiedCells(place.disc.xyz, given.latent.voxel_m);
  std::vector<Eigen::Vector3i> sent = given.latent.keys;
  std::sort(sent.begin(), sent.end(), CellLess);  // a decoded blob's keys are sorted; a hand-made one may not be
  std::vector<Eigen::Vector3i> common;
  std::set_intersection(sent.begin(), sent.end(), cells.begin(), cells.end(), std::back_inserter(common), CellLess);
  const double of_sent = sent.empty() ? 0.0 : double(common.size()) / sent.size();
  const double of_cells = cells.empty() ? 0.0 : double(common.size()) / cells.size();
  if (of_sent < check.min_cell_overlap || of_cells < check.min_cell_overlap)
    return MakeError(std::to_string(common.size()) + " of its " + std::to_string(sent.size()) +
                     " cells hold the geometry's points, which occupy " + std::to_string(cells.size()) + " (at least " +
                     std::to_string(int(check.min_cell_overlap * 100)) +
                     "% both ways): it encodes another cloud; send this submap's own features or none");
  return Status::Ok();
}

}  // namespace

Result<LocalFeatures> ComputeLocalFeatures(const PointCloud& cloud, const PlaceConfig& config,
                                           const GicpCloud* prepared) {
  if (config.local_features == kFpfhKind) return ComputeFpfh(cloud, config.fpfh);
  if (config.local_features != kFpfhSparseKind)
    return MakeError("unknown local feature recipe '" + config.local_features + "'; use fpfh_sparse or fpfh");
  if (prepared && FeaturesOnRegistrationCloud(config)) return ComputeSparseFpfh(*prepared, config.fpfh);
  GicpConfig surface = config.gicp;
  surface.voxel_m = config.sparse_surface_voxel_m;
  return ComputeSparseFpfh(PrepareGicpCloud(cloud, surface), config.fpfh);
}

bool FeaturesOnRegistrationCloud(const PlaceConfig& config) {
  return config.local_features == kFpfhSparseKind && config.sparse_surface_voxel_m == config.gicp.voxel_m;
}

Result<SurfaceFeatures> ComputeRegistrationCloudAndFeatures(const PointCloud& cloud, const PlaceConfig& config) {
  if (FeaturesOnRegistrationCloud(config))
    return ComputeSurfaceAndSparseFpfh(cloud, config.gicp, config.fpfh);
  SurfaceFeatures out{PrepareGicpCloud(cloud, config.gicp), {}};
  auto f = ComputeLocalFeatures(cloud, config, &out.surface);
  if (!f) return MakeError(f.error());
  out.features = std::move(f).value();
  return out;
}

Result<SubmapDescriptors, DescriptorError> ComputeSubmapDescriptors(const PointCloud& cloud, const PlaceConfig& config,
                                                                    double travel_yaw_rad,
                                                                    const PointCloud* reference_scan,
                                                                    const GivenLatent* given,
                                                                    const GivenLatentCheck& check) {
  if (!std::isfinite(travel_yaw_rad)) return MakeError("travel_yaw_rad must be a finite angle in radians");
  SubmapDescriptors out;
  // Scan Context of the gravity-aligned cloud without isolated returns, as for queries.
  const PreparedSubmapCloud place = PrepareSubmapCloud(cloud, QueryCloud(config));
  const PointCloud& leveled = place.disc;
  // A given latent is checked first: a wrong one fails before the costly features.
  if (given && config.learned)
    if (auto st = CheckGivenLatent(*given, place, *config.learned, check); !st)
      return DescriptorError("given latent cloud: " + st.error(), SubmapInput::kGivenLatent);
  const ScanContext sc = ComputeScanContext(leveled, config.scan_context);
  out.descriptors[kScanContextKind] = SerializeScanContext(sc, config.scan_context.max_radius_m);
  // The registration target a query's pose prior loads; fpfh_sparse's
  // features are computed on the same cloud.
  auto target = ComputeRegistrationCloudAndFeatures(cloud, config);
  if (!target) return MakeError(target.error());
  // Without it (SerializeGicpCloud's one failure) queries prepare the target from the geometry.
  if (auto blob = SerializeGicpCloud(target->surface, config.gicp.voxel_m))
    out.local_features[kRegistrationKind] = *blob;
  out.local_features[config.local_features] = SerializeLocalFeatures(target->features);
  if (config.learned) {
    // The compressed representation and the descriptor computed from it.
    LatentCloud latent =
        given ? given->latent : EncodeCloud(*config.learned, leveled.xyz).latent;  // given: checked above
    // Leveling tilts the frame by a few degrees at most: the heading carries over.
    latent.travel_yaw_rad = TravelYaw(travel_yaw_rad);
    auto blob = EncodeLatentBlob(latent);
    if (!blob) return MakeError("latent encoding: " + blob.error());
    out.local_features[kLatentKind] = std::move(blob).value();
    // A given latent keeps its own leveling: its codes live in that frame.
    out.local_features[kLatentLevelingKind] = SerializeLeveling(given ? given->leveling : place.leveling);
    out.descriptors[kRetrieverKind] = RetrieverDescriptorBlob(*config.learned, latent);
    if (reference_scan && reference_scan->size() > 0) {
      // Prepared exactly as a query scan is.
      EncodedCloud scan = EncodeCloud(*config.learned, PrepareQueryCloud(*reference_scan, QueryCloud(config)).disc);
      scan.latent.travel_yaw_rad = latent.travel_yaw_rad;
      out.descriptors[kRetrieverScanKind] = RetrieverDescriptorBlob(*config.learned, scan.latent);
    }
  }
  return out;
}

namespace {

// The keyframes' bags an image_bow blob holds for this vocabulary: none
// when they were made with other words (or the blob is damaged). Maps
// stored before bags were sparse hold dense GDV1 vectors.
std::vector<SparseVector> StoredBags(std::string_view blob, const Vocabulary& vocabulary) {
  if (auto d = DeserializeSparseVectors(blob); d.ok())
    return d->fingerprint == vocabulary.fingerprint ? std::move(d->vectors) : std::vector<SparseVector>{};
  std::vector<SparseVector> bags;
  auto dense = DeserializeDescriptorVectors(blob);
  if (!dense) return bags;
  for (const auto& v : *dense) {
    if (v.model != vocabulary.fingerprint || static_cast<size_t>(v.v.size()) != vocabulary.size()) continue;
    SparseVector sv;
    for (Eigen::Index w = 0; w < v.v.size(); ++w)
      if (v.v[w] != 0.f) sv.index.push_back(static_cast<uint32_t>(w)), sv.value.push_back(v.v[w]);
    bags.push_back(std::move(sv));
  }
  return bags;
}

}  // namespace

PlaceMap::PlaceMap(const PlaceConfig& config, GeometryLoader loader, RegistrationLoader registration)
    : config_(config),
      loader_(std::move(loader)),
      registration_loader_(std::move(registration)),
      ring_index_(RingKeySize(config.scan_context), config.hnsw),
      retriever_index_(config.learned ? config.learned->config.out : 256, config.hnsw),
      retriever_scan_index_(config.learned ? config.learned->config.out : 256, config.hnsw),
      image_index_(config.vocabulary ? static_cast<int>(config.vocabulary->size()) : 1),
      // Searched exactly (camera queries restrict it to a GNSS prior, or rank a
      // few thousand keyframes in well under a millisecond): no graph to build
      // at every load.
      image_global_index_(config.image_model ? config.image_model->dim() : 1, [&] {
        HnswConfig exact = config.hnsw;
        exact.graph = false;
        return exact;
      }()) {}

Status PlaceMap::Add(const Submap& meta, const std::map<std::string, std::string>& descriptors,
                     const std::map<std::string, std::string>& local_features) {
  const auto sc_blob = descriptors.find(kScanContextKind);
  const auto lf_blob = local_features.find(config_.local_features);
  const bool other_recipe = local_features.count(kFpfhKind) || local_features.count(kFpfhSparseKind);
  if (sc_blob == descriptors.end() || (lf_blob == local_features.end() && !other_recipe))
    return MakeError("submap '" + meta.id + "' lacks its scan_context descriptor or local features; re-ingest it");
  auto sc = DeserializeScanContext(sc_blob->second, config_.scan_context.ring_key_harmonics);
  if (!sc) return MakeError("submap '" + meta.id + "': " + sc.error());
  if (sc->bins.rows() != config_.scan_context.rings || sc->bins.cols() != config_.scan_context.sectors)
    return MakeError("submap '" + meta.id + "': scan context shape differs from the configured one");
  Result<LocalFeatures> lf = MakeError("no local features");
  if (lf_blob != local_features.end()) {
    lf = DeserializeLocalFeatures(lf_blob->second);
  } else {
    // Stored with the other recipe: computed from the geometry, as at ingest
    // (the dequantized blob, not the exact floats, as every stored feature).
    if (!loader_)
      return MakeError("submap '" + meta.id + "' has no " + config_.local_features +
                       " features and this map cannot load geometry; re-ingest it");
    auto cloud = loader_(meta.id);
    if (!cloud) return MakeError("submap '" + meta.id + "': computing " + config_.local_features + ": " + cloud.error());
    auto f = ComputeLocalFeatures(*cloud, config_);
    if (!f) return MakeError("submap '" + meta.id + "': " + f.error());
    lf = DeserializeLocalFeatures(SerializeLocalFeatures(*f));
    ++recomputed_features_;
  }
  if (!lf) return MakeError("submap '" + meta.id + "': " + lf.error());
  if (ring_index_.label(meta.id) >= 0) return MakeError("submap '" + meta.id + "' is already in the place map");
  Eigen::VectorXf retriever;
  if (auto rb = descriptors.find(kRetrieverKind); rb != descriptors.end() && config_.learned) {
    auto d = DeserializeDescriptorVector(rb->second);
    if (!d) return MakeError("submap '" + meta.id + "': " + d.error());
    if (d->model == config_.learned->fingerprint)
      retriever = std::move(d->v);
    else
      ++stale_learned_;  // ingested with other weights: its codes mean something else
  } else if (auto lb = local_features.find(kLatentKind); lb != local_features.end() && config_.learned) {
    auto latent = DecodeLatentBlob(lb->second);
    if (!latent) return MakeError("submap '" + meta.id + "': " + latent.error());
    if (CheckLatentModel(*latent, *config_.learned))
      retriever = MapRetrieverDescriptor(*config_.learned, *latent);
    else
      ++stale_learned_;  // codes of other weights
  }
  if (retriever.size() > 0 && retriever.size() != retriever_index_.dim())
    return MakeError("submap '" + meta.id + "': retriever descriptor has " + std::to_string(retriever.size()) +
                     " dimensions, the configured model " + std::to_string(retriever_index_.dim()));
  Eigen::VectorXf retriever_scan;
  if (auto rb = descriptors.find(kRetrieverScanKind); rb != descriptors.end() && retriever.size() > 0) {
    auto d = DeserializeDescriptorVector(rb->second);
    if (!d) return MakeError("submap '" + meta.id + "': " + kRetrieverScanKind + ": " + d.error());
    if (d->model == config_.learned->fingerprint && d->v.size() == retriever.size()) retriever_scan = std::move(d->v);
  }
  std::shared_ptr<const AnchoredFeatures> image_features;
  std::vector<SparseVector> bags;
  std::vector<Eigen::VectorXf> globals;
  if (auto ib = local_features.find(kImageFeaturesKind); ib != local_features.end()) {
    auto f = DeserializeAnchoredFeatures(ib->second);
    if (!f) return MakeError("submap '" + meta.id + "': " + f.error());
    image_features = std::make_shared<const AnchoredFeatures>(std::move(f).value());
    if (config_.vocabulary) {
      if (auto bb = descriptors.find(kImageBowKind); bb != descriptors.end())
        bags = StoredBags(bb->second, *config_.vocabulary);
      if (bags.empty())  // another vocabulary's words: one bag again from the anchored features
        bags.push_back(BagOfWords(*config_.vocabulary, image_features->descriptors));
    }
    if (config_.image_model) {
      if (auto gb = descriptors.find(kImageGlobalKind); gb != descriptors.end()) {
        auto d = DeserializeDescriptorVectors(gb->second);
        if (!d) return MakeError("submap '" + meta.id + "': " + kImageGlobalKind + ": " + d.error());
        for (auto& v : *d)
          if (v.model == config_.image_model->fingerprint && v.v.size() == config_.image_model->dim()) {
            if (!v.v.allFinite()) return MakeError("submap '" + meta.id + "': " + kImageGlobalKind + ": not finite");
            globals.push_back(std::move(v.v));
          }
      }
      if (globals.empty()) ++stale_image_global_;
    }
  }
  if (auto st = ring_index_.Add(meta.id, sc->ring_key); !st) return st;
  for (size_t k = 0; k < bags.size(); ++k)
    if (auto st = image_index_.Add(ImageBagId(meta.id, static_cast<int>(k)), bags[k]); !st) return st;
  for (size_t k = 0; k < globals.size(); ++k)
    if (auto st = image_global_index_.Add(ImageBagId(meta.id, static_cast<int>(k)), globals[k]); !st) return st;
  if (retriever.size() > 0)
    if (auto st = retriever_index_.Add(meta.id, retriever); !st) return st;
  if (retriever_scan.size() > 0)
    if (auto st = retriever_scan_index_.Add(meta.id, retriever_scan); !st) return st;
  submaps_.push_back({meta, std::move(sc).value(), std::move(lf).value(), std::move(retriever),
                      std::move(retriever_scan), std::move(image_features), static_cast<int>(bags.size()),
                      static_cast<int>(globals.size())});
  return Status::Ok();
}

std::vector<std::string> PlaceMap::descriptor_kinds() const {
  std::vector<std::string> kinds;
  if (!submaps_.empty()) kinds.push_back(kScanContextKind);
  if (retriever_complete()) kinds.push_back(kRetrieverKind);
  if (retriever_complete() && retriever_scan_index_.size() == submaps_.size()) kinds.push_back(kRetrieverScanKind);
  if (image_index_.size() > 0) kinds.push_back(kImageBowKind);
  if (image_global_index_.size() > 0) kinds.push_back(kImageGlobalKind);
  return kinds;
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
  std::shared_ptr<const GicpCloud> prepared;  // loaded outside the lock
  if (registration_loader_) {
    auto target = registration_loader_(submaps_[label].meta.id);
    if (!target) return MakeError(target.error());
    prepared = std::make_shared<const GicpCloud>(std::move(target).value());
  } else {
    if (!loader_) return MakeError("place map has no geometry loader");
    auto cloud = loader_(submaps_[label].meta.id);
    if (!cloud) return MakeError(cloud.error());
    prepared = std::make_shared<const GicpCloud>(PrepareGicpCloud(*cloud, config_.gicp));
  }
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
