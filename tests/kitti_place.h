#pragma once
// Place-recognition fixtures on the real KITTI 08 loop pair
// (../shared/data/kitti08_loop_pair): the scans, an independent reference
// registration, and a place map of whole scans whose geometry goes through
// Draco as a stored map serves it.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "codec/draco_codec.h"
#include "io/kitti.h"
#include "localize/place_map.h"
#include "registration/gicp.h"
#include "registration/umeyama.h"
#include "test_util.h"

namespace cairn::test {

inline PointCloud Transform(const PointCloud& c, const Pose& t) {
  PointCloud out;
  const Eigen::Isometry3f tf = t.cast<float>();
  for (size_t i = 0; i < c.size(); ++i) out.push_back(tf * c.xyz[i], c.intensity[i]);
  return out;
}

inline Pose YawPose(double yaw, const Eigen::Vector3d& t = Eigen::Vector3d::Zero()) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.translation() = t;
  return p;
}

// A scan of the pair ("000720.bin", "001500.bin"), read once.
inline const PointCloud& Kitti(const char* name) {
  static std::map<std::string, PointCloud> cache;
  auto it = cache.find(name);
  if (it == cache.end())
    it = cache.emplace(name, ReadKittiBin(SharedData(std::string("kitti08_loop_pair/") + name)).value()).first;
  return it->second;
}

// The real KITTI 08 loop pair: the same place driven in opposite directions.
// One scan is the map, the other the query; the recovered relative pose must
// agree with an independent reference: plain point-to-point ICP (nearest
// point + Kabsch, shrinking gates) seeded from 12 yaws, the check the data's
// README documents; it shares no initial guess, features or cost with the
// pipeline.
inline Pose ReferenceIcp(const PointCloud& source, const PointCloud& target, double* fitness) {
  GicpConfig cfg;
  cfg.voxel_m = 0.5f;
  const GicpCloud tgt = PrepareGicpCloud(target, cfg);
  const GicpCloud src = PrepareGicpCloud(source, cfg);
  const KdTree3& tree = *tgt.tree;
  Pose best = Pose::Identity();
  double best_fit = -1;
  for (int s = 0; s < 12; ++s) {
    Pose t = YawPose(s * M_PI / 6);
    for (int it = 0; it < 60; ++it) {
      const float max_d = it < 20 ? 3.f : it < 40 ? 1.f : 0.5f;
      std::vector<Eigen::Vector3d> a, b;
      std::vector<double> w;
      for (size_t i = 0; i < src.points.size(); i += 2) {
        const Eigen::Vector3f q = t.cast<float>() * src.points[i];
        uint32_t j;
        float d2;
        if (tree.Knn(q, 1, &j, &d2) && d2 < max_d * max_d) {
          a.push_back(src.points[i].cast<double>());
          b.push_back(tgt.points[j].cast<double>());
          w.push_back(1.0);
        }
      }
      auto u = WeightedUmeyama(a, b, w);
      if (!u) break;
      t = *u;
    }
    size_t in = 0;
    for (const auto& p : src.points) {
      uint32_t j;
      float d2;
      in += tree.Knn(t.cast<float>() * p, 1, &j, &d2) && d2 < 0.3f * 0.3f;
    }
    const double fit = static_cast<double>(in) / src.points.size();
    if (fit > best_fit) best_fit = fit, best = t;
  }
  *fitness = best_fit;
  return best;
}

// Whole scans as submaps (80 m discs) under their ids, each with its frame
// as the origin; Build() adds them all.
struct ScanPlaceMap {
  PlaceConfig pc;
  std::map<std::string, PointCloud> clouds;
  std::unique_ptr<PlaceMap> map;
  ScanPlaceMap() {
    pc.scan_context.max_radius_m = 80.f;  // whole scans, not 40 m submaps
    pc.fpfh.max_radius_m = 80.f;
  }
  void Build() {
    map = std::make_unique<PlaceMap>(pc, [this](const std::string& id) -> Result<PointCloud> {
      auto it = clouds.find(id);
      if (it == clouds.end()) return MakeError("no geometry for " + id);
      auto blob = EncodeDraco(it->second);
      if (!blob) return MakeError(blob.error());
      return DecodeDraco(*blob);
    });
    for (const auto& [id, cloud] : clouds) {
      auto d = ComputeSubmapDescriptors(cloud, pc);
      ASSERT_TRUE(d.ok()) << d.error();
      Submap meta;
      meta.id = id;
      meta.session_id = "kitti";
      ASSERT_TRUE(map->Add(meta, d->descriptors, d->local_features).ok());
    }
  }
};

}  // namespace cairn::test
