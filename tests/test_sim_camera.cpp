// Simulated camera: geometry against the LiDAR, determinism, lighting,
// texture detail, look-alike templates and the KITTI layout with images.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "io/kitti.h"
#include "sim/camera.h"
#include "sim/lidar.h"
#include "sim/route.h"
#include "sim/session.h"
#include "sim/world.h"
#include "support/sim_world.h"
#include "test_util.h"

namespace cairn::sim {
namespace {

using test_support::Small;

CameraConfig SmallCamera() {
  CameraConfig c;
  c.width = 640;
  c.height = 480;
  return c;
}

std::unique_ptr<SimScene> SceneAt(const World& world, const Pose& pose, double radius) {
  auto scene = SimScene::Create(world);
  EXPECT_TRUE(scene.ok());
  EXPECT_TRUE((*scene)->Focus(pose.translation().head<2>(), radius).ok());
  return std::move(*scene);
}

CameraLook Look(const std::string& name) {
  auto l = CameraLookPreset(name);
  EXPECT_TRUE(l.ok()) << l.error();
  return *l;
}

std::string ReadAll(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

float Grey(const CameraImage& img, int u, int v) {
  const uint8_t* p = img.pixel(u, v);
  return 0.299f * p[0] + 0.587f * p[1] + 0.114f * p[2];
}

TEST(SimCamera, MountAndIntrinsics) {
  const CameraConfig c;
  EXPECT_TRUE(CheckCameraConfig(c).ok());
  const Eigen::Matrix3d k = CameraIntrinsics(c);
  EXPECT_NEAR(k(0, 0), 640.0, 1e-9);  // 90 deg over 1280 px
  EXPECT_EQ(k(0, 0), k(1, 1));
  EXPECT_NEAR(k(0, 2), 639.5, 1e-12);
  EXPECT_NEAR(k(1, 2), 479.5, 1e-12);
  // The optical axis looks forward and 5 deg down; image right is the sensor's right (-y).
  const Eigen::Vector3d axis = c.camera_in_sensor.linear().col(2);
  EXPECT_NEAR(axis.x(), std::cos(5 * M_PI / 180), 1e-9);
  EXPECT_NEAR(axis.z(), -std::sin(5 * M_PI / 180), 1e-9);
  EXPECT_NEAR(c.camera_in_sensor.linear().col(0).dot(-Eigen::Vector3d::UnitY()), 1.0, 1e-9);
  EXPECT_TRUE(c.camera_in_sensor.translation().isApprox(Eigen::Vector3d(0.25, 0, -0.3)));
  EXPECT_TRUE((VeloToCamera(c) * c.camera_in_sensor).isApprox(Pose::Identity(), 1e-12));
  CameraConfig bad = c;
  bad.hfov_deg = 0;
  EXPECT_FALSE(CheckCameraConfig(bad).ok());
  EXPECT_FALSE(CameraLookPreset("noon").ok());
}

TEST(SimCamera, RenderedDepthMatchesTheLidarScan) {
  const auto& f = Small();
  const Pose pose = f.route[100].pose;
  const CameraConfig cam = SmallCamera();
  const auto scene = SceneAt(f.world, pose, cam.far_m);
  auto lidar = LidarPreset("hdl64");
  ASSERT_TRUE(lidar.ok());
  lidar->azimuth_steps = 1024;
  ScanConfig sc;
  sc.ideal = true;  // exact ranges: the check is of geometry, not of noise
  const Scan scan = SimulateScan(*scene, pose, *lidar, sc);
  const CameraImage img = RenderCamera(*scene, pose, cam, Look("day"), 1, 2);

  const Pose to_cam = VeloToCamera(cam);
  const Eigen::Matrix3d k = CameraIntrinsics(cam);
  size_t checked = 0, close = 0;
  for (size_t i = 0; i < scan.cloud.size(); ++i) {
    const Eigen::Vector3d q = to_cam * scan.cloud.xyz[i].cast<double>();
    if (q.z() < 1.0) continue;
    const double u = k(0, 0) * q.x() / q.z() + k(0, 2), v = k(1, 1) * q.y() / q.z() + k(1, 2);
    const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
    if (u0 < 0 || v0 < 0 || u0 + 1 >= img.width || v0 + 1 >= img.height) continue;
    // Bilinear depth where the four pixels around the projection agree (no depth edge).
    const float d00 = img.depth(u0, v0), d10 = img.depth(u0 + 1, v0), d01 = img.depth(u0, v0 + 1),
                d11 = img.depth(u0 + 1, v0 + 1);
    const float lo = std::min({d00, d10, d01, d11}), hi = std::max({d00, d10, d01, d11});
    if (lo <= 0.f || hi - lo > 0.05f * lo) continue;
    const double a = u - u0, b = v - v0;
    const double d = (d00 * (1 - a) + d10 * a) * (1 - b) + (d01 * (1 - a) + d11 * a) * b;
    ++checked;
    close += std::abs(d - q.z()) < 0.03 + 0.002 * q.z();
  }
  ASSERT_GT(checked, 3000u);
  EXPECT_GT(static_cast<double>(close) / checked, 0.9) << close << " of " << checked;
}

TEST(SimCamera, DeterministicAndLightingChangesOnlyColour) {
  const auto& f = Small();
  const Pose pose = f.route[150].pose;
  CameraConfig cam = SmallCamera();
  const auto scene = SceneAt(f.world, pose, cam.far_m);
  const CameraImage a = RenderCamera(*scene, pose, cam, Look("day"), 7, 1);
  const CameraImage b = RenderCamera(*scene, pose, cam, Look("day"), 7, 2);
  EXPECT_EQ(a.rgb, b.rgb);  // threads do not matter
  EXPECT_EQ(a.depth_m, b.depth_m);
  const CameraImage noise = RenderCamera(*scene, pose, cam, Look("day"), 8, 2);
  EXPECT_NE(a.rgb, noise.rgb);  // the seed keys the sensor noise
  EXPECT_EQ(a.depth_m, noise.depth_m);
  for (const char* other : {"dusk", "overcast"}) {
    const CameraImage c = RenderCamera(*scene, pose, cam, Look(other), 7, 2);
    EXPECT_EQ(a.depth_m, c.depth_m) << other;
    EXPECT_EQ(a.surface, c.surface) << other;
    double diff = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i) diff += std::abs(int(a.rgb[i]) - int(c.rgb[i]));
    EXPECT_GT(diff / a.rgb.size(), 8.0) << other;  // mean absolute difference in 8-bit levels
  }
  // Jitter: sessions of one preset differ, one seed gives one look.
  const CameraLook j1 = JitterLook(Look("day"), 1), j2 = JitterLook(Look("day"), 2);
  EXPECT_NE(j1.sun_azimuth_deg, j2.sun_azimuth_deg);
  EXPECT_EQ(j1.sun_azimuth_deg, JitterLook(Look("day"), 1).sun_azimuth_deg);
  // Something of everything is in view: sky, road, buildings.
  size_t sky = 0, road = 0, building = 0;
  for (Surface s : a.surface) {
    sky += s == Surface::kCount;
    road += s == Surface::kRoad;
    building += s == Surface::kBuilding;
  }
  EXPECT_GT(sky, 1000u);
  EXPECT_GT(road, 10000u);
  EXPECT_GT(building, 1000u);
}

// Pixels of a surface whose 5x5 neighbourhood is all that surface, and how
// many of them are corner-like: the smaller eigenvalue of the structure
// tensor over the 5x5 window (Shi-Tomasi, as FAST/ORB corners need) is
// large, i.e. strong gradients in two directions, not along one edge.
struct Detail {
  size_t pixels = 0, corners = 0;
};
Detail CornerDetail(const CameraImage& img, Surface surface, float min_gradient) {
  std::vector<float> gx(img.rgb.size() / 3, 0.f), gy(gx.size(), 0.f);
  for (int v = 1; v + 1 < img.height; ++v)
    for (int u = 1; u + 1 < img.width; ++u) {
      gx[v * img.width + u] = 0.5f * (Grey(img, u + 1, v) - Grey(img, u - 1, v));
      gy[v * img.width + u] = 0.5f * (Grey(img, u, v + 1) - Grey(img, u, v - 1));
    }
  Detail d;
  for (int v = 3; v + 3 < img.height; ++v)
    for (int u = 3; u + 3 < img.width; ++u) {
      bool inside = true;
      double xx = 0, yy = 0, xy = 0;
      for (int dv = -2; dv <= 2 && inside; ++dv)
        for (int du = -2; du <= 2 && inside; ++du) {
          inside = img.surface_at(u + du, v + dv) == surface;
          const size_t i = static_cast<size_t>(v + dv) * img.width + u + du;
          xx += gx[i] * gx[i], yy += gy[i] * gy[i], xy += gx[i] * gy[i];
        }
      if (!inside) continue;
      ++d.pixels;
      const double mean = 0.5 * (xx + yy), diff = 0.5 * (xx - yy);
      const double lmin = (mean - std::sqrt(diff * diff + xy * xy)) / 25.0;  // per pixel of the window
      d.corners += lmin > min_gradient * min_gradient;
    }
  return d;
}

TEST(SimCamera, FacadesHaveCornerDetail) {
  const auto& f = Small();
  const Pose pose = f.route[150].pose;
  const CameraConfig cam = SmallCamera();
  const auto scene = SceneAt(f.world, pose, cam.far_m);
  CameraLook look = Look("overcast");  // no shadow edges: the detail is the texture's
  look.noise_sigma_dn = 0;
  const CameraImage img = RenderCamera(*scene, pose, cam, look, 1, 2);
  const Detail facade = CornerDetail(img, Surface::kBuilding, 6.f);
  ASSERT_GT(facade.pixels, 2000u);
  // Window frames, panes, doors and brick courses: over 1% of facade pixels
  // are corners (a plain wall under flat light has none), many times the
  // density on asphalt, whose grain has no corners.
  EXPECT_GT(facade.corners, facade.pixels / 100) << facade.corners << " of " << facade.pixels;
  const Detail road = CornerDetail(img, Surface::kRoad, 6.f);
  ASSERT_GT(road.pixels, 10000u);
  const double facade_density = static_cast<double>(facade.corners) / facade.pixels;
  EXPECT_GT(facade_density, 10.0 * road.corners / road.pixels) << road.corners << " of " << road.pixels;
}

// The long +y facade of `o` sampled on an object-local grid.
std::vector<Eigen::Vector3f> FacadeAlbedo(const WorldObject& o) {
  std::vector<Eigen::Vector3f> out;
  const float c = std::cos(o.yaw), s = std::sin(o.yaw);
  for (float x = -0.5f * o.size.x() + 0.1f; x < 0.5f * o.size.x(); x += 0.137f)
    for (float z = 0.1f; z < o.size.z(); z += 0.093f) {
      SurfacePoint p;
      p.p = FromObjectFrame(o, Eigen::Vector3f(x, 0.5f * o.size.y(), z));
      p.n = Eigen::Vector3f(-s, c, 0.f);  // local +y in the map frame
      p.info.surface = Surface::kBuilding;
      p.info.flags = kHasWindows;
      p.info.pattern = o.extra;
      p.object = &o;
      p.footprint_m = 0.01f;
      out.push_back(SurfaceMaterial(p).albedo);
    }
  return out;
}

// Fraction of samples with (nearly) the same albedo: look-alike buildings
// stand elsewhere, so their local coordinates differ by float rounding.
double Agreement(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  if (a.size() != b.size() || a.empty()) return 0.0;
  size_t same = 0;
  for (size_t i = 0; i < a.size(); ++i) same += (a[i] - b[i]).cwiseAbs().maxCoeff() < 2e-3f;
  return static_cast<double>(same) / a.size();
}

TEST(SimCamera, RepeatedTemplatesLookAlikeAndSessionsKeepAlbedo) {
  GeneratedRouteConfig g;
  g.seed = 5;
  g.length_m = 2500;
  WorldConfig wc;
  wc.block_templates = 2;
  auto w = BuildWorld(ResampleByDistance(GenerateRoute(g), 2.0), wc);
  ASSERT_TRUE(w.ok());
  // Buildings laid out by one template share their shape parameters.
  std::map<std::tuple<float, float, float, float, int>, std::vector<const WorldObject*>> by_shape;
  for (const auto& o : w->objects)
    if (o.kind == ObjectKind::kBuilding)
      by_shape[{o.size.x(), o.size.y(), o.size.z(), o.extra, o.variant}].push_back(&o);
  size_t pairs = 0, differing = 0, compared = 0;
  const WorldObject* prev = nullptr;
  for (const auto& [shape, objs] : by_shape) {
    if (objs.size() >= 2 && (objs[0]->base - objs[1]->base).norm() > 50.f) {
      ++pairs;
      EXPECT_GT(Agreement(FacadeAlbedo(*objs[0]), FacadeAlbedo(*objs[1])), 0.99)
          << "buildings " << objs[0]->id << ", " << objs[1]->id;
    }
    // Buildings of different shapes mostly look different (the check can fail).
    if (prev != nullptr) {
      const auto a = FacadeAlbedo(*prev), b = FacadeAlbedo(*objs[0]);
      const size_t n = std::min(a.size(), b.size());
      compared += n;
      differing += static_cast<size_t>(
          std::lround((1.0 - Agreement({a.begin(), a.begin() + n}, {b.begin(), b.begin() + n})) * n));
    }
    prev = objs[0];
  }
  EXPECT_GT(pairs, 3u);
  EXPECT_GT(differing, compared / 2);

  // A revisit keeps its buildings: same ids, same albedo, whatever the light.
  const World changed = ApplyChanges(*w, DefaultChanges(1), 77);
  std::map<uint32_t, const WorldObject*> after;
  for (const auto& o : changed.objects) after[o.id] = &o;
  size_t kept = 0;
  for (const auto& o : w->objects) {
    if (o.kind != ObjectKind::kBuilding || kept >= 10) continue;
    ASSERT_TRUE(after.count(o.id));
    EXPECT_EQ(FacadeAlbedo(o), FacadeAlbedo(*after[o.id]));  // the very same object: bit-identical
    ++kept;
  }
}

TEST(SimCamera, KittiSequenceWithImagesReadsBackTheSameLidarPoses) {
  const auto& f = Small();
  ScanSelectConfig sel;
  sel.every_m = 25;
  sel.max_distance_m = 50;
  auto idx = SelectScans(f.route, sel);
  ASSERT_TRUE(idx.ok());
  SessionConfig plain;
  plain.lidar = *LidarPreset("hdl64");
  plain.lidar.azimuth_steps = 512;
  plain.scan.seed = 5;
  SessionConfig with = plain;
  with.camera = CameraConfig();
  with.camera->width = 320;
  with.camera->height = 240;
  with.look = Look("dusk");
  with.write_depth = true;
  test::TempDir d0, d1, d2;
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, plain, d0.path().string()).ok());
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, with, d1.path().string()).ok());
  with.image_format = "jpg";
  ASSERT_TRUE(WriteKittiSequence(f.world, f.route, *idx, with, d2.path().string()).ok());

  auto s0 = OpenKittiSequence(d0.path().string()), s1 = OpenKittiSequence(d1.path().string());
  ASSERT_TRUE(s0.ok()) << s0.error();
  ASSERT_TRUE(s1.ok()) << s1.error();
  ASSERT_EQ(s0->lidar_poses.size(), idx->size());
  ASSERT_EQ(s1->lidar_poses.size(), idx->size());
  for (size_t k = 0; k < idx->size(); ++k) {
    EXPECT_LT((s1->lidar_poses[k].translation() - s0->lidar_poses[k].translation()).norm(), 1e-6);
    EXPECT_LT(RotationAngle(s1->lidar_poses[k], s0->lidar_poses[k]), 1e-8);
    const std::string name = KittiScanName(k), stem = name.substr(0, 6);
    // The camera does not change the scans.
    EXPECT_EQ(ReadAll(d0.path() / "velodyne" / name), ReadAll(d1.path() / "velodyne" / name));
    for (const auto& path : {d1.path() / "image_2" / (stem + ".png"), d2.path() / "image_2" / (stem + ".jpg")}) {
      auto img = ReadCameraImage(path.string());
      ASSERT_TRUE(img.ok()) << img.error();
      EXPECT_EQ(img->width, 320);
      EXPECT_EQ(img->height, 240);
    }
    EXPECT_EQ(ReadAll(d1.path() / "depth_2" / (stem + ".png")).substr(1, 3), "PNG");
  }
  // poses.txt holds camera poses: the camera's optical axis is the LiDAR's forward.
  auto cam_poses = ReadKittiPoses((d1.path() / "poses.txt").string());
  ASSERT_TRUE(cam_poses.ok());
  const Pose tr = VeloToCamera(*with.camera);
  EXPECT_TRUE(cam_poses->at(0).isApprox(tr * f.route[idx->front()].pose * tr.inverse(), 1e-6));

  // calib.txt: P2 = [K | 0] and Tr as configured.
  std::istringstream calib(ReadAll(d1.path() / "calib.txt"));
  std::map<std::string, std::vector<double>> rows;
  for (std::string line; std::getline(calib, line);) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    for (double x; ls >> x;) rows[key].push_back(x);
  }
  for (const char* key : {"P0:", "P1:", "P2:", "P3:", "Tr:"}) ASSERT_EQ(rows[key].size(), 12u) << key;
  const Eigen::Matrix3d k = CameraIntrinsics(*with.camera);
  const std::vector<double> p2 = {k(0, 0), 0, k(0, 2), 0, 0, k(1, 1), k(1, 2), 0, 0, 0, 1, 0};
  for (size_t i = 0; i < 12; ++i) EXPECT_NEAR(rows["P2:"][i], p2[i], 1e-9) << i;
  auto tr_read = ReadKittiCalibTr((d1.path() / "calib.txt").string());
  ASSERT_TRUE(tr_read.ok());
  EXPECT_TRUE(tr_read->isApprox(tr, 1e-9));
}

}  // namespace
}  // namespace cairn::sim
