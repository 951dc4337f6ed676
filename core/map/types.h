#pragma once
// Domain records of a map: a Session is one mapping drive; a Submap is a
// local cloud of that drive, expressed in the frame of its origin pose.
#include <cstdint>
#include <string>

#include "geometry/point_cloud.h"
#include "geometry/pose.h"

namespace cairn {

// Aborting a session deletes it, so only two states persist.
enum class SessionState { kOpen, kCommitted };
const char* ToString(SessionState s);

struct Session {
  std::string id;      // client-given, unique in the map
  std::string name;    // human-readable
  std::string sensor;  // free-form sensor description, e.g. "HDL-64E"
  SessionState state = SessionState::kOpen;
  int64_t created_ns = 0;  // unix time
};

struct Submap {
  std::string id;  // client-given, unique in the map
  std::string session_id;
  Pose origin = Pose::Identity();  // submap frame -> map frame
  Aabb bounds_map;                 // axis-aligned bounds in the map frame
  uint64_t point_count = 0;
  int64_t time_ns = 0;  // time of the reference scan
};

// Map-frame AABB of a box given in a local frame placed at `origin` (it
// holds the rotated box, which for a rotated cloud is wider than its points).
Aabb MapBounds(const Aabb& local, const Pose& origin);
// Map-frame AABB of the cloud's points placed at `origin`: the tight box.
Aabb MapBounds(const PointCloud& local, const Pose& origin);

}  // namespace cairn
