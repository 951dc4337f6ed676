#include "map/platform.h"

namespace cairn {

std::vector<std::string> PlatformPresetNames() { return {"car", "robot", "handheld"}; }

Result<PlatformProfile> PlatformPreset(const std::string& name) {
  PlatformProfile p;
  p.name = name;
  if (name == "car" || name.empty()) {
    p.name = "car";
    return p;
  }
  if (name == "robot") {
    p.min_range_m = 0.6f;
    p.max_range_m = 20.f;
    p.max_tilt_deg = 20.f;
    p.min_mount_height_m = 0.15f, p.max_mount_height_m = 1.5f;
    p.min_points = 1000;
    p.max_speed_mps = 3.0;
    p.max_yaw_rate_dps = 120.0;
    p.max_prior_offset_m = 15.0;
    return p;
  }
  if (name == "handheld") {
    p.min_range_m = 0.8f;  // the person holding it
    p.max_range_m = 20.f;
    p.max_tilt_deg = 35.f;
    p.min_mount_height_m = 0.3f, p.max_mount_height_m = 2.5f;
    p.min_points = 1000;
    p.max_speed_mps = 3.0;
    p.max_yaw_rate_dps = 180.0;
    p.max_prior_offset_m = 15.0;
    return p;
  }
  std::string known;
  for (const auto& n : PlatformPresetNames()) known += (known.empty() ? "" : ", ") + n;
  return MakeError("unknown platform '" + name + "'; known: " + known);
}

}  // namespace cairn
