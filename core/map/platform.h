#pragma once
// What the pipeline assumes about the platform that carries the sensor:
// where its own returns end, whether a ground plane lies under it and how
// far below, how fast it can move. A car is one profile among others; a
// query or an ingest stream names its own, and a scan that breaks its
// profile's assumptions is answered as unreliable with the reason.
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"

namespace cairn {

struct PlatformProfile {
  std::string name = "car";
  float min_range_m = 2.f;     // returns nearer than this are the platform itself
  bool ground_expected = true;  // leveling needs a ground plane under the sensor
  float max_tilt_deg = 15.f;   // steeper "ground" is not levelled (a tilted mount beyond this: no ground)
  float min_mount_height_m = 1.2f, max_mount_height_m = 3.5f;  // of the sensor above the ground it finds
  int min_points = 2000;       // a query with fewer points after preprocessing is unreliable
  // Stream consistency: how far a prior may move between two scans.
  double max_speed_mps = 45.0;
  double max_yaw_rate_dps = 60.0;
  // A prior farther than this from the origin of the submap it was
  // registered against is not the submap's place.
  double max_prior_offset_m = 30.0;
  // Registration fitness a right prior reaches on this platform; raises
  // PosePriorConfig::min_fitness. A car's scans reach far past the cropped
  // submaps through changing streets (right priors fit from ~0.5); short
  // scans in small spaces fit their own place at ~0.95 and a look-alike
  // place at ~0.6.
  double min_fitness = 0.0;
  // Inflates the pose covariance on top of PosePriorConfig::covariance_scale:
  // short, tilted scans in small spaces leave more rotation error than the
  // Hessian claims.
  double covariance_scale = 1.0;
  // The trigger where verification works otherwise than in a car's
  // cross-sensor fleet (unset: LocalizerConfig::trigger's). One sensor
  // walking small spaces gives FPFH scores that do single out a place.
  std::optional<float> trigger_margin, trigger_separation;
};

// Built-in profiles: "car" (the defaults), "robot" (wheeled, small spaces,
// a low mount), "handheld" (walking, tilted and moving, no level mount).
Result<PlatformProfile> PlatformPreset(const std::string& name);
std::vector<std::string> PlatformPresetNames();

}  // namespace cairn
