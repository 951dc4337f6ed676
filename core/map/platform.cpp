#include "map/platform.h"

namespace cairn {
namespace {

PlatformProfile Robot() {
  PlatformProfile p;
  p.name = "robot";
  p.min_range_m = 0.6f;
  p.max_tilt_deg = 20.f;
  p.min_mount_height_m = 0.15f, p.max_mount_height_m = 1.5f;
  p.min_points = 1000;
  p.max_speed_mps = 3.0, p.max_yaw_rate_dps = 120.0;
  p.max_prior_offset_m = 15.0;
  p.min_fitness = 0.8;
  // Chosen on test_platform_sim's world (seed 41, walk seed 9, grade 0.03, 57 right
  // priors): the smallest of 1-5 that puts 90% of NEES within the chi2(6)
  // 95% bound, with a step of margin (3: 0.91, 4: 0.93).
  p.covariance_scale = 4.0;
  // Chosen on two hand-held walks (seeds 41 and 43, the validation suite's h1
  // and h2, training/trigger_probe.py) that no benchmark uses: no margin and
  // 1.5x the top-k median gained 3.4 points of Recall@1 and lowered 1 of 18
  // cells by 1.9 (the car's 0.02 / 1.75: +1.4; ungated: +5.6, 4 lowered).
  p.trigger_margin = 0.f;
  p.trigger_separation = 1.5f;
  return p;
}

// A robot's limits, held by a walking person: a tilted mount, faster turns.
PlatformProfile Handheld() {
  PlatformProfile p = Robot();
  p.name = "handheld";
  p.min_range_m = 0.8f;  // the person holding it
  p.max_tilt_deg = 35.f;
  p.min_mount_height_m = 0.3f, p.max_mount_height_m = 2.5f;
  p.max_yaw_rate_dps = 180.0;
  return p;
}

const std::vector<PlatformProfile>& Presets() {
  static const std::vector<PlatformProfile> presets = {PlatformProfile{}, Robot(), Handheld()};
  return presets;
}

}  // namespace

std::vector<std::string> PlatformPresetNames() {
  std::vector<std::string> names;
  for (const auto& p : Presets()) names.push_back(p.name);
  return names;
}

Result<PlatformProfile> PlatformPreset(const std::string& name) {
  if (name.empty()) return PlatformProfile{};
  for (const auto& p : Presets())
    if (p.name == name) return p;
  std::string known;
  for (const auto& n : PlatformPresetNames()) known += (known.empty() ? "" : ", ") + n;
  return MakeError("unknown platform '" + name + "'; known: " + known);
}

}  // namespace cairn
