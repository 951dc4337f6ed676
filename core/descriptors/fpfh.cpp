// The only translation unit that includes PCL's feature headers.
#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include "descriptors/local_features.h"
#include "geometry/voxel.h"

namespace cairn {
namespace {

struct CellKey {
  int x, y;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y; }
};
struct CellHash {
  size_t operator()(const CellKey& c) const {
    return static_cast<size_t>(c.x) * 73856093u ^ static_cast<size_t>(c.y) * 19349663u;
  }
};

// Points clear of the local ground: keypoints on structure, not on road.
PointCloud NonGround(const PointCloud& cloud, const FpfhConfig& c) {
  std::unordered_map<CellKey, float, CellHash> lowest;
  auto key = [&](const Eigen::Vector3f& p) {
    return CellKey{static_cast<int>(std::floor(p.x() / c.ground_cell_m)),
                   static_cast<int>(std::floor(p.y() / c.ground_cell_m))};
  };
  for (const auto& p : cloud.xyz) {
    auto [it, fresh] = lowest.try_emplace(key(p), p.z());
    if (!fresh) it->second = std::min(it->second, p.z());
  }
  PointCloud out;
  for (size_t i = 0; i < cloud.size(); ++i)
    if (cloud.xyz[i].z() > lowest[key(cloud.xyz[i])] + c.ground_clearance_m) out.push_back(cloud.xyz[i], 0.f);
  return out;
}

// Deterministic farthest-point sampling starting from the point nearest the origin.
std::vector<size_t> FarthestPoints(const std::vector<Eigen::Vector3f>& pts, size_t k) {
  std::vector<size_t> chosen;
  if (pts.empty()) return chosen;
  std::vector<float> d(pts.size(), std::numeric_limits<float>::max());
  size_t next = 0;
  for (size_t i = 1; i < pts.size(); ++i)
    if (pts[i].squaredNorm() < pts[next].squaredNorm()) next = i;
  while (chosen.size() < std::min(k, pts.size())) {
    const size_t cur = next;
    chosen.push_back(cur);
    float best = -1;
    for (size_t i = 0; i < pts.size(); ++i) {
      d[i] = std::min(d[i], (pts[i] - pts[cur]).squaredNorm());
      if (d[i] > best) best = d[i], next = i;
    }
  }
  return chosen;
}

}  // namespace

Result<LocalFeatures> ComputeFpfh(const PointCloud& input, const FpfhConfig& c) {
  PointCloud cropped;
  for (size_t i = 0; i < input.size(); ++i)
    if (input.xyz[i].head<2>().squaredNorm() <= c.max_radius_m * c.max_radius_m)
      cropped.push_back(input.xyz[i], input.intensity[i]);
  const PointCloud surface = VoxelDownsample(cropped, c.surface_voxel_m);
  LocalFeatures out;
  out.features.resize(0, 33);
  if (surface.size() < 10) return out;

  // Keypoint candidates: voxel centres of the structure points, thinned by FPS.
  const PointCloud candidates = VoxelDownsample(NonGround(surface, c), c.keypoint_voxel_m);
  const auto picked = FarthestPoints(candidates.xyz, static_cast<size_t>(c.max_keypoints));
  if (picked.empty()) return out;

  pcl::PointCloud<pcl::PointXYZ>::Ptr surf(new pcl::PointCloud<pcl::PointXYZ>);
  surf->resize(surface.size());
  for (size_t i = 0; i < surface.size(); ++i) (*surf)[i].getVector3fMap() = surface.xyz[i];
  pcl::PointCloud<pcl::PointXYZ>::Ptr keys(new pcl::PointCloud<pcl::PointXYZ>);
  keys->resize(picked.size());
  for (size_t i = 0; i < picked.size(); ++i) (*keys)[i].getVector3fMap() = candidates.xyz[picked[i]];

  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(surf);
  ne.setSearchMethod(tree);
  ne.setRadiusSearch(c.normal_radius_m);
  ne.setViewPoint(0, 0, 0);  // the sensor sits at the origin of scans and submaps
  ne.compute(*normals);

  pcl::PointCloud<pcl::FPFHSignature33> fpfh;
  pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> fe;
  fe.setInputCloud(keys);
  fe.setSearchSurface(surf);
  fe.setInputNormals(normals);
  fe.setSearchMethod(tree);
  fe.setRadiusSearch(c.feature_radius_m);
  fe.compute(fpfh);

  out.features.resize(static_cast<Eigen::Index>(fpfh.size()), 33);
  Eigen::Index rows = 0;
  for (size_t i = 0; i < fpfh.size(); ++i) {
    Eigen::Map<const Eigen::Matrix<float, 1, 33>> h(fpfh[i].histogram);
    const float n = h.norm();
    if (!std::isfinite(n) || n == 0.f) continue;  // no neighbours with valid normals
    out.features.row(rows++) = h / n;
    out.keypoints.push_back((*keys)[i].getVector3fMap());
  }
  out.features.conservativeResize(rows, 33);
  return out;
}

std::string SerializeLocalFeatures(const LocalFeatures& f) {
  const uint16_t n = static_cast<uint16_t>(f.size()), dim = static_cast<uint16_t>(f.features.cols());
  std::string out(8 + static_cast<size_t>(n) * (12 + dim), '\0');
  std::memcpy(out.data(), "LFX1", 4);
  std::memcpy(out.data() + 4, &n, 2);
  std::memcpy(out.data() + 6, &dim, 2);
  for (size_t i = 0; i < n; ++i) std::memcpy(out.data() + 8 + i * 12, f.keypoints[i].data(), 12);
  char* q = out.data() + 8 + static_cast<size_t>(n) * 12;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < dim; ++j)
      *q++ = static_cast<char>(std::clamp(static_cast<int>(std::lround(f.features(i, j) * 255.f)), 0, 255));
  return out;
}

Result<LocalFeatures> DeserializeLocalFeatures(std::string_view blob) {
  if (blob.size() < 8 || std::memcmp(blob.data(), "LFX1", 4) != 0)
    return MakeError("local feature blob: bad magic or shorter than its 8-byte header");
  uint16_t n, dim;
  std::memcpy(&n, blob.data() + 4, 2);
  std::memcpy(&dim, blob.data() + 6, 2);
  if (dim == 0 || blob.size() != 8 + static_cast<size_t>(n) * (12 + dim))
    return MakeError("local feature blob: size does not match its count and dimension");
  LocalFeatures f;
  f.keypoints.resize(n);
  for (size_t i = 0; i < n; ++i) std::memcpy(f.keypoints[i].data(), blob.data() + 8 + i * 12, 12);
  f.features.resize(n, dim);
  const unsigned char* q = reinterpret_cast<const unsigned char*>(blob.data()) + 8 + static_cast<size_t>(n) * 12;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < dim; ++j) f.features(i, j) = *q++ / 255.f;
    const float norm = f.features.row(i).norm();
    if (norm > 0) f.features.row(i) /= norm;
  }
  return f;
}

}  // namespace cairn
