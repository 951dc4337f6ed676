#include "map/query_cloud.h"

#include "geometry/ground.h"
#include "geometry/voxel.h"

namespace cairn {

PreparedQueryCloud PrepareQueryCloud(const PointCloud& scan, const QueryCloudConfig& config) {
  PreparedQueryCloud q;
  PointCloud near_dropped;
  near_dropped.reserve(scan.size());
  const float r_min2 = config.min_range_m * config.min_range_m;
  for (size_t i = 0; i < scan.size(); ++i)
    if (scan.xyz[i].squaredNorm() >= r_min2) near_dropped.push_back(scan.xyz[i], scan.intensity[i]);
  q.thin = RemoveIsolatedPoints(VoxelDownsample(near_dropped, config.voxel_m), config.isolated_cell_m,
                                config.isolated_min_points);
  LevelingConfig lc;
  lc.max_tilt_deg = config.max_tilt_deg;
  q.ground = EstimateGround(q.thin, lc);
  q.leveling = q.ground.leveling;
  const Eigen::Matrix3f r = q.leveling.cast<float>();
  q.leveled.reserve(q.thin.size());
  const float r2 = config.radius_m * config.radius_m;
  for (size_t i = 0; i < q.thin.size(); ++i) {
    const Eigen::Vector3f p = r * q.thin.xyz[i];
    q.leveled.push_back(p, q.thin.intensity[i]);
    if (p.head<2>().squaredNorm() <= r2) q.disc.push_back(p);
  }
  return q;
}

PreparedSubmapCloud PrepareSubmapCloud(const PointCloud& submap, const QueryCloudConfig& config) {
  const PointCloud clean = RemoveIsolatedPoints(submap, config.isolated_cell_m, config.isolated_min_points);
  PreparedSubmapCloud out;
  LevelingConfig lc;
  lc.max_tilt_deg = config.submap_max_tilt_deg;
  out.leveling = EstimateLeveling(clean, lc).cast<float>();
  out.disc.reserve(clean.size());
  const float r2 = config.radius_m * config.radius_m;
  for (size_t i = 0; i < clean.size(); ++i) {
    const Eigen::Vector3f p = out.leveling * clean.xyz[i];
    if (p.head<2>().squaredNorm() <= r2) out.disc.push_back(p, clean.intensity[i]);
  }
  return out;
}

}  // namespace cairn
