#pragma once
// The pose of a query image against one candidate's anchored features:
// ORB matches (mutual nearest, ties dropped), PnP with USAC/MAGSAC, then
// Levenberg-Marquardt on the inliers, and the pose covariance from the
// reprojection Jacobian and the inliers' residual.
#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "camera/camera.h"

namespace cairn {

struct FeatureMatchConfig {
  // Best / second-best Hamming distance. 1 drops only ties: in a street of
  // repeated facades a right match's runner-up is as near as a wrong one's,
  // so a stricter test dropped most right matches (a right place within
  // 10 m met PnP with a median 8 inliers at 0.85, 15 without; chosen on
  // the camera validation towns, see docs/RESULTS.md).
  float ratio = 1.0f;
  int max_hamming = 70;  // of 256 bits
  bool mutual = true;    // the map feature's nearest query feature is this one too
};
// (query index, map index) pairs.
std::vector<std::pair<int, int>> MatchFeatures(const std::vector<OrbDescriptor>& query,
                                               const std::vector<OrbDescriptor>& map,
                                               const FeatureMatchConfig& config = {});

struct CameraPoseConfig {
  FeatureMatchConfig match;
  int min_matches = 12;             // fewer: no pose is tried
  double reprojection_px = 6.0;     // inlier threshold, at the image's own resolution
  double confidence = 0.9999;
  int max_iterations = 2000;
  double min_pixel_sigma = 0.5;     // keypoints are not located better than this
  // The reprojection covariance assumes independent keypoint errors (and
  // exact anchors); this inflation calibrates it against ground truth. 6 put
  // 93% of the reliable right priors within the chi2(6) 95% bound on the
  // camera validation town of scripts/eval-camera.sh --validation (which no
  // benchmark uses; 4: 87%, docs/RESULTS.md).
  double covariance_scale = 6.0;
};

struct CameraPose {
  bool found = false;
  Pose sensor_in_frame = Pose::Identity();  // the query's sensor in the anchor (submap) frame
  int matches = 0, inliers = 0;
  double rmse_px = 0;
  // Of sensor_in_frame, [x y z roll pitch yaw] in the anchor frame
  // (rotation as a perturbation on the left), metres and radians.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity();
  std::vector<std::pair<int, int>> inlier_matches;  // (query, map) indices
  std::string failure;  // why no pose was found
};

// camera.camera_in_sensor places the query camera in the query's sensor
// frame (identity for a camera-only vehicle: the sensor is the camera).
CameraPose EstimateCameraPose(const ImageFeatures& query, const AnchoredFeatures& map, const PinholeCamera& camera,
                              const CameraPoseConfig& config = {});
// The same from matches already made (MatchFeatures of query and map).
CameraPose EstimateCameraPose(const ImageFeatures& query, const AnchoredFeatures& map, const PinholeCamera& camera,
                              const std::vector<std::pair<int, int>>& matches, const CameraPoseConfig& config = {});

// When a found pose is still not to be trusted. Thresholds are the
// inliers a pose needs and how much its covariance may claim.
struct CameraReliabilityConfig {
  // Matched without a ratio test, two wrong priors on the seed-77 town had
  // 48 and 55 inliers (a look-alike facade 70 m away, a pose 3.5 m off);
  // 60 flagged neither reliable.
  int min_inliers = 60;
  double min_inlier_ratio = 0.25;  // of the matches
  double max_position_sigma_m = 0.5;
  double max_rotation_sigma_deg = 2.0;
};
// Empty when reliable, else the reason ("few_matches", "pnp_failed",
// "few_inliers", "low_inlier_ratio", "uncertain_position", ...).
std::string CameraPoseUnreliableReason(const CameraPose& pose, const CameraReliabilityConfig& config = {});

// Covariance of the sensor pose (left perturbation in the points' frame)
// from reprojection residuals of `points` (that frame) seen at `pixels`.
Eigen::Matrix<double, 6, 6> ReprojectionCovariance(const std::vector<Eigen::Vector3d>& points,
                                                   const std::vector<Eigen::Vector2d>& pixels,
                                                   const PinholeCamera& camera, const Pose& sensor_in_frame,
                                                   double min_pixel_sigma, double* rmse_px = nullptr);

}  // namespace cairn
