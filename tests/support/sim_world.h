#pragma once
// The small simulated world the simulator tests share: 400 m of generated
// street grid (route seed 3, world seed 11), built once per test binary.
#include <gtest/gtest.h>

#include <vector>

#include "sim/route.h"
#include "sim/world.h"

namespace cairn::sim::test_support {

struct SmallWorld {
  std::vector<StampedPose> route;
  World world;
};

inline const SmallWorld& Small() {
  static const SmallWorld f = [] {
    SmallWorld x;
    GeneratedRouteConfig g;
    g.seed = 3;
    g.length_m = 400;
    x.route = GenerateRoute(g);
    WorldConfig wc;
    wc.seed = 11;
    auto w = BuildWorld(ResampleByDistance(x.route, 2.0), wc);
    EXPECT_TRUE(w.ok()) << w.error();
    x.world = std::move(*w);
    return x;
  }();
  return f;
}

}  // namespace cairn::sim::test_support
