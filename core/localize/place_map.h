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

#include "camera/camera.h"
#include "camera/image_descriptor.h"
#include "camera/vocabulary.h"
#include "descriptors/local_features.h"
#include "descriptors/scan_context.h"
#include "index/descriptor_index.h"
#include "index/inverted_index.h"
#include "learned/learned_model.h"
#include "map/query_cloud.h"
#include "map/types.h"
#include "registration/gicp.h"

namespace cairn {

// Descriptor kinds as stored in the map store.
inline constexpr const char* kScanContextKind = "scan_context";
inline constexpr const char* kFpfhKind = "fpfh";              // PCL's FPFH (the earlier recipe)
inline constexpr const char* kFpfhSparseKind = "fpfh_sparse";  // FPFH at keypoints on the registration cloud
// The learned path: the compressed keypoint cloud (a local-feature blob,
// codec/latent_codec.h) and the Retriever descriptor computed from it.
inline constexpr const char* kLatentKind = "latent";
inline constexpr const char* kRetrieverKind = "retriever";
// The Retriever descriptor of the submap's reference scan alone, where the
// ingest path has it (built from scans): queries are single scans, and a
// scan is described more like a scan than like a 20 m aggregate. A query's
// Retriever distance to a submap is the smaller of the two.
inline constexpr const char* kRetrieverScanKind = "retriever_scan";
// The rotation submap frame -> the leveled frame the latent cloud was
// encoded in, so that a client can place the decoded points (GetSubmaps).
inline constexpr const char* kLatentLevelingKind = "latent_leveling";
// The submap's registration target as prepared at ingest (registration/gicp_blob.h):
// a query's cache miss loads it instead of decoding and preparing the geometry.
inline constexpr const char* kRegistrationKind = "registration";

// Camera keyframes of a submap: ORB features anchored in 3D by the submap's
// own points (a local-feature blob, camera/camera.h), and the TF-IDF bag of
// words of each keyframe (one DescriptorVector per keyframe, concatenated;
// their model is the vocabulary's fingerprint). A front and a rear camera
// are two bags: a query sees one view, and a merged bag would be neither.
inline constexpr const char* kImageFeaturesKind = "orb_anchored";
inline constexpr const char* kImageBowKind = "image_bow";
// The learned global descriptor of each keyframe (camera/image_descriptor.h):
// one DescriptorVector per keyframe, concatenated, their model the weights'
// fingerprint. Keyframe images are not stored, so a map described by other
// weights has none until its sessions are ingested again.
inline constexpr const char* kImageGlobalKind = "image_global";

// Which global descriptor retrieves candidates. kImage: the query's camera
// images against the submaps' keyframes (bag of words, then PnP).
enum class DescriptorKind { kScanContext, kRetriever, kFusion, kImage };
const char* ToString(DescriptorKind k);
Result<DescriptorKind> ParseDescriptorKind(const std::string& name);

struct PlaceConfig {
  // Scan Context over the submap crop radius, so queries and submaps cover
  // the same disc (ScanContextConfig's own default is the reference 80 m),
  // capped to a common elevation cone across sensors.
  ScanContextConfig scan_context = DefaultScanContext();
  static ScanContextConfig DefaultScanContext() {
    ScanContextConfig c;
    c.max_radius_m = 40.f;
    c.max_elevation_deg = 2.f;  // the HDL-64E's top beam: the common cone of 64-beam sensors
    c.ring_key_harmonics = 6;
    return c;
  }
  FpfhConfig fpfh;
  // Which local features verification uses: kFpfhSparseKind (default; 9 ms
  // per query scan against PCL's 97, bench_localize) or kFpfhKind. Submaps
  // stored with the other recipe get theirs computed from their geometry
  // when added.
  std::string local_features = kFpfhSparseKind;
  float sparse_surface_voxel_m = 0.8f;  // fpfh_sparse's cloud; equal to gicp.voxel_m, queries reuse theirs
  HnswConfig hnsw;
  GicpConfig gicp;
  size_t geometry_cache_submaps = 256;  // prepared GICP targets kept in memory
  // Queries are thinned to the submaps' voxel size first: descriptors then
  // see the same density on both sides, and every later stage is cheaper.
  float query_voxel_m = 0.2f;
  // Isolated returns (rain, dust) are dropped before Scan Context, in
  // submaps and queries alike: a point whose cell holds fewer than
  // isolated_min_points points is removed.
  float isolated_cell_m = 0.5f;
  int isolated_min_points = 2;
  // The registration source is cropped to the submaps' crop radius, so
  // fitness measures overlap with what a submap can contain.
  float query_radius_m = 40.f;
  // The learned path (training/, models/): when set, ingest stores each
  // submap's latent cloud and Retriever descriptor, and queries may use them.
  std::shared_ptr<const LearnedModel> learned;
  // How finely query scans are described (0: the model's). 16 yaws, two per
  // anchor sector of the committed model, matched its 24 on the validation
  // towns at two thirds of the cost; 8 lost up to 7 points under yaw180
  // (docs/RESULTS.md, "Retriever query yaws").
  RetrieverQueryConfig retriever_query{16, 0};
  // The camera path: with a vocabulary, submaps with keyframes are
  // retrievable by images. Features are anchored at ingest with or without one.
  std::shared_ptr<const Vocabulary> vocabulary;
  // With a learned image descriptor, keyframes are retrieved by it
  // (CameraLocalizerConfig::retrieval).
  std::shared_ptr<const ImageDescriptorModel> image_model;
  ImageFeatureConfig image_features;
  LiftConfig lift;
};

// A cloud as place descriptors see it: isolated returns removed, leveled to
// gravity, cropped to query_radius_m. Submaps at ingest and queries alike.
PointCloud LeveledPlaceCloud(const PointCloud& cloud, const PlaceConfig& config);
// The rotation LeveledPlaceCloud applies (cloud frame -> leveled frame).
Eigen::Matrix3f PlaceLeveling(const PointCloud& cloud, const PlaceConfig& config);
// The query preprocessing of a place config (what a client must replicate to
// encode its own scans; a submap's reference scan is prepared so too).
QueryCloudConfig QueryCloud(const PlaceConfig& config);

// The configured recipe's local features (PlaceConfig::local_features) of
// a cloud: a submap, or a query scan already thinned. `prepared`, when
// given, is the cloud's registration cloud (fpfh_sparse reuses it when its
// voxel matches).
Result<LocalFeatures> ComputeLocalFeatures(const PointCloud& cloud, const PlaceConfig& config,
                                           const GicpCloud* prepared = nullptr);
// Whether the local features are computed on the registration cloud
// (fpfh_sparse with its surface voxel equal to the registration voxel).
bool FeaturesOnRegistrationCloud(const PlaceConfig& config);
// A cloud's registration cloud (PrepareGicpCloud with config.gicp) and its
// local features computed on it, in one pass where FeaturesOnRegistrationCloud
// (ComputeSurfaceAndSparseFpfh); the same as the two calls.
Result<SurfaceFeatures> ComputeRegistrationCloudAndFeatures(const PointCloud& cloud, const PlaceConfig& config);

// Descriptor and local-feature blobs of one submap cloud (in its own frame),
// computed at ingest and stored with the submap. travel_yaw_rad is the
// direction of travel in that frame (BuiltSubmap::travel_yaw_rad): the
// Retriever describes the submap turned so that travel points along x, as
// in its training data (LatentCloud::travel_yaw_rad); Scan Context and the
// local features stay in the submap's frame, where registration needs them.
struct SubmapDescriptors {
  std::map<std::string, std::string> descriptors;
  std::map<std::string, std::string> local_features;
};
// A submap's latent cloud made elsewhere (Submap.learned_features on
// ingest: a vehicle's own encoding, or a submap copied from another server)
// with its leveling: submap frame -> the leveled frame of the codes.
struct GivenLatent {
  LatentCloud latent;
  Eigen::Matrix3f leveling = Eigen::Matrix3f::Identity();
};
// How closely a given latent must match the cloud it is stored with: its
// leveling to the cloud's own, and its cells to the cloud's occupied cells
// (both ways; Draco's quantization moves a few points across cell borders).
struct GivenLatentCheck {
  double max_leveling_deg = 1.0;
  double min_cell_overlap = 0.9;
};

// Which input ComputeSubmapDescriptors refused, so a caller can name the
// field the sender must fix.
enum class SubmapInput { kGeometry, kGivenLatent };
struct DescriptorError {
  std::string message;
  SubmapInput input = SubmapInput::kGeometry;
  DescriptorError(Error e) : message(std::move(e.message)) {}  // NOLINT: any other error is about the geometry
  DescriptorError(std::string m, SubmapInput in) : message(std::move(m)), input(in) {}
};

// reference_scan (optional, BuiltSubmap::reference_scan): adds its Retriever
// descriptor (kRetrieverScanKind) when a learned model is configured.
// given (optional, used only with a learned model): stored instead of
// encoding the cloud here, once checked against the model and the cloud
// (GivenLatentCheck); an error says which check failed. The descriptor is
// computed from it, as from a latent made here.
Result<SubmapDescriptors, DescriptorError> ComputeSubmapDescriptors(
    const PointCloud& cloud, const PlaceConfig& config = {}, double travel_yaw_rad = 0.0,
    const PointCloud* reference_scan = nullptr, const GivenLatent* given = nullptr, const GivenLatentCheck& check = {});

struct MapSubmap {
  Submap meta;
  ScanContext scan_context;
  LocalFeatures features;
  Eigen::VectorXf retriever;       // empty when the submap has no learned representation
  Eigen::VectorXf retriever_scan;  // of its reference scan; empty when not stored
  std::shared_ptr<const AnchoredFeatures> image_features;  // null: no keyframes
  int image_bags = 0;  // keyframe bags in image_index(), ids "<submap id>#<k>"
  int image_globals = 0;  // keyframe descriptors in image_global_index(), ids as the bags'
};

// Blob of a learned global descriptor: magic "GDV1", u32 dim, u32 model
// fingerprint (LearnedModel::fingerprint), dim x f32.
struct DescriptorVector {
  Eigen::VectorXf v;
  uint32_t model = 0;
};
std::string SerializeDescriptorVector(const DescriptorVector& d);
Result<DescriptorVector> DeserializeDescriptorVector(std::string_view blob);
// The image_bow blob as maps before sparse bags stored it: one or more
// dense descriptor vectors back to back (the bags of today are
// SerializeSparseVectors with the vocabulary's fingerprint).
Result<std::vector<DescriptorVector>> DeserializeDescriptorVectors(std::string_view blob);
// The image_index() id of a submap's k-th keyframe bag, and back.
std::string ImageBagId(const std::string& submap_id, int k);
std::string SubmapOfImageBag(const std::string& bag_id);

// A direction of travel as a latent cloud records it: float, in [-pi, pi].
float TravelYaw(double travel_yaw_rad);
// The stored Retriever descriptor blob (kRetrieverKind, kRetrieverScanKind)
// of a latent cloud, described in its travel frame, with the weights' fingerprint.
std::string RetrieverDescriptorBlob(const LearnedModel& model, const LatentCloud& latent);

// Blob of a leveling rotation: magic "LEV1", 9 x f32 row-major.
std::string SerializeLeveling(const Eigen::Matrix3f& r);
Result<Eigen::Matrix3f> DeserializeLeveling(std::string_view blob);

// Returns the decoded geometry of a submap (in its frame), e.g. from the store.
using GeometryLoader = std::function<Result<PointCloud>(const std::string& submap_id)>;
// Returns a submap's registration target prepared with the map's
// PlaceConfig::gicp (e.g. its stored kRegistrationKind blob). Unset: the
// place map prepares it from the GeometryLoader's cloud.
using RegistrationLoader = std::function<Result<GicpCloud>(const std::string& submap_id)>;

class PlaceMap {
 public:
  explicit PlaceMap(const PlaceConfig& config = {}, GeometryLoader loader = {}, RegistrationLoader registration = {});

