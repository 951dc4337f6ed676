#pragma once
// Place queries from camera images against the map's keyframes, hloc's
// hierarchy on the LiDAR map: a TF-IDF bag of words retrieves candidate
// submaps, ORB matches against each candidate's features anchored by its
// own LiDAR points give a PnP pose, candidates are reranked by inliers, and
// the best pose becomes the prior with its reprojection covariance. The
// same honesty rules as LiDAR priors: few inliers, a weak geometry, another
// place that fits about as well, a pose far from the submap: unreliable.
#include <string>
#include <vector>

#include "camera/camera.h"
#include "camera/camera_pose.h"
#include "localize/localizer.h"
#include "localize/place_map.h"
#include "rerank/spectral.h"

namespace cairn {

// One encoded image with its calibration, as a vehicle or a mapping
// session sends it.
struct CameraFrame {
  std::string image;           // JPEG or PNG bytes
  std::string depth_png16_mm;  // optional, aligned with the image
  PinholeCamera camera;        // camera_in_sensor: in the query's sensor frame, or a submap's frame
};

// Map side: the keyframes' features lifted by the submap's cloud (in the
// submap frame) into one kImageFeaturesKind blob, and with a vocabulary the
// kImageBowKind descriptor of all their features. Errors name the image.
Result<SubmapDescriptors> ComputeImageDescriptors(const PointCloud& cloud, const std::vector<CameraFrame>& frames,
                                                  const PlaceConfig& config);

// How keyframes are retrieved: the bag of words, the learned global
// descriptor (with an image model), or both, their submap rankings fused by
// reciprocal rank (1 / (fusion_k + rank) summed). Without learned
// descriptors on both sides, the bag of words; kGlobal on a map where some
// keyframes lack them (PlaceMap::stale_image_global), fused.
enum class ImageRetrieval { kBow, kGlobal, kFused };
const char* ToString(ImageRetrieval r);
Result<ImageRetrieval> ParseImageRetrieval(const std::string& name);

struct CameraLocalizerConfig {
  // The learned descriptor alone: on the camera validation town it ranked
  // the right place first for 0.967 of the queries, fused with the bag of
  // words 0.922 (k 10; 0.894 at 60), the bag alone 0.767 (docs/RESULTS.md).
  ImageRetrieval retrieval = ImageRetrieval::kGlobal;
  double fusion_k = 10.0;
  size_t shortlist = 30;  // retrieved neighbours considered
  size_t verify = 8;      // of those, registered by PnP
  // Only a candidate with this many PnP inliers moves ahead of the bag of
  // words' order: a handful of inliers is what a wrong place also reaches,
  // and reranking on it loses more right answers than it gains.
  int rerank_min_inliers = 15;
  CameraPoseConfig pose;
  CameraReliabilityConfig reliability;
  // A candidate of another place (origins farther apart than place_radius_m,
  // poses more than distinct_m apart) with this share of the best inliers
  // makes the prior ambiguous.
  double ambiguity_ratio = 0.7;
  double place_radius_m = 12.0, distinct_m = 2.0;
  // Another keyframe of the same place (origins within place_radius_m) that
  // anchors a pose with this many inliers must agree with the prior's to
  // within consistent_m and consistent_deg, else one of the two is wrong
  // ("inconsistent_keyframes"). Chosen on the camera validation town: 60 and
  // 1 m flagged one right prior whose covariance claimed too much (NEES 39);
  // 30 and 0.5 m flagged six good ones (docs/RESULTS.md).
  int consistency_min_inliers = 60;
  double consistent_m = 1.0, consistent_deg = 2.0;
  // Queries with depth (depth_png16_mm): the matches are also verified in
  // 3D, query keypoints lifted by the depth against the anchored features,
  // by spectral verification (lengths kept to within this threshold).
  SpectralConfig depth_verification = [] {
    SpectralConfig c;
    c.length_threshold_m = 0.25f;
    return c;
  }();
  // A reliable prior from a query with depth needs this many matches that
  // also keep their lengths in 3D.
  int min_depth_inliers = 20;
};

struct ImageQueryFeatures {
  std::vector<ImageFeatures> images;
  std::vector<PinholeCamera> cameras;
  std::vector<AnchoredFeatures> lifted;  // per image: keypoints lifted by its depth image (empty without one)
  std::vector<bool> lifted_from_depth;    // per image: whether it came with a depth image
  SparseVector bow;  // of all the query's images
  std::vector<Eigen::VectorXf> global;  // per image, with an image model
  double ms = 0;
};
Result<ImageQueryFeatures> ComputeImageQueryFeatures(const std::vector<CameraFrame>& frames, const PlaceConfig& config);

// Needs a map with image descriptors (map.image_index() not empty).
Result<LocalizationResult> LocalizeImages(const PlaceMap& map, const ImageQueryFeatures& query,
                                          const QueryOptions& options, const CameraLocalizerConfig& config = {});

// A query with a cloud and images: the camera checks the LiDAR answer. A
// reliable camera prior that disagrees (beyond distinct_m or distinct_deg)
// with a reliable LiDAR prior makes it unreliable ("camera_disagrees"); one
// where the LiDAR prior is unreliable replaces it, its submap moved to
// rank 0. An unreliable camera prior changes nothing, so the camera never
// makes a LiDAR answer worse than it was, only more honest.
void FuseCamera(LocalizationResult& lidar, const LocalizationResult& camera, double distinct_m = 2.0,
                double distinct_deg = 5.0);

}  // namespace cairn
