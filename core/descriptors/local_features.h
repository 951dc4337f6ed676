#pragma once
// Local features for geometric verification: keypoints with descriptors, in
// the cloud's own frame. FPFH (PCL) today; the learned codec will provide
// its own keypoints + latent features through the same struct.
#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "geometry/point_cloud.h"
#include "registration/gicp.h"

namespace cairn {

struct LocalFeatures {
  std::vector<Eigen::Vector3f> keypoints;
  Eigen::MatrixXf features;  // one row per keypoint, L2-normalised
  size_t size() const { return keypoints.size(); }
};

struct FpfhConfig {
  float surface_voxel_m = 0.6f;  // the cloud is thinned to this before normals and FPFH
  float normal_radius_m = 1.2f;
  float feature_radius_m = 2.5f;  // smaller radii were faster but matched far worse
  float keypoint_voxel_m = 2.5f;  // one keypoint candidate per voxel of non-ground points
  float ground_cell_m = 4.0f;     // a point is ground when within ground_clearance_m of its cell's lowest point
  float ground_clearance_m = 0.4f;
  float max_radius_m = 40.f;  // horizontal: match what submaps keep
  int max_keypoints = 128;    // farthest-point subset when there are more
};

// The two recipes. A map's stored features and its queries' must come from
// the same one (PlaceConfig::local_features).
//  - "fpfh": PCL's normals and FPFH on a surface_voxel_m cloud (the recipe
//    before fpfh_sparse; maps ingested with it still verify).
//  - "fpfh_sparse": FPFH at the keypoints only, on a registration cloud
//    (PrepareGicpCloud) and its normals; surface_voxel_m and
//    normal_radius_m are not used (the cloud's voxel and neighbours are).
Result<LocalFeatures> ComputeFpfh(const PointCloud& cloud, const FpfhConfig& config = {});
Result<LocalFeatures> ComputeSparseFpfh(const GicpCloud& surface, const FpfhConfig& config = {});
// PrepareGicpCloud(cloud, gicp), then ComputeSparseFpfh on it, in one pass
// that searches fewer neighbourhoods: one radius search a point (a grid,
// RadiusGrid) gives its SPFH neighbours where the keypoints need them and
// its k nearest wherever the radius holds k. The same cloud and features,
// unless neighbour distances tie.
struct SurfaceFeatures {
  GicpCloud surface;
  LocalFeatures features;
};
Result<SurfaceFeatures> ComputeSurfaceAndSparseFpfh(const PointCloud& cloud, const GicpConfig& gicp,
                                                    const FpfhConfig& config = {});

// Blob: magic "LFX1", u16 count, u16 dim, count x 3 f32 keypoints, then
// count x dim u8 features (unit vectors of non-negative histograms, x 255).
std::string SerializeLocalFeatures(const LocalFeatures& f);
Result<LocalFeatures> DeserializeLocalFeatures(std::string_view blob);

}  // namespace cairn
