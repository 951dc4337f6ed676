#include "geometry/ground.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

namespace cairn {

GroundEstimate EstimateGround(const PointCloud& cloud, const LevelingConfig& c) {
  GroundEstimate g;
  std::unordered_map<uint64_t, Eigen::Vector3f> lowest;
  const float r2 = c.radius_m * c.radius_m;
  for (const auto& p : cloud.xyz) {
    if (p.head<2>().squaredNorm() > r2) continue;
    const auto ix = static_cast<int64_t>(std::floor(p.x() / c.cell_m)) + (1 << 20);
    const auto iy = static_cast<int64_t>(std::floor(p.y() / c.cell_m)) + (1 << 20);
    auto [it, fresh] = lowest.try_emplace((static_cast<uint64_t>(ix) << 32) | static_cast<uint64_t>(iy), p);
    if (!fresh && p.z() < it->second.z()) it->second = p;
  }
  std::vector<Eigen::Vector3d> pts;
  for (const auto& [k, p] : lowest) pts.push_back(p.cast<double>());
  if (pts.size() < 20) {
    g.why_not = "only " + std::to_string(pts.size()) + " ground cells within " + std::to_string(int(c.radius_m)) + " m";
    return g;
  }
  // Iterative plane fit: start from all lowest points, keep those near the
  // plane. Cell minima on walls or cars sit above the ground and drop out.
  std::vector<char> keep(pts.size(), 1);
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int it = 0; it < c.iterations; ++it) {
    centroid.setZero();
    size_t n = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (keep[i]) centroid += pts[i], ++n;
    if (n < 10) {
      g.why_not = "no ground plane: the lowest points do not lie on one plane";
      return g;
    }
    centroid /= static_cast<double>(n);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < pts.size(); ++i)
      if (keep[i]) cov += (pts[i] - centroid) * (pts[i] - centroid).transpose();
    normal = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
    if (normal.z() < 0) normal = -normal;
    const double thr = it == 0 ? 4.0 * c.inlier_m : c.inlier_m;  // loose first pass
    for (size_t i = 0; i < pts.size(); ++i) keep[i] = std::abs((pts[i] - centroid).dot(normal)) <= thr;
  }
  g.tilt_deg = std::acos(std::clamp(normal.z(), -1.0, 1.0)) * 180 / M_PI;
  g.height_m = -centroid.dot(normal);
  if (g.tilt_deg > c.max_tilt_deg) {
    g.why_not = "ground tilted " + std::to_string(int(g.tilt_deg)) + " degrees, more than " +
                std::to_string(int(c.max_tilt_deg)) + " allowed";
    return g;
  }
  g.found = true;
  g.leveling = Eigen::Quaterniond::FromTwoVectors(normal, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return g;
}

Eigen::Matrix3d EstimateLeveling(const PointCloud& cloud, const LevelingConfig& c) {
  const GroundEstimate g = EstimateGround(cloud, c);
  return g.found ? g.leveling : Eigen::Matrix3d::Identity();
}

}  // namespace cairn
