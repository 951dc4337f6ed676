#pragma once
// Sessions: the same world revisited with controlled, seeded changes, and
// the writer of one simulated drive in KITTI odometry layout.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "io/trajectory.h"
#include "sim/camera.h"
#include "sim/lidar.h"
#include "sim/world.h"

namespace cairn::sim {

struct SessionChanges {
  double cars_moved = 0.0;    // fraction of parked cars replaced by another car a few metres off
  double cars_removed = 0.0;  // fraction of parked cars gone
  double cars_added = 0.0;    // new cars, as a fraction of the existing ones
  double foliage = 0.0;       // fraction of trees/hedges/bushes grown, pruned or cut down
  double clutter = 0.0;       // fraction of clutter removed; as many new pieces appear
};

// Session 0 is the base world; later sessions get a typical revisit weeks on.
SessionChanges DefaultChanges(int session_index);

// The base world with `changes` applied; buildings, walls, fences, poles and
// the ground are kept exactly. Kept objects keep their ids, new ones get
// fresh ids. Deterministic in (base, changes, seed).
World ApplyChanges(const World& base, const SessionChanges& changes, uint64_t seed);

struct SessionConfig {
  LidarConfig lidar;
  ScanConfig scan;            // seed, weather, threads; scan_index is set per pose
  bool write_labels = false;  // labels/NNNNNN.label (SemanticKITTI: class | object id << 16)
  // A camera beside the LiDAR, rendered at every scan's pose.
  std::optional<CameraConfig> camera;
  CameraLook look;                   // the session's lighting and camera response
  std::string image_format = "png";  // "png" (after a JPEG round trip at look.jpeg_quality) or "jpg"
  // A second camera looking back (the first turned 180 degrees about the
  // sensor's z), as mapping vehicles carry: image_rear/ and calib_rear.txt,
  // so the map has keyframes for vehicles driving either way.
  bool camera_rear = false;
  int camera_every = 1;              // render the camera at every Nth scan only (the map needs keyframes, not video)
  bool write_depth = false;          // with a camera: depth_2/NNNNNN.png, 16-bit millimetres along the optical axis
};

using ProgressFn = std::function<void(size_t done, size_t total)>;

// Simulates the scans at route[selected[k]] (map frame) and writes OUT/
// velodyne/NNNNNN.bin, poses.txt, calib.txt (identity Tr), times.txt
// (seconds since the route's first pose). Each scan's noise is keyed by its
// route index, so a window of a route reproduces the same scans.
// With a camera it also writes image_2/NNNNNN.png (or .jpg), and calib.txt
// as KITTI has it: P0..P3 = [K | 0], Tr = velodyne -> camera; poses.txt then
// holds camera poses Tr * P_lidar * Tr^-1, so OpenKittiSequence gives back
// the same LiDAR poses. The camera has its own ray-casting scene (focused
// out to its far limit), so the scans are the same with or without it.
Status WriteKittiSequence(const World& world, const std::vector<StampedPose>& route,
                          const std::vector<size_t>& selected, const SessionConfig& config, const std::string& out_dir,
                          const ProgressFn& progress = {});

}  // namespace cairn::sim
