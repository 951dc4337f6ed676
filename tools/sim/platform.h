#pragma once
// What a platform changes in a simulation: the world it moves through, how
// it moves and how its sensor rides on it. "car" is the street world as
// built by default; "robot" and "handheld" walk small spaces.
#include <string>

#include "common/result.h"
#include "sim/route.h"
#include "sim/world.h"

namespace cairn::sim {

struct SimPlatform {
  WorldConfig world;           // car: the defaults; small spaces: SmallSpaceWorld() at the platform's mount height
  GeneratedRouteConfig route;  // street grid, speed and turns of a generated drive or walk
  CarryConfig carry;           // mount tilt and sway (all zero: upright, as a car)
  double fov_deg = 360.0;      // the carrier's body blocks the rest
  double crop_range_m = 0.0;   // 0: the sensor's own
};

Result<SimPlatform> SimPlatformPreset(const std::string& name);

}  // namespace cairn::sim
