// Simulator throughput: scans/s of 64 x 2048 rays on one core, by Embree
// packet width, plus tile meshing and scene rebuild costs.
#include <benchmark/benchmark.h>

#include "sim/lidar.h"
#include "sim/route.h"
#include "sim/world.h"

namespace {

using namespace cairn::sim;

struct Setup {
  std::vector<cairn::StampedPose> route;
  World world;
};

const Setup& Get() {
  static const Setup s = [] {
    Setup x;
    GeneratedRouteConfig g;
    g.seed = 2;
    g.length_m = 1200;
    x.route = GenerateRoute(g);
    x.world = std::move(*BuildWorld(ResampleByDistance(x.route, 2.0), WorldConfig{}));
    return x;
  }();
  return s;
}

void BM_Scan64x2048(benchmark::State& state) {
  const Setup& s = Get();
  auto scene = SimScene::Create(s.world).value();
  auto lidar = *LidarPreset("os1-64");  // 64 beams x 2048 columns
  lidar.max_range_m = 120;
  const cairn::Pose pose = s.route[s.route.size() / 2].pose;
  (void)scene->Focus(pose.translation().head<2>(), lidar.max_range_m);
  ScanConfig sc;
  sc.threads = 1;
  sc.packet = static_cast<int>(state.range(0));
  size_t points = 0, scans = 0;
  for (auto _ : state) {
    sc.scan_index = scans++;
    points += SimulateScan(*scene, pose, lidar, sc).cloud.size();
  }
  state.counters["scans/s"] = benchmark::Counter(static_cast<double>(scans), benchmark::Counter::kIsRate);
  state.counters["points/scan"] = static_cast<double>(points) / scans;
  state.counters["triangles"] = static_cast<double>(scene->triangle_count());
  state.SetItemsProcessed(static_cast<int64_t>(scans) * 64 * 2048);
}
BENCHMARK(BM_Scan64x2048)->Arg(1)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();

// Drive: one scan every 2 m including scene rebuilds as tiles come and go.
void BM_Drive64x2048(benchmark::State& state) {
  const Setup& s = Get();
  auto lidar = *LidarPreset("os1-64");
  ScanConfig sc;
  size_t scans = 0;
  for (auto _ : state) {
    auto scene = SimScene::Create(s.world).value();
    for (size_t i = 0; i < s.route.size(); i += 20) {  // 2 m at 10 m/s, 10 Hz
      (void)scene->Focus(s.route[i].pose.translation().head<2>(), lidar.max_range_m);
      sc.scan_index = i;
      benchmark::DoNotOptimize(SimulateScan(*scene, s.route[i].pose, lidar, sc).cloud.size());
      ++scans;
    }
  }
  state.counters["scans/s"] = benchmark::Counter(static_cast<double>(scans), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Drive64x2048)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

void BM_MeshTile(benchmark::State& state) {
  const Setup& s = Get();
  const TileKey key = s.world.TileOf(s.route[s.route.size() / 2].pose.translation().head<2>());
  size_t tris = 0;
  for (auto _ : state) tris = MeshTile(s.world, key).size();
  state.counters["triangles"] = static_cast<double>(tris);
}
BENCHMARK(BM_MeshTile)->Unit(benchmark::kMillisecond);

void BM_BuildWorld8km(benchmark::State& state) {
  GeneratedRouteConfig g;
  g.length_m = 8000;
  const auto line = ResampleByDistance(GenerateRoute(g), 2.0);
  size_t objects = 0;
  for (auto _ : state) objects = BuildWorld(line, WorldConfig{})->objects.size();
  state.counters["objects"] = static_cast<double>(objects);
}
BENCHMARK(BM_BuildWorld8km)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
