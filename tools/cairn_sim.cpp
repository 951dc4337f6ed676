// cairn-sim: simulated LiDAR drives through a procedural world, written in
// KITTI odometry layout, and a realism check against real KITTI scans.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include "io/kitti.h"
#include "sim/camera.h"
#include "sim/lidar.h"
#include "sim/platform.h"
#include "sim/random.h"
#include "sim/realism.h"
#include "sim/route.h"
#include "sim/session.h"
#include "sim/world.h"

namespace {

using namespace cairn;
using namespace cairn::sim;

int Fail(const std::string& message) {
  std::fprintf(stderr, "cairn-sim: error: %s\n", message.c_str());
  return 1;
}

// Progress line on stderr: done/total, rate and ETA, at most twice a second.
class Progress {
 public:
  explicit Progress(std::string what) : what_(std::move(what)), start_(Clock::now()), last_(start_) {}
  void operator()(size_t done, size_t total) {
    const auto now = Clock::now();
    if (done != total && now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double rate = s > 0 ? done / s : 0.0;
    std::fprintf(stderr, "\r%s %zu/%zu  %.1f scans/s  ETA %.0f s   ", what_.c_str(), done, total, rate,
                 rate > 0 ? (total - done) / rate : 0.0);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string what_;
  Clock::time_point start_, last_;
};

struct RouteArgs {
  std::string route_csv;    // Boreas CSV of the drive
  std::string origin_csv;   // map origin (first pose); default: route
  std::string world_csv;    // route the world is built around; default: origin csv
  double generate_m = 0.0;  // > 0: generated route of this length instead of a CSV
  double bend_deg = 0.0;    // generated route: streets bend up to this much per ~25 m
  double lateral_m = 0.0;   // drive this far left (+) or right (-) of the route: another lane
  bool reverse = false;     // drive the route in the opposite direction
  GeneratedRouteConfig generated;  // the platform's street grid, speed and turns
  CarryConfig carry;               // the platform's mount tilt and sway
  double world_step_m = 2.0;       // resampling of the line the world is built around (WorldConfig::route_step_m)
};

// The driven route from the loaded one; the world stays built around the original line.
std::vector<StampedPose> Drive(std::vector<StampedPose> route, const RouteArgs& a) {
  if (a.lateral_m != 0.0) route = ShiftLaterally(std::move(route), a.lateral_m);
  if (a.reverse) route = Reversed(route);
  return Carry(std::move(route), a.carry);  // all zero (a car): the poses unchanged
}

struct Loaded {
  std::vector<StampedPose> route;  // map frame
  std::vector<Eigen::Vector3d> world_line;
};

Result<Loaded> LoadRoutes(const RouteArgs& a, uint64_t seed) {
  Loaded out;
  if (a.generate_m > 0) {
    GeneratedRouteConfig g = a.generated;
    g.seed = seed;
    g.length_m = a.generate_m;
    g.bend_deg = a.bend_deg;
    out.route = GenerateRoute(g);
    out.world_line = ResampleByDistance(out.route, a.world_step_m);
    out.route = Drive(std::move(out.route), a);
    return out;
  }
  if (a.route_csv.empty()) return MakeError("give --route <lidar_poses.csv> or --generate-route <metres>");
  const std::string origin_csv = a.origin_csv.empty() ? a.route_csv : a.origin_csv;
  auto origin = OriginFromBoreasCsv(origin_csv);
  if (!origin) return MakeError(origin.error());
  auto route = LoadBoreasRoute(a.route_csv, *origin);
  if (!route) return MakeError(route.error());
  out.route = std::move(*route);
  const std::string world_csv = a.world_csv.empty() ? origin_csv : a.world_csv;
  if (world_csv == a.route_csv) {
    out.world_line = ResampleByDistance(out.route, a.world_step_m);
  } else {
    auto world_route = LoadBoreasRoute(world_csv, *origin);
    if (!world_route) return MakeError(world_route.error());
    out.world_line = ResampleByDistance(*world_route, a.world_step_m);
  }
  out.route = Drive(std::move(out.route), a);
  return out;
}

void AddRouteOptions(CLI::App* app, RouteArgs& a) {
  app->add_option("--route", a.route_csv, "Boreas applanix/lidar_poses.csv of the drive")->check(CLI::ExistingFile);
  app->add_option("--origin-from", a.origin_csv, "CSV whose first pose is the map origin (default: --route)")
      ->check(CLI::ExistingFile);
  app->add_option("--world-route", a.world_csv,
                  "CSV the world is built around (default: --origin-from), so every session sees one world")
      ->check(CLI::ExistingFile);
  app->add_option("--generate-route", a.generate_m, "drive a generated street-grid route of this many metres");
  app->add_option("--bend-deg", a.bend_deg,
                  "generated route: streets bend, each ~25 m piece by up to this many degrees (0: straight grid)")
      ->check(CLI::Range(0.0, 45.0));
  app->add_option("--lateral-offset-m", a.lateral_m,
                  "drive this far left (+) or right (-) of the route, another lane (road half width 5.5 m)");
  app->add_flag("--reverse", a.reverse, "drive the route in the opposite direction");
  app->add_option("--attitude-deg", a.carry.attitude_deg,
                  "generated route: the vehicle rolls and pitches slowly by about this much (camber, grade, "
                  "suspension; 1.5 is what the Boreas drives log), its own waves per session")
      ->check(CLI::Range(0.0, 10.0));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cairn-sim: LiDAR world simulator (KITTI layout output)"};
  app.require_subcommand(1);

  // ---------------------------------------------------------------- generate
  auto* gen = app.add_subcommand("generate", "simulate one session along a route into a KITTI-layout folder");
  RouteArgs ga;
  AddRouteOptions(gen, ga);
  std::string preset = "hdl64", out_dir;
  uint64_t seed = 7;
  int session_index = 0, threads = 1;
  ScanSelectConfig sel;
  sel.every_m = 1.0;
  WorldConfig wc;
  double weather = -1.0;
  SessionChanges ch_override;
  double cars_moved = -1, cars_removed = -1, cars_added = -1, foliage = -1, clutter = -1;
  bool labels = false;
  bool camera = false, camera_depth = false;
  int cam_every = 1;
  bool cam_rear = false;
  CameraConfig cam_cfg;
  std::string lighting, image_format = "png";
  gen->add_option("--preset", preset, "LiDAR preset: hdl64, os1-64, os2-128, vlp16, xt32")->capture_default_str();
  std::string platform = "car";
  gen->add_option("--platform", platform,
                  "car; robot or handheld: small spaces (alleys, courtyards) on a generated walk, the sensor tilted "
                  "and swaying, ranges cropped at 20 m")
      ->capture_default_str();
  gen->add_option("--seed", seed, "world and session seed")->capture_default_str();
  gen->add_option("--session-index", session_index, "0: base world; >0: revisit with changes")->capture_default_str();
  gen->add_option("--every-m", sel.every_m, "one scan per this much travel (0: use --every-s)")->capture_default_str();
  gen->add_option("--every-s", sel.every_s, "one scan per this many seconds (with --every-m 0)");
  gen->add_option("--start-m", sel.start_m, "skip this much travel first");
  gen->add_option("--max-distance-m", sel.max_distance_m, "simulate only this much travel (0: all)");
  gen->add_option("--max-scans", sel.max_scans, "stop after this many scans (0: all)");
  gen->add_option("--mount-height", wc.mount_height_m, "sensor height above the ground [m]")->capture_default_str();
  gen->add_option("--block-templates", wc.block_templates,
                  "distinct block layouts the world repeats (fewer: more look-alike places per km)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  gen->add_option("--weather", weather, "spurious near returns per ray (rain/snow), default 0 / 0.002 for revisits");
  gen->add_option("--cars-moved", cars_moved, "fraction of parked cars moved (default by session)");
  gen->add_option("--cars-removed", cars_removed, "fraction of parked cars removed");
  gen->add_option("--cars-added", cars_added, "new parked cars, fraction of existing");
  gen->add_option("--foliage", foliage, "fraction of trees/hedges changed");
  gen->add_option("--clutter", clutter, "fraction of clutter removed/added");
  gen->add_option("--threads", threads, "ray-casting threads (output does not depend on it)")->capture_default_str();
  gen->add_flag("--labels", labels, "also write labels/NNNNNN.label (SemanticKITTI class | object id << 16)");
  gen->add_flag("--camera", camera,
                "also render a pinhole camera beside the LiDAR: image_2/NNNNNN.png, KITTI calib.txt (P0..P3, Tr) "
                "and camera poses in poses.txt");
  gen->add_option("--camera-width", cam_cfg.width, "camera image width [px]")->capture_default_str();
  gen->add_option("--camera-height", cam_cfg.height, "camera image height [px]")->capture_default_str();
  gen->add_option("--camera-hfov-deg", cam_cfg.hfov_deg, "camera horizontal field of view [deg]")
      ->capture_default_str();
  gen->add_option("--lighting", lighting,
                  "camera lighting: day, dusk, overcast (default: day for session 0, "
                  "then dusk and overcast in turn), jittered per session");
  gen->add_option("--image-format", image_format, "camera image files: png (after a JPEG round trip) or jpg")
      ->capture_default_str()
      ->check(CLI::IsMember({"png", "jpg"}));
  gen->add_flag("--camera-rear", cam_rear,
                "with --camera: also a camera looking back, image_rear/ + calib_rear.txt (mapping sessions: "
                "keyframes for vehicles driving either way)");
  gen->add_option("--camera-every", cam_every, "with --camera: render every Nth scan only")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  gen->add_flag("--camera-depth", camera_depth, "with --camera: also depth_2/NNNNNN.png (16-bit millimetres)");
  gen->add_option("--out", out_dir, "output folder")->required();

  // ----------------------------------------------------------------- realism
  auto* real = app.add_subcommand("realism", "compare simulated HDL-64E scans with real KITTI scans");
  RouteArgs ra;
  AddRouteOptions(real, ra);
  std::string kitti_dir;
  int n_scans = 8;
  double spacing_m = 60.0;
  real->add_option("--kitti", kitti_dir, "folder with KITTI 000720.bin and 001500.bin")
      ->required()
      ->check(CLI::ExistingDirectory);
  real->add_option("--seed", seed, "world seed")->capture_default_str();
  real->add_option("--scans", n_scans, "simulated scans to average")->capture_default_str();
  real->add_option("--spacing-m", spacing_m, "travel between simulated scans")->capture_default_str();
  real->add_option("--threads", threads, "ray-casting threads")->capture_default_str();

  CLI11_PARSE(app, argc, argv);

  if (gen->parsed()) {
    auto preset_cfg = LidarPreset(preset);
    if (!preset_cfg) return Fail(preset_cfg.error());
    if (session_index < 0) return Fail("--session-index must be >= 0");
    if (threads < 1) return Fail("--threads must be >= 1");
    auto plat = SimPlatformPreset(platform);
    if (!plat) return Fail(plat.error());
    if (plat->world.small_spaces) {
      if (ga.generate_m <= 0) return Fail("--platform " + platform + " walks a generated route: give --generate-route");
      WorldConfig small = plat->world;
      if (gen->count("--mount-height")) small.mount_height_m = wc.mount_height_m;
      if (gen->count("--block-templates")) small.block_templates = wc.block_templates;
      wc = small;
      const double bend = ga.bend_deg;
      ga.generated = plat->route;
      if (gen->count("--bend-deg")) ga.generated.bend_deg = bend;
      ga.bend_deg = ga.generated.bend_deg;
      ga.carry = plat->carry;
      ga.carry.seed = Hash(seed, 0xc0a7ull, session_index);  // each session walks with its own gait
      preset_cfg->fov_deg = plat->fov_deg;
      if (plat->crop_range_m > 0) preset_cfg->crop_range_m = plat->crop_range_m;
    }
    if (ga.carry.attitude_deg > 0 && ga.generate_m <= 0)
      return Fail("--attitude-deg needs --generate-route (a Boreas route logs its own roll and pitch)");
    if (!plat->world.small_spaces && ga.carry.attitude_deg > 0)
      ga.carry.seed = Hash(seed, 0xa771ull, session_index);  // each drive rolls and pitches its own way
    ga.world_step_m = wc.route_step_m;
    // Parked cars start ~2 m inside the curb; a footpath has only itself.
    const double free_m = wc.road_half_width_m - (wc.small_spaces ? 0.4 : 2.0);
    if (std::abs(ga.lateral_m) > free_m)
      return Fail("--lateral-offset-m must be within +-" + std::to_string(free_m) + " m, the free path beside the route");
    auto loaded = LoadRoutes(ga, seed);
    if (!loaded) return Fail(loaded.error());
    auto selected = SelectScans(loaded->route, sel);
    if (!selected) return Fail(selected.error());
    if (selected->empty()) return Fail("no scans selected: the window is empty");
    wc.seed = seed;
    auto base = BuildWorld(loaded->world_line, wc);
    if (!base) return Fail(base.error());
    SessionChanges ch = DefaultChanges(session_index);
    auto over = [](double v, double& dst) {
      if (v >= 0) dst = v;
    };
    over(cars_moved, ch.cars_moved);
    over(cars_removed, ch.cars_removed);
    over(cars_added, ch.cars_added);
    over(foliage, ch.foliage);
    over(clutter, ch.clutter);
    const World world = ApplyChanges(*base, ch, Hash(seed, 0x5e55ull, session_index));
    SessionConfig sc;
    sc.lidar = *preset_cfg;
    sc.scan.seed = Hash(seed, 0x9015eull, session_index);
    sc.scan.threads = threads;
    sc.scan.weather.rate = weather >= 0 ? weather : (session_index > 0 ? 0.002 : 0.0);
    sc.write_labels = labels;
    for (const char* opt : {"--camera-width", "--camera-height", "--camera-hfov-deg", "--lighting", "--image-format",
                            "--camera-depth", "--camera-every", "--camera-rear"})
      if (gen->count(opt) && !camera) return Fail(std::string(opt) + " needs --camera");
    if (camera) {
      if (lighting.empty()) lighting = session_index == 0 ? "day" : session_index % 2 == 1 ? "dusk" : "overcast";
      auto look = CameraLookPreset(lighting);
      if (!look) return Fail(look.error());
      Status st = CheckCameraConfig(cam_cfg);
      if (!st.ok()) return Fail(st.error());
      sc.camera = cam_cfg;
      sc.look = JitterLook(*look, Hash(seed, 0x1167ull, session_index));
      sc.image_format = image_format;
      sc.write_depth = camera_depth;
      sc.camera_every = cam_every;
      sc.camera_rear = cam_rear;
    }
    std::fprintf(stderr,
                 "cairn-sim: world %.0f m of route, %zu buildings, %zu trees, %zu cars, %zu objects; "
                 "session %d, %s, %zu scans -> %s\n",
                 world.route.length(), world.Count(ObjectKind::kBuilding), world.Count(ObjectKind::kTree),
                 world.Count(ObjectKind::kCar), world.objects.size(), session_index, preset.c_str(), selected->size(),
                 out_dir.c_str());
    if (camera)
      std::fprintf(stderr, "cairn-sim: camera %dx%d, %.0f deg, lighting %s (sun az %.0f el %.0f deg), %s\n",
                   cam_cfg.width, cam_cfg.height, cam_cfg.hfov_deg, lighting.c_str(), sc.look.sun_azimuth_deg,
                   sc.look.sun_elevation_deg, image_format.c_str());
    Progress progress(camera ? "scans+images" : "scans");
    Status st =
        WriteKittiSequence(world, loaded->route, *selected, sc, out_dir, [&](size_t d, size_t t) { progress(d, t); });
    if (!st.ok()) return Fail(st.error());
    return 0;
  }

  // realism
  if (n_scans < 1) return Fail("--scans must be >= 1");
  auto lidar = LidarPreset("hdl64");
  if (!lidar) return Fail(lidar.error());
  StatsConfig stats_cfg;
  stats_cfg.elevation_deg = lidar->elevation_deg;
  std::vector<std::pair<std::string, ScanStats>> cols;
  for (const char* name : {"000720", "001500"}) {
    const std::string path = (std::filesystem::path(kitti_dir) / (std::string(name) + ".bin")).string();
    auto cloud = ReadKittiBin(path);
    if (!cloud) return Fail(cloud.error());
    cols.push_back({std::string("KITTI ") + name, ComputeStats(*cloud, stats_cfg)});
  }
  if (ra.route_csv.empty() && ra.generate_m <= 0) ra.generate_m = spacing_m * (n_scans + 1) + 100;
  auto loaded = LoadRoutes(ra, seed);
  if (!loaded) return Fail(loaded.error());
  ScanSelectConfig rs;
  rs.every_m = spacing_m;
  rs.start_m = 50.0;
  rs.max_scans = static_cast<size_t>(n_scans);
  auto selected = SelectScans(loaded->route, rs);
  if (!selected) return Fail(selected.error());
  WorldConfig rwc;
  rwc.seed = seed;
  rwc.mount_height_m = 1.73;  // KITTI's Velodyne height
  auto world = BuildWorld(loaded->world_line, rwc);
  if (!world) return Fail(world.error());
  auto scene = SimScene::Create(*world);
  if (!scene) return Fail(scene.error());
  std::vector<ScanStats> sim;
  Progress progress("realism scans");
  for (size_t k = 0; k < selected->size(); ++k) {
    const Pose& pose = loaded->route[(*selected)[k]].pose;
    Status st = (*scene)->Focus(pose.translation().head<2>(), lidar->crop_range_m);
    if (!st.ok()) return Fail(st.error());
    ScanConfig sc;
    sc.seed = Hash(seed, 0x9015eull, 0);
    sc.scan_index = (*selected)[k];
    sc.threads = threads;
    sim.push_back(ComputeStats(SimulateScan(**scene, pose, *lidar, sc).cloud, stats_cfg));
    progress(k + 1, selected->size());
  }
  cols.push_back({"sim HDL-64E", Average(sim)});
  std::printf("Simulated HDL-64E (mean of %zu scans, seed %llu) vs real KITTI seq 08 scans\n\n%s", sim.size(),
              static_cast<unsigned long long>(seed), FormatStatsTable(cols).c_str());
  return 0;
}
