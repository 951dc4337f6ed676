// The only translation unit that includes PCL's feature headers.
#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include "descriptors/keypoints.h"
#include "descriptors/local_features.h"
#include "geometry/voxel.h"

namespace cairn {

Result<LocalFeatures> ComputeFpfh(const PointCloud& input, const FpfhConfig& c) {
  PointCloud cropped;
  for (size_t i = 0; i < input.size(); ++i)
    if (input.xyz[i].head<2>().squaredNorm() <= c.max_radius_m * c.max_radius_m)
      cropped.push_back(input.xyz[i], input.intensity[i]);
  const PointCloud surface = VoxelDownsample(cropped, c.surface_voxel_m);
  LocalFeatures out;
  out.features.resize(0, 33);
  if (surface.size() < 10) return out;

  const std::vector<Eigen::Vector3f> picked = SelectKeypoints(surface.xyz, c);
  if (picked.empty()) return out;

  pcl::PointCloud<pcl::PointXYZ>::Ptr surf(new pcl::PointCloud<pcl::PointXYZ>);
  surf->resize(surface.size());
  for (size_t i = 0; i < surface.size(); ++i) (*surf)[i].getVector3fMap() = surface.xyz[i];
  pcl::PointCloud<pcl::PointXYZ>::Ptr keys(new pcl::PointCloud<pcl::PointXYZ>);
  keys->resize(picked.size());
  for (size_t i = 0; i < picked.size(); ++i) (*keys)[i].getVector3fMap() = picked[i];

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

}  // namespace cairn
