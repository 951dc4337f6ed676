#include "sim/platform.h"

namespace cairn::sim {

Result<SimPlatform> SimPlatformPreset(const std::string& name) {
  SimPlatform p;
  if (name == "car") return p;
  p.world = SmallSpaceWorld();
  p.route.block_m = 30.0;
  p.route.turn_radius_m = 2.0;
  p.route.grade = 0.02;
  p.route.bend_deg = 20.0;
  p.crop_range_m = 20.0;
  // core/map/platform.cpp's small-space fitness and covariance inflation were
  // chosen on test_platform_sim's walk when its route had grade 0.03; it
  // takes this preset's 0.02 now (and still meets its checks).
  if (name == "handheld") {  // walked, held at chest height, pointed a little down
    p.world.mount_height_m = 1.3;
    p.route.speed_mps = 1.4;
    p.carry.pitch_deg = 15.0, p.carry.roll_deg = 4.0;
    p.carry.sway_deg = 6.0, p.carry.yaw_sway_deg = 5.0;
    p.carry.step_hz = 1.8, p.carry.bob_m = 0.03;
    p.fov_deg = 300.0;
    return p;
  }
  if (name == "robot") {  // a small wheeled robot, sensor on a mast
    p.world.mount_height_m = 0.6;
    p.route.speed_mps = 1.0;
    p.route.turn_radius_m = 1.5;
    p.carry.sway_deg = 1.5, p.carry.yaw_sway_deg = 1.0;
    p.carry.step_hz = 3.0, p.carry.bob_m = 0.01;
    return p;
  }
  return MakeError("unknown platform '" + name + "' (car, robot, handheld)");
}

}  // namespace cairn::sim
