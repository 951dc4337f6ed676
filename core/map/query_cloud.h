#pragma once
// A query scan as place recognition sees it: the vehicle's own returns
// dropped, thinned to the submaps' voxel size, isolated returns (rain,
// dust) removed, leveled to gravity, and the disc submaps keep. Shared by the server's query path and by vehicles that
// encode their scans themselves (client-side latent queries), so both feed
// the learned encoder the very same points.
#include <Eigen/Core>
#include <vector>

#include "geometry/ground.h"
#include "geometry/point_cloud.h"

namespace cairn {

// The steps and their order are the submaps' (SubmapBuilder, then
// LeveledPlaceCloud), so a scan and a submap of the same place give the
// learned encoder the same cells: near returns dropped, voxel, isolated
// returns, leveling, crop.
struct QueryCloudConfig {
  float min_range_m = 2.f;       // returns from the vehicle itself (SubmapBuilderConfig::min_range_m)
  float voxel_m = 0.2f;          // the submaps' voxel size
  float isolated_cell_m = 0.5f;  // a point alone in its cell (fewer than isolated_min_points) is dropped
  int isolated_min_points = 2;
  float radius_m = 40.f;  // the submaps' crop radius
  float max_tilt_deg = 15.f;  // a query's: steeper ground is not levelled (its platform's, LevelingConfig)
  // Submaps are levelled from their own dense ground up to this tilt of
  // their reference scan: any platform's mount (a hand-held unit's 15-25
  // degrees too), so the server and a client that encodes submaps agree.
  float submap_max_tilt_deg = 35.f;
};

struct PreparedQueryCloud {
  GroundEstimate ground;  // the plane leveling came from (found: false, leveling is identity)
  PointCloud thin;                                         // sensor frame
  Eigen::Matrix3d leveling = Eigen::Matrix3d::Identity();  // sensor -> leveled
  PointCloud leveled;                                      // thin, leveled
  std::vector<Eigen::Vector3f> disc;                       // leveled, within radius_m horizontally
};

PreparedQueryCloud PrepareQueryCloud(const PointCloud& scan, const QueryCloudConfig& config = {});

// A submap as place recognition sees it at ingest (the builder already
// dropped near returns and voxelized): isolated returns removed, leveled,
// cropped to radius_m. The server's ingest and a client that encodes its
// own submaps (Submap.learned_features) share it.
struct PreparedSubmapCloud {
  Eigen::Matrix3f leveling = Eigen::Matrix3f::Identity();  // submap frame -> leveled
  PointCloud disc;                                         // leveled, within radius_m horizontally
};
PreparedSubmapCloud PrepareSubmapCloud(const PointCloud& submap, const QueryCloudConfig& config = {});

}  // namespace cairn
