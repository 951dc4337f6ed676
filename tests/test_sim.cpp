// LiDAR world simulator: determinism, geometry, sessions, presets, output.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "geometry/ground.h"
#include "io/kitti.h"
#include "sim/lidar.h"
#include "sim/platform.h"
#include "sim/random.h"
#include "sim/realism.h"
#include "sim/route.h"
#include "sim/session.h"
#include "sim/world.h"
#include "support/sim_world.h"
#include "test_util.h"

namespace cairn::sim {
namespace {

using test_support::Small;

LidarConfig SmallHdl64() {
  auto c = LidarPreset("hdl64");
  EXPECT_TRUE(c.ok());
  c->azimuth_steps = 512;  // fast, same beams
  return *c;
}

std::string ReadAll(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Scan ScanAt(const World& world, const Pose& pose, const LidarConfig& lidar, ScanConfig sc) {
  auto scene = SimScene::Create(world);
  EXPECT_TRUE(scene.ok());
  EXPECT_TRUE((*scene)->Focus(pose.translation().head<2>(), lidar.max_range_m).ok());
  return SimulateScan(**scene, pose, lidar, sc);
}

TEST(SimRoute, ShiftedAndReversedDrives) {
  const auto& f = Small();
  const auto shifted = ShiftLaterally(f.route, 2.0);
  ASSERT_EQ(shifted.size(), f.route.size());
  for (size_t i = 0; i < f.route.size(); i += 37) {
    const Pose& p = f.route[i].pose;
    const Eigen::Vector3d d = shifted[i].pose.translation() - p.translation();
    EXPECT_NEAR(d.norm(), 2.0, 1e-9);
    EXPECT_NEAR(d.dot(p.linear().col(0)), 0.0, 1e-6);  // sideways, not along the heading
    EXPECT_GT(d.dot(p.linear().col(1)), 1.99);         // to the left
  }
  const auto back = Reversed(f.route);
  ASSERT_EQ(back.size(), f.route.size());
  const size_t n = f.route.size();
  EXPECT_EQ(back.front().time_ns, f.route.front().time_ns);
  EXPECT_EQ(back.back().time_ns, f.route.back().time_ns);
  for (size_t i = 0; i < n; i += 41) {
    const Pose& fwd = f.route[n - 1 - i].pose;
    EXPECT_LT((back[i].pose.translation() - fwd.translation()).norm(), 1e-12);
    EXPECT_NEAR(back[i].pose.linear().col(0).dot(fwd.linear().col(0)), -1.0, 1e-9);  // facing the other way
    EXPECT_NEAR(back[i].pose.linear().col(2).dot(fwd.linear().col(2)), 1.0, 1e-9);   // still upright
    if (i > 0) {
      EXPECT_GE(back[i].time_ns, back[i - 1].time_ns);
    }
  }
  // The reversed drive's travel direction matches its heading.
  const Eigen::Vector3d step = back[20].pose.translation() - back[10].pose.translation();
  EXPECT_GT(step.normalized().dot(back[15].pose.linear().col(0)), 0.9);
}

TEST(SimRoute, GeneratedRouteAndSelection) {
  const auto& f = Small();
  ASSERT_GT(f.route.size(), 300u);
  const auto d = TravelledDistance(f.route);
  EXPECT_NEAR(d.back(), 400.0, 2.0);
  ScanSelectConfig sel;
  sel.every_m = 5.0;
  sel.start_m = 20.0;
  sel.max_distance_m = 100.0;
  auto idx = SelectScans(f.route, sel);
  ASSERT_TRUE(idx.ok()) << idx.error();
  ASSERT_GE(idx->size(), 19u);
  EXPECT_LE(idx->size(), 21u);
  EXPECT_GE(d[idx->front()], 20.0);
  EXPECT_LE(d[idx->back()] - d[idx->front()], 100.0);
  for (size_t k = 1; k < idx->size(); ++k) EXPECT_GE(d[(*idx)[k]] - d[(*idx)[k - 1]], 5.0);
  sel.start_m = 1e6;
  EXPECT_FALSE(SelectScans(f.route, sel).ok());
}

// Heading change [deg] over each `every` poses of a route.
std::vector<double> HeadingSteps(const std::vector<StampedPose>& route, size_t every) {
  std::vector<double> out;
  for (size_t i = every; i < route.size(); i += every) {
    const Eigen::Matrix3d r = route[i - every].pose.linear().transpose() * route[i].pose.linear();
    out.push_back(std::abs(std::atan2(r(1, 0), r(0, 0))) * 180.0 / M_PI);
  }
  return out;
}

TEST(SimRoute, BentStreetsCurveGentlyAndKeepTheirLength) {
  GeneratedRouteConfig g;
  g.seed = 3;
  g.length_m = 600;
  const auto grid = GenerateRoute(g);
  g.bend_deg = 8.0;
  const auto bent = GenerateRoute(g);
  EXPECT_NEAR(TravelledDistance(bent).back(), 600.0, 2.0);
  // 5 m stretches (poses are 1 m apart at 10 m/s and 10 Hz): a straight grid
  // only turns at intersections; bent streets turn almost everywhere, but
  // never more sharply than an intersection's 10 m radius arc (28.6 deg per
  // 5 m) plus a bend's share (8 deg per 25 m: 1.6 deg per 5 m) plus what the
  // 0.25 m centreline sampling adds to a pose's heading (1.4 deg).
  const auto steps_grid = HeadingSteps(grid, 5), steps_bent = HeadingSteps(bent, 5);
  auto straight_share = [](const std::vector<double>& s) {
    return std::count_if(s.begin(), s.end(), [](double d) { return d < 0.01; }) / static_cast<double>(s.size());
  };
  EXPECT_GT(straight_share(steps_grid), 0.6);
  EXPECT_LT(straight_share(steps_bent), 0.1);
  EXPECT_LE(*std::max_element(steps_grid.begin(), steps_grid.end()), 28.6 + 1.4 + 0.1);
  EXPECT_LE(*std::max_element(steps_bent.begin(), steps_bent.end()), 28.6 + 1.6 + 1.4 + 0.1);
  // The sensor still looks along the travel direction.
  for (size_t i = 1; i + 1 < bent.size(); i += 37) {
    const Eigen::Vector3d d = bent[i + 1].pose.translation() - bent[i - 1].pose.translation();
    const Eigen::Vector3d x = bent[i].pose.linear().col(0);
    EXPECT_GT(d.head<2>().normalized().dot(x.head<2>().normalized()), std::cos(2.0 * M_PI / 180.0)) << i;
  }
}

// A generated drive with attitude rolls and pitches as the Boreas drives
// log (the median of |roll| and |pitch| near 0.7 deg, none beyond the
// waves' bound), positions untouched, each seed its own way.
TEST(SimRoute, AttitudeRollsAndPitchesLikeARealDrive) {
  GeneratedRouteConfig g;
  g.length_m = 2000;
  const auto level = GenerateRoute(g);
  auto tilts = [&](uint64_t seed, std::vector<double>* roll, std::vector<double>* pitch) {
    CarryConfig c;
    c.attitude_deg = 1.5;
    c.seed = seed;
    const auto driven = Carry(level, c);
    EXPECT_EQ(driven.size(), level.size());
    for (size_t i = 0; i < driven.size(); ++i) {
      EXPECT_LT((driven[i].pose.translation() - level[i].pose.translation()).norm(), 1e-9);
      const Eigen::Matrix3d r = level[i].pose.linear().transpose() * driven[i].pose.linear();
      roll->push_back(std::atan2(r(2, 1), r(2, 2)) * 180 / M_PI);
      pitch->push_back(-std::asin(std::clamp(r(2, 0), -1.0, 1.0)) * 180 / M_PI);
    }
  };
  auto median_abs = [](std::vector<double> v) {
    for (double& x : v) x = std::abs(x);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  std::vector<double> r1, p1, r2, p2;
  tilts(1, &r1, &p1);
  tilts(2, &r2, &p2);
  for (const auto* v : {&r1, &p1, &r2, &p2}) {
    EXPECT_GT(median_abs(*v), 0.4);
    EXPECT_LT(median_abs(*v), 1.2);
    for (double x : *v) ASSERT_LE(std::abs(x), 2.25 + 1e-9);
  }
  double differ = 0;
  for (size_t i = 0; i < r1.size(); ++i) differ = std::max(differ, std::abs(r1[i] - r2[i]));
  EXPECT_GT(differ, 0.5) << "two drives roll the same way";
  const auto unchanged = Carry(level, CarryConfig{});
  for (size_t i = 0; i < level.size(); ++i) ASSERT_TRUE(unchanged[i].pose.isApprox(level[i].pose));
}

TEST(SimRoute, BoreasSessionsShareOrigin) {
  const std::string a = "boreas_2session_poses/boreas-2021-08-05-13-34/applanix/lidar_poses.csv";
  const std::string b = "boreas_2session_poses/boreas-2021-09-02-11-42/applanix/lidar_poses.csv";
  CAIRN_REQUIRE_SHARED(a);
  CAIRN_REQUIRE_SHARED(b);
  auto origin = OriginFromBoreasCsv(test::SharedData(a));
  ASSERT_TRUE(origin.ok()) << origin.error();
  auto r0 = LoadBoreasRoute(test::SharedData(a), *origin);
  auto r1 = LoadBoreasRoute(test::SharedData(b), *origin);
  ASSERT_TRUE(r0.ok() && r1.ok());
  EXPECT_LT(r0->front().pose.translation().norm(), 1e-9);
  // Same start area on another day: within a few tens of metres, not at 6e5.
  EXPECT_LT(r1->front().pose.translation().head<2>().norm(), 100.0);
  // The LiDAR frame is upright.
  EXPECT_GT(r0->at(100).pose.linear()(2, 2), 0.99);
}

TEST(SimWorld, LayoutHasEverythingAndKeepsRoadsClear) {
  const World& w = Small().world;
  for (ObjectKind k : {ObjectKind::kBuilding, ObjectKind::kTree, ObjectKind::kPole, ObjectKind::kCar})
    EXPECT_GT(w.Count(k), 3u) << ObjectKindName(k);
  for (const auto& o : w.objects) {
    const double d = w.route.Query(o.base.head<2>().cast<double>(), 100).distance;
    if (o.kind == ObjectKind::kCar) {
      EXPECT_GT(d, w.config.road_half_width_m - 2.0);
    }
    if (o.kind == ObjectKind::kBuilding) {
      EXPECT_GT(d, w.config.road_half_width_m + w.config.sidewalk_m);
    }
    EXPECT_LT(d, w.config.object_corridor_m + 1);
  }
  // Ground follows the route's altitude at mount height below it.
  const Eigen::Vector3d p = Small().route[200].pose.translation();
  EXPECT_NEAR(w.GroundHeight(p.head<2>()), p.z() - w.config.mount_height_m, 0.05);
}

TEST(SimWorld, BlocksOfOneTemplateRepeat) {
  // Perceptual aliasing: two blocks of one template share their building sequence.
  GeneratedRouteConfig g;
  g.seed = 5;
  g.length_m = 2500;
  WorldConfig wc;
  wc.block_templates = 2;
  auto w = BuildWorld(ResampleByDistance(GenerateRoute(g), 2.0), wc);
  ASSERT_TRUE(w.ok());
  std::map<int, std::vector<std::vector<float>>> heights;  // template -> per block heights
  for (const Block& b : w->blocks) {
    std::vector<float> h;
    for (const auto& o : w->objects) {
      if (o.kind != ObjectKind::kBuilding) continue;
      const auto n = w->route.Query(o.base.head<2>().cast<double>(), 80);
      if (n.s >= b.s0 && n.s < b.s1) h.push_back(o.size.z());
    }
    heights[b.template_id].push_back(h);
  }
  size_t shared = 0;
  for (auto& [t, blocks] : heights) {
    std::set<float> first(blocks.front().begin(), blocks.front().end());
    for (size_t k = 1; k < blocks.size(); ++k)
      for (float h : blocks[k]) shared += first.count(h);
  }
  EXPECT_GT(shared, 5u);
}

TEST(SimWorld, TilesAreIndependentOfOrder) {
  const World& w = Small().world;
  const TileKey k = w.TileOf(Small().route[100].pose.translation().head<2>());
  const Mesh a = MeshTile(w, k);
  MeshTile(w, TileKey{k.ix + 1, k.iy});
  const Mesh b = MeshTile(w, k);
  ASSERT_GT(a.size(), 1000u);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.vertices, b.vertices);
}

TEST(SimLidar, PresetsHaveTheirBeams) {
  const std::map<std::string, size_t> beams = {
      {"hdl64", 64}, {"os1-64", 64}, {"os2-128", 128}, {"vlp16", 16}, {"xt32", 32}};
  const Pose pose = Small().route[150].pose;
  for (const auto& [name, n] : beams) {
    auto c = LidarPreset(name);
    ASSERT_TRUE(c.ok()) << name;
    EXPECT_EQ(c->elevation_deg.size(), n);
    c->azimuth_steps = 360;
    const Scan s = ScanAt(Small().world, pose, *c, {});
    ASSERT_TRUE(s.cloud.consistent());
    ASSERT_TRUE(s.cloud.has_ring());
    std::set<uint16_t> rings(s.cloud.ring.begin(), s.cloud.ring.end());
    EXPECT_LT(*rings.rbegin(), n) << name;
    EXPECT_GE(rings.size(), n * 3 / 4) << name;  // upward beams may see sky
  }
  EXPECT_FALSE(LidarPreset("hdl-9000").ok());
}

TEST(SimLidar, PointsLieOnWorldSurfaces) {
  const World& w = Small().world;
  const Pose pose = Small().route[120].pose;
  LidarConfig lidar = SmallHdl64();
  ScanConfig ideal;
  ideal.ideal = true;
  auto scene = SimScene::Create(w);
  ASSERT_TRUE(scene.ok());
  ASSERT_TRUE((*scene)->Focus(pose.translation().head<2>(), lidar.max_range_m).ok());
  const Scan s = SimulateScan(**scene, pose, lidar, ideal);
  ASSERT_GT(s.cloud.size(), 10000u);
  const Eigen::Vector3f o = pose.translation().cast<float>();
  const Eigen::Matrix3f R = pose.linear().cast<float>();
  size_t checked = 0;
  for (size_t i = 0; i < s.cloud.size(); i += 37) {
    const Eigen::Vector3f p = s.cloud.xyz[i];
    const float r = p.norm();
    EXPECT_GE(r, lidar.min_range_m);
    EXPECT_LE(r, lidar.crop_range_m + 1e-3);
    // Re-cast towards the point: the first surface is at the point's range.
    auto hit = (*scene)->Intersect(o, R * (p / r), 0.1f, 1000.f);
    ASSERT_TRUE(hit.has_value());
    EXPECT_NEAR(hit->t, r, 2e-3f * std::max(1.f, r / 10));
    EXPECT_EQ(hit->info.surface, s.surface[i]);
    ++checked;
  }
  EXPECT_GT(checked, 200u);
  // Road points near the car sit at mount height below the sensor.
  for (size_t i = 0; i < s.cloud.size(); ++i)
    if (s.surface[i] == Surface::kRoad && s.cloud.xyz[i].head<2>().norm() < 8) {
      EXPECT_NEAR(s.cloud.xyz[i].z(), -w.config.mount_height_m, 0.15);
    }
}

TEST(SimLidar, GroundFractionAndDensityArePlausible) {
  auto lidar = LidarPreset("hdl64");
  ASSERT_TRUE(lidar.ok());
  lidar->azimuth_steps = 1024;
  StatsConfig sc;
  sc.elevation_deg = lidar->elevation_deg;
  sc.ground_z_m = -(Small().world.config.mount_height_m - 0.35);
  const ScanStats st = ComputeStats(ScanAt(Small().world, Small().route[180].pose, *lidar, {}).cloud, sc);
  EXPECT_GT(st.ground_fraction, 0.35);
  EXPECT_LT(st.ground_fraction, 0.85);
  EXPECT_GT(st.points, 0.6 * 64 * 1024);  // most rays return in a street
  EXPECT_GT(st.mean_intensity, 0.15);
  EXPECT_LT(st.mean_intensity, 0.5);
}

TEST(SimLidar, DeterministicAndThreadIndependent) {
  const Pose pose = Small().route[60].pose;
  LidarConfig lidar = SmallHdl64();
  ScanConfig a;
  a.seed = 9;
  a.scan_index = 4;
  a.weather.rate = 0.01;
  ScanConfig b = a;
  b.threads = 3;
  const Scan sa = ScanAt(Small().world, pose, lidar, a);
  const Scan sb = ScanAt(Small().world, pose, lidar, b);
  EXPECT_EQ(sa.cloud.xyz, sb.cloud.xyz);
  EXPECT_EQ(sa.cloud.intensity, sb.cloud.intensity);
  EXPECT_EQ(sa.cloud.ring, sb.cloud.ring);
  ScanConfig c = a;
  c.seed = 10;
  const Scan sc = ScanAt(Small().world, pose, lidar, c);
  EXPECT_NE(sa.cloud.xyz, sc.cloud.xyz);
  // Packets and single rays see the same world.
  ScanConfig one = a;
  one.packet = 1;
  // (edge-on hits may resolve differently, so allow a few rays of slack).
  EXPECT_NEAR(static_cast<double>(ScanAt(Small().world, pose, lidar, one).cloud.size()),
              static_cast<double>(sa.cloud.size()), 0.005 * sa.cloud.size());
}

// A walk through alleys and courtyards with a carried, tilted sensor.
TEST(SimSmallSpaces, AlleysAndCourtyardsCloseAroundAWalk) {
  const SimPlatform handheld = SimPlatformPreset("handheld").value();
  GeneratedRouteConfig g = handheld.route;
  g.seed = 5;
  g.length_m = 250;
  const auto walk = GenerateRoute(g);
  WorldConfig wc = handheld.world;
  wc.seed = 21;
  auto w = BuildWorld(ResampleByDistance(walk, 1.0), wc);
  ASSERT_TRUE(w.ok()) << w.error();
  EXPECT_EQ(w->Count(ObjectKind::kCar), 0u);
  EXPECT_GT(w->Count(ObjectKind::kBuilding), 10u);
  EXPECT_GT(w->Count(ObjectKind::kClutter), 10u);
  std::set<BlockStyle> styles;
  for (const auto& b : w->blocks) styles.insert(b.style);
  for (BlockStyle st : styles) EXPECT_TRUE(st == BlockStyle::kAlley || st == BlockStyle::kCourtyard);
  double nearest_building = 1e9;
  for (const auto& o : w->objects) {
    const double d = w->route.Query(o.base.head<2>().cast<double>(), 100).distance;
    EXPECT_LT(d, wc.object_corridor_m + 1);
    if (o.kind == ObjectKind::kBuilding) nearest_building = std::min(nearest_building, d - o.size.y() / 2);
  }
  EXPECT_LT(nearest_building, 4.0) << "alleys put walls a few metres from the path";

  const CarryConfig& carry = handheld.carry;  // pitch 15 +- 6, roll 4, yaw sway 5 degrees
  const auto carried = Carry(walk, carry);
  ASSERT_EQ(carried.size(), walk.size());
  double min_tilt = 90, max_tilt = 0;
  for (size_t i = 0; i < walk.size(); ++i) {
    EXPECT_LT((carried[i].pose.translation() - walk[i].pose.translation()).head<2>().norm(), 1e-9);
    const double tilt = std::acos(std::clamp((carried[i].pose.linear() * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0)) *
                        180 / M_PI;
    min_tilt = std::min(min_tilt, tilt), max_tilt = std::max(max_tilt, tilt);
  }
  EXPECT_GT(min_tilt, 5.0);  // never level
  for (size_t i = 0; i < walk.size(); ++i) {
    // Pitched down ahead (15 +- 6 degrees), heading within the yaw sway of the route's.
    const Eigen::Vector3d fwd = carried[i].pose.linear() * Eigen::Vector3d::UnitX();
    const Eigen::Vector3d route_fwd = walk[i].pose.linear() * Eigen::Vector3d::UnitX();
    EXPECT_LT(fwd.z(), -std::sin(5.0 * M_PI / 180)) << i;
    const double dyaw = std::remainder(std::atan2(fwd.y(), fwd.x()) - std::atan2(route_fwd.y(), route_fwd.x()), 2 * M_PI);
    EXPECT_LT(std::abs(dyaw) * 180 / M_PI, carry.yaw_sway_deg + 2.0) << i;
  }
  EXPECT_LT(max_tilt, 30.0);
  EXPECT_GT(max_tilt - min_tilt, 6.0);  // and swaying

  // The sensor: a 32-beam unit with 60 degrees blocked behind and a 20 m crop.
  auto lidar = LidarPreset("xt32");
  ASSERT_TRUE(lidar.ok());
  lidar->azimuth_steps = 720;
  lidar->fov_deg = handheld.fov_deg;
  lidar->crop_range_m = handheld.crop_range_m;
  const Pose pose = carried[carried.size() / 2].pose;
  const Scan s = ScanAt(*w, pose, *lidar, {});
  ASSERT_GT(s.cloud.size(), 5000u);
  std::vector<float> ranges;
  for (const auto& p : s.cloud.xyz) {
    EXPECT_LE(std::abs(std::atan2(p.y(), p.x())), 150.5 * M_PI / 180) << "a return from the blocked sector";
    EXPECT_LE(p.norm(), 20.f + 1e-3f);
    ranges.push_back(p.norm());
  }
  std::nth_element(ranges.begin(), ranges.begin() + ranges.size() / 2, ranges.end());
  EXPECT_LT(ranges[ranges.size() / 2], 12.f) << "small spaces: most returns are near";
  // The ground the scan sees is tilted as the sensor is.
  LevelingConfig lc;
  lc.max_tilt_deg = 40;
  const GroundEstimate ground = EstimateGround(s.cloud, lc);
  ASSERT_TRUE(ground.found) << ground.why_not;
  const double truth_tilt =
      std::acos(std::clamp((pose.linear() * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0)) * 180 / M_PI;
  EXPECT_NEAR(ground.tilt_deg, truth_tilt, 3.0);
  EXPECT_NEAR(ground.height_m, wc.mount_height_m, 0.3);
}

TEST(SimSession, ChangesKeepBuildingsAndMoveCars) {
  const World& base = Small().world;
  const World changed = ApplyChanges(base, DefaultChanges(1), 77);
  auto by_id = [](const World& w, ObjectKind k) {
    std::map<uint32_t, WorldObject> m;
    for (const auto& o : w.objects)
      if (o.kind == k) m[o.id] = o;
    return m;
  };
  EXPECT_EQ(by_id(base, ObjectKind::kBuilding), by_id(changed, ObjectKind::kBuilding));
  EXPECT_EQ(by_id(base, ObjectKind::kWall), by_id(changed, ObjectKind::kWall));
  const auto cars0 = by_id(base, ObjectKind::kCar), cars1 = by_id(changed, ObjectKind::kCar);
  size_t kept = 0;
  for (const auto& [id, o] : cars0) kept += cars1.count(id);
  EXPECT_LT(kept, cars0.size() * 3 / 4);
  EXPECT_GT(kept, 0u);
  // Same seed, same changes; session 0 changes nothing.
  EXPECT_EQ(ApplyChanges(base, DefaultChanges(1), 77).objects, changed.objects);
  EXPECT_EQ(ApplyChanges(base, DefaultChanges(0), 77).objects, base.objects);

  // Scans from one pose: buildings seen in both, car points differ.
  const Pose pose = Small().route[100].pose;
  LidarConfig lidar = SmallHdl64();
  ScanConfig sc;
  const Scan s0 = ScanAt(base, pose, lidar, sc), s1 = ScanAt(changed, pose, lidar, sc);
  auto count = [](const Scan& s, Surface k) { return std::count(s.surface.begin(), s.surface.end(), k); };
  EXPECT_GT(count(s0, Surface::kBuilding), 100);
  EXPECT_NEAR(count(s1, Surface::kBuilding), count(s0, Surface::kBuilding), 0.2 * count(s0, Surface::kBuilding));
  std::set<uint32_t> cars_seen0, cars_seen1;
  for (size_t i = 0; i < s0.surface.size(); ++i)
    if (s0.surface[i] == Surface::kCar) cars_seen0.insert(s0.object_id[i]);
  for (size_t i = 0; i < s1.surface.size(); ++i)
    if (s1.surface[i] == Surface::kCar) cars_seen1.insert(s1.object_id[i]);
  EXPECT_NE(cars_seen0, cars_seen1);
}

TEST(SimSession, KittiLayoutReadsBackAndIsReproducible) {
  const auto& f = Small();
  ScanSelectConfig sel;
  sel.every_m = 20;
  sel.max_distance_m = 60;
  auto idx = SelectScans(f.route, sel);
  ASSERT_TRUE(idx.ok());
  SessionConfig cfg;
  cfg.lidar = SmallHdl64();
  cfg.scan.seed = 5;
  cfg.write_labels = true;
  test::TempDir d1, d2, d3;
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, cfg, d1.path().string()).ok());
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, cfg, d2.path().string()).ok());
  cfg.scan.seed = 6;
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, cfg, d3.path().string()).ok());

  auto poses = ReadKittiPoses((d1.path() / "poses.txt").string());
  ASSERT_TRUE(poses.ok()) << poses.error();
  ASSERT_EQ(poses->size(), idx->size());
  for (size_t k = 0; k < idx->size(); ++k) {
    EXPECT_TRUE(poses->at(k).isApprox(f.route[(*idx)[k]].pose, 1e-6));
    const auto name = KittiScanName(k);
    auto cloud = ReadKittiBin((d1.path() / "velodyne" / name).string());
    ASSERT_TRUE(cloud.ok()) << cloud.error();
    EXPECT_GT(cloud->size(), 10000u);
    EXPECT_EQ(std::filesystem::file_size(d1.path() / "labels" / (name.substr(0, 6) + ".label")), cloud->size() * 4);
    const std::string a = ReadAll(d1.path() / "velodyne" / name);
    EXPECT_EQ(a, ReadAll(d2.path() / "velodyne" / name));  // same seed, same bytes
    EXPECT_NE(a, ReadAll(d3.path() / "velodyne" / name));  // other seed, other noise
  }
  const std::string calib = ReadAll(d1.path() / "calib.txt");
  EXPECT_NE(calib.find("Tr: 1.000000000000e+00 0.000000000000e+00"), std::string::npos);
  std::ifstream times(d1.path() / "times.txt");
  size_t lines = 0;
  for (std::string l; std::getline(times, l);) lines += !l.empty();
  EXPECT_EQ(lines, idx->size());
}

TEST(SimRealism, StatsOfAKnownCloud) {
  PointCloud c;
  c.push_back({3, 0, -1.7f}, 0.05f);  // ground, 0-5 m
  c.push_back({15, 0, 1}, 0.35f);     // 10-20 m
  c.push_back({0, 50, 0}, 0.95f);     // 40-60 m
  StatsConfig sc;
  sc.elevation_deg = {2, 0, -30};
  const ScanStats s = ComputeStats(c, sc);
  EXPECT_EQ(s.points, 3);
  EXPECT_NEAR(s.ground_fraction, 1.0 / 3, 1e-9);
  EXPECT_NEAR(s.range_fraction[0], 1.0 / 3, 1e-9);
  EXPECT_NEAR(s.range_fraction[2], 1.0 / 3, 1e-9);
  EXPECT_NEAR(s.range_fraction[5], 1.0 / 3, 1e-9);
  EXPECT_NEAR(s.intensity_fraction[9], 1.0 / 3, 1e-9);
  EXPECT_EQ(s.ring_points[2], 1);  // -29.5 deg
  EXPECT_EQ(s.ring_points[0], 1);  // +3.8 deg -> top beam
}

}  // namespace
}  // namespace cairn::sim
