// Pose priors on a platform that is not a car, against the simulator's
// ground truth: a hand-held 32-beam unit walked through alleys and
// courtyards, tilted 15 degrees and swaying with the gait, 60 degrees of
// its view blocked by the person carrying it, ranges cropped at 20 m. The
// map is one walk ingested with the handheld profile (through the store, as
// the server loads it); the queries are a revisit of the changed world on
// the other side of the path. A prior flagged reliable must be right.
#include <gtest/gtest.h>

#include <cstdio>

#include "eval/metrics.h"
#include "ingest/ingest.h"
#include "localize/localizer.h"
#include "map/platform.h"
#include "sim/lidar.h"
#include "sim/platform.h"
#include "sim/route.h"
#include "sim/session.h"
#include "sim/world.h"
#include "store/map_store.h"
#include "test_util.h"

namespace cairn {
namespace {

using namespace cairn::sim;

struct Walk {
  SimPlatform platform = SimPlatformPreset("handheld").value();
  std::vector<StampedPose> route;
  World world;
  LidarConfig lidar;
};

Walk MakeWalk() {
  Walk w;
  GeneratedRouteConfig g = w.platform.route;
  g.seed = 9;
  g.length_m = 260;
  w.route = GenerateRoute(g);
  WorldConfig wc = w.platform.world;
  wc.seed = 41;
  auto world = BuildWorld(ResampleByDistance(w.route, wc.route_step_m), wc);
  EXPECT_TRUE(world.ok()) << world.error();
  w.world = std::move(world).value();
  w.lidar = LidarPreset("xt32").value();
  w.lidar.azimuth_steps = 1000;
  w.lidar.fov_deg = w.platform.fov_deg;
  w.lidar.crop_range_m = w.platform.crop_range_m;
  return w;
}

CarryConfig Gait(const Walk& w, uint64_t seed) {
  CarryConfig c = w.platform.carry;
  c.seed = seed;
  return c;
}

struct Sensed {
  PointCloud cloud;
  Pose pose;
  int64_t time_ns;
};

// Scans every `every_m` of travel along `route` through `world`.
std::vector<Sensed> Scans(const World& world, const std::vector<StampedPose>& route, const LidarConfig& lidar,
                          double every_m, uint64_t seed) {
  ScanSelectConfig sel;
  sel.every_m = every_m;
  auto idx = SelectScans(route, sel);
  EXPECT_TRUE(idx.ok());
  auto scene = SimScene::Create(world);
  EXPECT_TRUE(scene.ok());
  std::vector<Sensed> out;
  for (size_t i : *idx) {
    EXPECT_TRUE((*scene)->Focus(route[i].pose.translation().head<2>(), 25.0).ok());
    ScanConfig sc;
    sc.seed = seed;
    sc.scan_index = i;
    out.push_back({SimulateScan(**scene, route[i].pose, lidar, sc).cloud, route[i].pose, route[i].time_ns});
  }
  return out;
}

TEST(HandheldPlatform, ReliablePriorsAreRightInSmallSpaces) {
  const Walk walk = MakeWalk();
  const PlatformProfile handheld = PlatformPreset("handheld").value();
  const PlaceConfig place;

  // The map: the first walk through the submap builder with the handheld profile, into a store.
  test::TempDir dir;
  auto store = OpenSqliteStore({dir.file("map.db"), /*durable=*/false});
  ASSERT_TRUE(store.ok()) << store.error();
  ASSERT_TRUE((*store)->CreateSession({"walk", "walk", "xt32"}).ok());
  SubmapBuilder builder(SubmapBuilderConfigFor(handheld));
  std::vector<SubmapRecord> records;
  auto take = [&](const std::vector<BuiltSubmap>& built) {
    for (const auto& b : built) {
      auto rec = MakeSubmapRecord(b, "walk", {}, &place);
      ASSERT_TRUE(rec.ok()) << rec.error();
      records.push_back(std::move(rec).value());
    }
  };
  for (const auto& s : Scans(walk.world, Carry(walk.route, Gait(walk, 1)), walk.lidar, 1.0, 11))
    take(builder.Add(s.cloud, s.pose, s.time_ns));
  take(builder.Finish());
  ASSERT_GT(records.size(), 30u);
  ASSERT_TRUE((*store)->PutSubmaps(records).ok());
  ASSERT_TRUE((*store)->CommitSession("walk").ok());
  auto map = LoadPlaceMap(**store, place);
  ASSERT_TRUE(map.ok()) << map.error();

  // The revisit: the world changed, the walk 0.6 m to the side, another gait.
  const World changed = ApplyChanges(walk.world, DefaultChanges(1), 77);
  const auto revisit = Carry(ShiftLaterally(walk.route, 0.6), Gait(walk, 2));
  QueryOptions options;
  options.platform = handheld;
  size_t queries = 0, right_place = 0, reliable = 0, reliable_wrong = 0, nees_within = 0;
  for (const auto& s : Scans(changed, revisit, walk.lidar, 8.0, 22)) {
    auto qf = ComputeQueryFeatures(s.cloud, place, true, false, handheld);
    ASSERT_TRUE(qf.ok()) << qf.error();
    auto r = LocalizeFeatures(**map, *qf, options);
    ASSERT_TRUE(r.ok()) << r.error();
    ++queries;
    if (r->candidates.empty()) continue;
    const Pose origin = (*map)->submap(r->candidates[0].label).meta.origin;
    right_place += (origin.translation() - s.pose.translation()).head<2>().norm() <= 25.0;
    if (!r->prior.reliable) continue;
    ++reliable;
    const auto e = eval::ComputePoseError(r->prior.pose, s.pose);
    const bool wrong = e.translation_m > 1.0 || e.rotation_deg > 5.0;
    reliable_wrong += wrong;
    if (!wrong) nees_within += eval::Nees(r->prior.pose, r->prior.covariance, s.pose) <= eval::kNeesBound95;
    EXPECT_FALSE(wrong) << "a reliable prior is off by " << e.translation_m << " m, " << e.rotation_deg
                        << " deg against submap " << r->prior.submap_id;
  }
  std::printf("handheld: %zu queries, top-1 within 25 m %zu, reliable %zu, reliable and wrong %zu, NEES within %zu\n",
              queries, right_place, reliable, reliable_wrong, nees_within);
  RecordProperty("reliable", std::to_string(reliable));
  RecordProperty("queries", std::to_string(queries));
  // Measured 25 of 34 and 18 of 34: Scan Context sees 20 m scans through
  // rings made for 80 m, and the alleys repeat four layouts.
  EXPECT_GE(queries, 25u);
  EXPECT_GE(right_place * 2, queries) << "retrieval in small spaces";
  EXPECT_GE(reliable * 3, queries) << "coverage: a third of the priors or more are usable";
  // The covariance is honest: the handheld profile's inflation was chosen on
  // this world at one query per 2 m; here every 8 m, 80% of the right ones.
  EXPECT_GE(nees_within * 5, (reliable - reliable_wrong) * 4) << "NEES within the chi2(6) 95% bound";
}

}  // namespace
}  // namespace cairn
