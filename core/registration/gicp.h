#pragma once
// Generalized ICP (Segal et al. 2009) on Eigen + a kd-tree, in the style of
// small_gicp: per-point covariances from k neighbours, regularised to planes;
// Gauss-Newton on SE(3). The target (a map submap) is prepared once and
// cached; the Hessian at the solution gives the pose covariance.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "geometry/kdtree.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn {

struct GicpConfig {
  float voxel_m = 0.8f;  // both clouds are thinned to this first
  int covariance_neighbors = 10;
  float max_correspondence_m = 2.0f;
  int max_iterations = 30;
  // Convergence: a step below both. Far below the accuracy a pose prior
  // needs; tighter bounds let nearest-neighbour switching on quantized
  // (Draco-decoded) clouds cycle around the optimum without "converging".
  double min_step_rad = 5e-4, min_step_m = 3e-3;
  float fitness_inlier_m = 0.5f;  // fitness counts source points within this of the target
  // Iterations use at most this many source points, evenly strided (0: all);
  // fitness and RMSE are still measured over all of them. A coarse stage
  // that only has to tell hypotheses apart needs few points.
  size_t max_source_points = 0;
  // false: the final fitness pass only asks whether a target point lies
  // within fitness_inlier_m of each source point (the same fitness, the
  // search stopping at the first such point) and rmse_m stays 0. For stages
  // that compare fitness alone (the pose prior's coarse starts).
  bool measure_rmse = true;
};

// A cloud ready for GICP: thinned points, their covariances and a kd-tree.
// The normals (the covariances' plane normals, turned towards the sensor at
// the origin; zero where a point has fewer than 3 neighbours) let local
// features reuse the neighbourhoods registration already computed.
struct GicpCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Matrix3f> covariances;
  std::vector<Eigen::Vector3f> normals;
  std::unique_ptr<KdTree3> tree;
};
GicpCloud PrepareGicpCloud(const PointCloud& cloud, const GicpConfig& config = {});
// PrepareGicpCloud's two steps, for a caller that searches neighbourhoods
// of its own on the same cloud (ComputeSurfaceAndSparseFpfh): the thinned
// points and their tree (normals zero, covariances identity), then point
// i's normal and covariance from its n nearest neighbours, nearest first.
GicpCloud ThinGicpCloud(const PointCloud& cloud, const GicpConfig& config);
void EstimateSurface(GicpCloud* cloud, size_t i, const uint32_t* neighbours, size_t n);
// The plane-regularised covariance of a point whose surface normal is n:
// spread 1 in the plane, kPlaneSpread along n; identity for n = 0 (fewer
// than 3 neighbours).
inline constexpr float kPlaneSpread = 1e-3f;
Eigen::Matrix3f PlaneCovariance(const Eigen::Vector3f& n);

struct GicpResult {
  Pose pose = Pose::Identity();                                               // source -> target
  Eigen::Matrix<double, 6, 6> hessian = Eigen::Matrix<double, 6, 6>::Zero();  // [rot, trans] order
  double residual_mean = 0;  // mean Mahalanobis squared residual over correspondences
  int correspondences = 0;
  double fitness = 0;  // fraction of source points within fitness_inlier_m of the target
  double rmse_m = 0;   // Euclidean RMSE over those points
  int iterations = 0;
  bool converged = false;
};

GicpResult AlignGicp(const GicpCloud& source, const GicpCloud& target, const Pose& initial,
                     const GicpConfig& config = {});

// Pose covariance (6x6, [x y z roll pitch yaw] order, metres and radians)
// from the GICP Hessian scaled by the residual. `scale` inflates it; see
// PosePriorConfig for how it is calibrated.
Eigen::Matrix<double, 6, 6> CovarianceFromGicp(const GicpResult& result, double scale = 1.0);

}  // namespace cairn
