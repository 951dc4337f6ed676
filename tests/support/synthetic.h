#pragma once
// Synthetic submaps for service tests that need no recorded data: a street
// corner (ground, facades, poles), deterministic from a seed.
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "api/convert.h"
#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn::testing {

// A street corner: ground, two facades and poles, `n` points, in the
// submap's own frame (metres). Deterministic.
// The layout (where the facades and poles stand) depends on the seed, so
// streets of different seeds are different places.
inline PointCloud Street(size_t n = 3000, uint32_t seed = 7) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-20.f, 20.f), h(0.f, 8.f);
  const float wall_y = 5.f + float(seed % 7), wall_x = -8.f - 2.f * float(seed % 5);
  const float pole_step = 4.f + float(seed % 4);
  PointCloud c;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3f p;
    switch (i % 4) {
      case 0: p = {u(rng), u(rng), -1.8f}; break;                           // ground
      case 1: p = {u(rng), wall_y, h(rng) - 1.8f}; break;                   // facade along x
      case 2: p = {wall_x, u(rng) * 0.5f, h(rng) - 1.8f}; break;            // facade along y
      default: p = {float(int(i) % 5) * pole_step - 10.f, -6.f, h(rng) - 1.8f};  // poles
    }
    c.push_back(p, float(i % 100));
  }
  return c;
}

inline v1::Submap WireSubmap(const std::string& id, const std::string& session, const PointCloud& cloud, const Pose& origin,
                      bool draco = true) {
  v1::Submap s;
  s.set_id(id);
  s.set_session_id(session);
  *s.mutable_origin() = api::FromPose(origin);
  s.set_time_ns(1'000'000'000);
  if (draco) {
    auto g = api::DracoCloud(cloud);
    if (!g.ok()) {  // a synthetic cloud that cannot be encoded is a bug in the caller
      std::fprintf(stderr, "WireSubmap %s: %s\n", id.c_str(), g.error().c_str());
      std::abort();
    }
    *s.mutable_geometry() = *g;
  } else {
    *s.mutable_geometry() = api::RawCloud(cloud);
  }
  return s;
}

inline Pose At(double x, double y, double z, double yaw_rad = 0) {
  return PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ())), {x, y, z});
}

}  // namespace cairn::testing