  // Adds a submap from its stored blobs; scan_context and local features
  // must be present: those of the configured recipe, or the other recipe's,
  // which are then replaced by the configured one's computed from the
  // submap's geometry through the loader (counted in recomputed_features();
  // not written back: every load of such a map pays it again). The
  // Retriever descriptor is taken from its blob, or computed from the
  // stored latent cloud (without decoding it) when only that is there and a
  // learned model is configured. A submap ingested with other weights
  // (fingerprint) gets no Retriever entry (counted in stale_learned()).
  Status Add(const Submap& meta, const std::map<std::string, std::string>& descriptors,
             const std::map<std::string, std::string>& local_features);

  size_t size() const { return submaps_.size(); }
  const MapSubmap& submap(uint32_t label) const { return submaps_[label]; }
  const DescriptorIndex& ring_index() const { return ring_index_; }
  // Retriever descriptors by submap id (labels differ from ring_index's: map ids with label()).
  const DescriptorIndex& retriever_index() const { return retriever_index_; }
  // Retriever descriptors of the submaps' reference scans, where stored.
  const DescriptorIndex& retriever_scan_index() const { return retriever_scan_index_; }
  int64_t label(const std::string& submap_id) const { return ring_index_.label(submap_id); }
  // Bags of words of the submaps' keyframes (ids ImageBagId; SubmapOfImageBag, then label()).
  const InvertedIndex& image_index() const { return image_index_; }
  // Learned global descriptors of the keyframes (ids ImageBagId), with an
  // image model; exact search only (HnswConfig::graph false).
  const DescriptorIndex& image_global_index() const { return image_global_index_; }
  // Descriptor kinds every submap of this map has ("scan_context", and "retriever" when all have it),
  // "image_bow" when any submap has camera keyframes, "image_global" when any has learned ones.
  std::vector<std::string> descriptor_kinds() const;
  // Whether every submap (at least one) has a Retriever descriptor of the configured weights.
  bool retriever_complete() const { return !submaps_.empty() && retriever_index_.size() == submaps_.size(); }
  size_t stale_learned() const { return stale_learned_; }
  // Submaps with keyframes whose learned image descriptors are missing or of other weights.
  size_t stale_image_global() const { return stale_image_global_; }
  size_t recomputed_features() const { return recomputed_features_; }
  const PlaceConfig& config() const { return config_; }
  // Labels of submaps whose origin lies within radius_m of (x, y).
  std::vector<uint32_t> Near(double x, double y, double radius_m) const;

  // Prepared registration target of a submap; decoded and cached on first use.
  Result<std::shared_ptr<const GicpCloud>> Geometry(uint32_t label) const;

 private:
  PlaceConfig config_;
  GeometryLoader loader_;
  RegistrationLoader registration_loader_;
  std::vector<MapSubmap> submaps_;  // by label (same labels as ring_index_)
  DescriptorIndex ring_index_;
  DescriptorIndex retriever_index_;
  DescriptorIndex retriever_scan_index_;
  InvertedIndex image_index_;
  DescriptorIndex image_global_index_;
  size_t stale_learned_ = 0;
  size_t stale_image_global_ = 0;
  size_t recomputed_features_ = 0;

  mutable std::mutex cache_mu_;
  mutable std::list<uint32_t> lru_;
  mutable std::unordered_map<uint32_t, std::pair<std::shared_ptr<const GicpCloud>, std::list<uint32_t>::iterator>>
      cache_;
};

}  // namespace cairn
