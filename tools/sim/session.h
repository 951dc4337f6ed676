#pragma once
// Sessions: the same world revisited with controlled, seeded changes, and
// the writer of one simulated drive in KITTI odometry layout.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "common/result.h"
#include "io/trajectory.h"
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
};

using ProgressFn = std::function<void(size_t done, size_t total)>;

// Simulates the scans at route[selected[k]] (map frame) and writes OUT/
// velodyne/NNNNNN.bin, poses.txt, calib.txt (identity Tr), times.txt
// (seconds since the route's first pose). Each scan's noise is keyed by its
// route index, so a window of a route reproduces the same scans.
Status WriteKittiSequence(const World& world, const std::vector<StampedPose>& route,
                          const std::vector<size_t>& selected, const SessionConfig& config, const std::string& out_dir,
                          const ProgressFn& progress = {});

}  // namespace cairn::sim
