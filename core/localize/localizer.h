#pragma once
// One place query end to end: descriptor -> ANN retrieval -> verification
// and reranking (with a trigger) -> 6-DoF pose prior with covariance. The
// server and cairn-eval both call this, so evaluation measures what is served.
#include <optional>
#include <string>
#include <vector>

#include "localize/place_map.h"
#include "map/platform.h"
#include "map/query_cloud.h"
#include "rerank/spectral.h"

namespace cairn {

enum class RerankMode { kNever, kTrigger, kAlways };
const char* ToString(RerankMode m);

struct PosePriorConfig {
  int min_inliers = 6;        // below this, start registration from the Scan Context yaw
  double min_fitness = 0.45;  // fraction of query points within fitness_inlier_m after GICP
  double max_position_sigma_m = 1.0;
  // Hessian covariances ignore correlated errors between neighbouring
  // points and come out overconfident; this inflation was calibrated on the
  // simulator so that normalized errors match (see cairn-eval's NEES).
  double covariance_scale = 1.0;
  Eigen::Matrix<double, 6, 1> covariance_floor =
      (Eigen::Matrix<double, 6, 1>() << 0.005 * 0.005, 0.005 * 0.005, 0.005 * 0.005, 1e-7, 1e-7, 1e-7).finished();

  // Registration in two stages: every start (the inliers' Umeyama, the Scan
  // Context yaw and its turns) is run coarsely on a subsample, which is
  // enough to tell hypotheses apart; the best is refined on all points.
  bool coarse_to_fine = true;
  size_t coarse_source_points = 500;
  int coarse_iterations = 6;
  int fine_iterations = 30;
  // Starts at the Scan Context yaw turned by 360/yaw_hypotheses degree steps
  // (1: the Scan Context yaw only; with or without coarse_to_fine). Symmetric streets and corridors fit a
  // turned pose about as well: such a prior is ambiguous.
  int yaw_hypotheses = 4;
  // Another start or another place that reaches the best fitness within
  // this margin, at a pose more than distinct_m or distinct_deg away, makes
  // the prior ambiguous.
  double ambiguity_margin = 0.05;
  double distinct_m = 1.0, distinct_deg = 5.0;
  // The best coarse pose is also probed this far both ways along its least
  // constrained horizontal direction (the Hessian's): a street or an alley
  // that slides lets registration stop metres short, at a fit the true pose
  // barely beats. A probe that fits about as well is another hypothesis
  // (ambiguous); one that fits better replaces the best. 0: no probes
  // (with coarse_to_fine only).
  double probe_shift_m = 3.0;
  bool check_other_place = true;  // also register the best candidate of another place
  // The Hessian's weakest direction against its strongest (rotations scaled
  // by constraint_length_m): below this the geometry leaves the pose free
  // along a direction (a tunnel, a flat field).
  double min_constraint_ratio = 2e-3;
  double constraint_length_m = 10.0;
  bool check_prior_offset = true;  // the platform's max_prior_offset_m from the submap origin
};
// The pose prior as it was before the checks above: one GICP level, the
// Umeyama and Scan Context starts, fitness and sigma tests only (bench_localize's baseline).
PosePriorConfig PreviousPosePrior();

// The trigger scores the top-k cheaply and reranks only when another place
// is more consistent than the top-1's (LPR-Mate's test), and only where
// verification can tell places apart: across sensors and on thinned scans
// FPFH scores come out flat, right and wrong places alike, and there the
// descriptor order stands. (The query's keypoint count says nothing here:
// a 16-beam or an 80%-thinned scan still fills the 128 keypoints.) Chosen on the validation suite
// (scripts/eval-suite.sh --validation), never on a benchmark.
struct TriggerConfig {
  int correspondences = 64;  // the cheap pass scores the top-k with this many correspondences
  // Another place must beat the top-1's place by this much rerank score, in
  // the cheap pass and again at full strength, to take its rank.
  float margin = 0.02f;
  // ...and its best spectral score must be this many times the median of
  // the top-k: the features single it out. Across sensors FPFH scores are
  // flat (every candidate about alike) and a winner by a hair is noise.
  float min_separation = 1.75f;
};

struct LocalizerConfig {
  size_t shortlist = 200;  // ring-key neighbours re-ranked by the full Scan Context distance (~12 us each)
  size_t top_k = 25;
  RerankMode rerank = RerankMode::kTrigger;
  TriggerConfig trigger;
  // Verification decides between places, not between overlapping submaps of
  // one place (lengths are shift-invariant, so neighbours 5 m apart score
  // alike). Candidates whose origins lie within this radius of a better
  // ranked one form a place; places are reranked by their best score and the
  // descriptor order is kept inside each place.
  double place_radius_m = 12.0;
  // Rerank score = spectral score - weight x Scan Context distance: the
  // geometric check breaks near-ties of the descriptor instead of
  // overruling it (FPFH consistency alone is weaker than Scan Context
  // across sensors; see the README's evaluation).
  float descriptor_weight = 0.1f;
  // Global descriptor for retrieval (a query may ask for another).
  DescriptorKind descriptor = DescriptorKind::kScanContext;
  size_t retriever_shortlist = 50;  // Retriever neighbours taken from its index (and into the fusion)
  // Fusion ranks the union of both shortlists by
  // Scan Context distance + fusion_weight x Retriever distance (L2 of unit vectors).
  // Chosen on the validation town training/train.py simulates and never trains
  // on (scripts/tune_fusion.sh, clean, yaw180 and down80): with the whitened
  // Retriever 2 beat 0, 0.25, 0.5, 1 and 4 there (0.25 before the whitening).
  float fusion_weight = 2.0f;
  SpectralConfig spectral;
  PosePriorConfig pose;
  bool compute_pose = true;
};

struct QueryOptions {
  PlatformProfile platform;                        // what carries the sensor
  std::optional<Eigen::Vector2d> approx_position;  // map frame, e.g. from GNSS
  double approx_radius_m = 50.0;
  size_t top_k = 0;                          // 0: the configured top_k
  std::optional<DescriptorKind> descriptor;  // unset: the configured one
};

// A query the vehicle encoded itself (client-side encoding): the latent
// cloud of its leveled scan and the leveling rotation it used.
struct LatentQuery {
  LatentCloud latent;
  Eigen::Matrix3d leveling = Eigen::Matrix3d::Identity();  // sensor -> leveled frame of the latent
};

struct PlaceQuery {
  PointCloud scan;                    // sensor frame
  std::optional<LatentQuery> latent;  // instead of scan: decoded for geometry, searched as is
  QueryOptions options;
};

struct Candidate {
  uint32_t label = 0;
  std::string submap_id, session_id;
  float descriptor_distance =
      1.f;  // of the retrieval descriptor kind (Scan Context, Retriever or fused), lower is better
  float verification_score = 0.f;  // spectral score, higher is better (0 when not verified)
  int rank = 0;                    // final rank, 0 = best
  double yaw_rad = 0.0;            // Scan Context yaw of the query in the submap frame
  float scan_context_distance = 1.f;
  float retriever_distance = -1.f;  // -1 when not computed
};

struct PosePrior {
  bool valid = false;                                                                // a pose was computed at all
  Pose pose = Pose::Identity();                                                      // query sensor in the map frame
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();  // x y z roll pitch yaw
  double fitness = 0;
  double rmse_m = 0;
  int inliers = 0;  // spectral inlier correspondences used for the initial guess
  bool reliable = false;
  std::string reason;     // why not reliable
  std::string submap_id;  // the submap it was registered against
};

struct StageTimes {
  double descriptor_ms = 0, retrieval_ms = 0, verification_ms = 0, pose_ms = 0;
  double geometry_ms = 0;  // part of pose_ms: candidates' geometry decoded and prepared (cache misses)
  double total_ms() const { return descriptor_ms + retrieval_ms + verification_ms + pose_ms; }
};

// Where ComputeQueryFeatures spends its time (bench_localize's stage table).
struct QueryFeatureTimes {
  double prepare_ms = 0, scan_context_ms = 0, retriever_ms = 0, local_features_ms = 0, registration_source_ms = 0;
};

struct LocalizationResult {
  std::vector<Candidate> candidates;  // by final rank
  bool trigger_fired = false;
  bool reranked = false;
  PosePrior prior;
  StageTimes times;
  QueryFeatureTimes feature_times;  // the parts of times.descriptor_ms (Localize only)
};

// Query features computed once per scan; exposed so evaluation can perturb
// and benchmarks can time stages.
struct QueryFeatures {
  QueryFeatureTimes times;
  Eigen::Matrix3d leveling = Eigen::Matrix3d::Identity();  // sensor -> gravity-aligned, for Scan Context
  ScanContext scan_context;                                // of the leveled cloud
  // Retriever descriptors, one per yaw hypothesis of the model (empty unless asked for).
  std::vector<Eigen::VectorXf> retriever;
  LocalFeatures features;
  GicpCloud gicp;
  std::string profile_violation;  // why the scan breaks its platform's assumptions (empty: it does not)
};
// Local features (FPFH, the costly part) are only needed for verification.
// The Retriever descriptor (encoder + descriptor) is computed when
// with_retriever is set and a learned model is configured.
Result<QueryFeatures> ComputeQueryFeatures(const PointCloud& scan, const PlaceConfig& config,
                                           bool with_local_features = true, bool with_retriever = false,
                                           const PlatformProfile& platform = {});
// The sensor-frame cloud a latent query stands for: its decoded cells,
// rotated back from the leveled frame.
PointCloud DecodeLatentQuery(const LearnedModel& model, const LatentQuery& q);

Result<LocalizationResult> Localize(const PlaceMap& map, const PlaceQuery& query, const LocalizerConfig& config = {});

// The trigger's decision over verified candidates in descriptor order,
// grouped into places (place[i]: candidate i's place; the top-1's is 0):
// the place that takes the top rank, or 0 when the top-1's keeps it.
// Places score their best member's verification_score - descriptor_weight
// x descriptor_distance.
int TriggerChallenger(const std::vector<Candidate>& candidates, const std::vector<int>& place,
                      const TriggerConfig& trigger, float descriptor_weight);
// The trigger a query gets: the configured one with its platform's settings.
TriggerConfig PlatformTrigger(const TriggerConfig& trigger, const PlatformProfile& platform);

// The pose prior of a ranked candidate list against its top-1: registration
// from every start, then the checks that make it unreliable (the platform,
// convergence, fitness, uncertainty, degeneracy, ambiguity between starts
// and with the best other place, distance from the submap). `verification`:
// the top-1's (its inliers seed a start; empty: Scan Context yaws only).
// geometry_ms (optional) accumulates the time spent loading geometry.
PosePrior EstimatePosePrior(const PlaceMap& map, const QueryFeatures& features, const std::vector<Candidate>& candidates,
                            const Verification& verification, const QueryOptions& options,
                            const LocalizerConfig& config = {}, double* geometry_ms = nullptr);
// The same from precomputed query features (times.descriptor_ms stays 0).
Result<LocalizationResult> LocalizeFeatures(const PlaceMap& map, const QueryFeatures& features,
                                            const QueryOptions& options, const LocalizerConfig& config = {});

}  // namespace cairn
