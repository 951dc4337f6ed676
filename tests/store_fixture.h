#pragma once
// Deterministic submap records for store tests and the crash child: the
// content of submap `i` of a session is a pure function of (session, i).
#include <random>
#include <string>

#include "codec/draco_codec.h"
#include "store/map_store.h"

namespace cairn::test {

inline SubmapRecord MakeRecord(const std::string& session, int i, size_t points = 2000) {
  std::mt19937 rng(static_cast<uint32_t>(std::hash<std::string>{}(session) + i));
  std::uniform_real_distribution<float> u(-20, 20), in(0, 1);
  PointCloud cloud;
  for (size_t k = 0; k < points; ++k) cloud.push_back({u(rng), u(rng), 0.1f * u(rng)}, in(rng));
  SubmapRecord r;
  r.meta.id = session + "/" + std::to_string(i);
  r.meta.session_id = session;
  r.meta.origin = PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ())),
                                     Eigen::Vector3d(5.0 * i, 0.5 * i, 0.0));
  r.meta.bounds_map = MapBounds(cloud, r.meta.origin);
  r.meta.point_count = cloud.size();
  r.meta.time_ns = 1'000'000'000LL * i;
  r.geometry = EncodeDraco(cloud).value();
  r.descriptors["test_kind"] = std::string(64, static_cast<char>('a' + i % 26));
  r.local_features["test_features"] = std::string(128, static_cast<char>(i % 251));
  return r;
}

}  // namespace cairn::test
