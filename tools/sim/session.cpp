#include "sim/session.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "io/kitti.h"
#include "sim/random.h"

namespace cairn::sim {

SessionChanges DefaultChanges(int session_index) {
  SessionChanges c;
  if (session_index <= 0) return c;
  c.cars_moved = 0.35;
  c.cars_removed = 0.25;
  c.cars_added = 0.2;
  c.foliage = 0.3;
  c.clutter = 0.4;
  return c;
}

World ApplyChanges(const World& base, const SessionChanges& ch, uint64_t seed) {
  World w = base;
  w.objects.clear();
  uint32_t next_id = 0;
  for (const auto& o : base.objects) next_id = std::max(next_id, o.id);
  ++next_id;
  std::vector<WorldObject> added;
  for (const WorldObject& o : base.objects) {
    Stream r(Hash(seed, 0xc4a9ull, o.id));
    const double u = r.Unit();
    WorldObject n = o;
    switch (o.kind) {
      case ObjectKind::kCar: {
        if (u < ch.cars_removed) continue;
        if (u < ch.cars_removed + ch.cars_moved) {  // a different car in roughly the same slot
          const double shift = r.Uniform(-3.0, 3.0);
          n.base.x() += static_cast<float>(shift * std::cos(o.yaw));
          n.base.y() += static_cast<float>(shift * std::sin(o.yaw));
          n.size.x() = static_cast<float>(r.Uniform(3.9, 5.0));
          n.size.z() = static_cast<float>(r.Uniform(1.4, 1.75));
          n.variant = static_cast<uint8_t>(r.Int(0, 2));
          n.reflectivity = static_cast<float>(r.Uniform(0.3, 1.8));
          n.id = next_id++;
        }
        if (r.Unit() < ch.cars_added) {  // someone parked behind it
          WorldObject a = o;
          const double back = o.size.x() + r.Uniform(0.8, 2.5);
          a.base.x() -= static_cast<float>(back * std::cos(o.yaw));
          a.base.y() -= static_cast<float>(back * std::sin(o.yaw));
          a.variant = static_cast<uint8_t>(r.Int(0, 2));
          a.reflectivity = static_cast<float>(r.Uniform(0.3, 1.8));
          added.push_back(a);
        }
        break;
      }
      case ObjectKind::kTree:
      case ObjectKind::kHedge: {
        if (u >= ch.foliage) break;
        if (o.kind == ObjectKind::kTree && r.Chance(0.15)) continue;  // cut down
        const float s = static_cast<float>(r.Uniform(0.7, 1.2));
        if (o.kind == ObjectKind::kTree) {
          n.extra *= s;
          n.size.z() *= static_cast<float>(r.Uniform(0.9, 1.1));
        } else {
          n.size.z() *= s;
        }
        n.id = next_id++;  // new shape, new identity
        break;
      }
      case ObjectKind::kClutter:
        if (u < ch.clutter) continue;
        break;
      case ObjectKind::kPole:
        if (u < ch.clutter * 0.5) {  // a bin or box appears next to a pole
          WorldObject a = o;
          a.kind = ObjectKind::kClutter;
          a.variant = static_cast<uint8_t>(r.Int(0, 1));
          a.base.x() += static_cast<float>(1.0 * std::cos(o.yaw));
          a.base.y() += static_cast<float>(1.0 * std::sin(o.yaw));
          a.size = Eigen::Vector3f(0.6f, 0.6f, static_cast<float>(r.Uniform(0.8, 1.3)));
          a.reflectivity = static_cast<float>(r.Uniform(0.6, 1.6));
          added.push_back(a);
        }
        break;
      default: break;
    }
    w.objects.push_back(n);
  }
  for (WorldObject& a : added) {
    a.id = next_id++;
    w.objects.push_back(a);
  }
  IndexTiles(w);
  return w;
}

namespace {

Status WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return MakeError("cannot open " + path + " for writing");
  f << text;
  if (!f.flush()) return MakeError("write failed: " + path);
  return Status::Ok();
}

std::string CalibRow(const char* name, const Eigen::Matrix<double, 3, 4>& m) {
  std::string out = name;
  char buf[32];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buf, sizeof buf, " %.12e", m(r, c) + 0.0);  // no "-0"
      out += buf;
    }
  return out + "\n";
}

// KITTI calib.txt: P0..P3 are [K | 0] (one camera, so all alike), Tr the
// velodyne -> camera transform.
std::string CalibText(const CameraConfig& cam) {
  Eigen::Matrix<double, 3, 4> p = Eigen::Matrix<double, 3, 4>::Zero();
  p.leftCols<3>() = CameraIntrinsics(cam);
  const Eigen::Matrix<double, 3, 4> tr = VeloToCamera(cam).matrix().topRows<3>();
  return CalibRow("P0:", p) + CalibRow("P1:", p) + CalibRow("P2:", p) + CalibRow("P3:", p) + CalibRow("Tr:", tr);
}

// The camera turned to look back: 180 degrees about the sensor's z axis.
CameraConfig RearCamera(const CameraConfig& front) {
  CameraConfig rear = front;
  rear.camera_in_sensor = Pose(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())) * front.camera_in_sensor;
  return rear;
}

Status CheckCamera(const SessionConfig& config) {
  if (!config.camera) return Status::Ok();
  Status st = CheckCameraConfig(*config.camera);
  if (!st.ok()) return st;
  if (config.image_format != "png" && config.image_format != "jpg")
    return MakeError("image format must be png or jpg, not '" + config.image_format + "'");
  return Status::Ok();
}

Status WriteLabels(const std::string& path, const Scan& scan) {
  std::string b(scan.surface.size() * 4, '\0');
  for (size_t i = 0; i < scan.surface.size(); ++i) {
    const uint32_t v = SemanticKittiLabel(scan.surface[i]) | ((scan.object_id[i] & 0xffffu) << 16);
    std::memcpy(b.data() + 4 * i, &v, 4);
  }
  return WriteText(path, b);
}

}  // namespace

Status WriteKittiSequence(const World& world, const std::vector<StampedPose>& route,
                          const std::vector<size_t>& selected, const SessionConfig& config, const std::string& out_dir,
                          const ProgressFn& progress) {
  namespace fs = std::filesystem;
  if (selected.empty()) return MakeError("no scans selected: check the distance/time window");
  for (size_t i : selected)
    if (i >= route.size()) return MakeError("selected scan index out of range of the route");
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "velodyne", ec);
  if (ec) return MakeError("cannot create " + out_dir + "/velodyne: " + ec.message());
  if (config.write_labels) {
    fs::create_directories(fs::path(out_dir) / "labels", ec);
    if (ec) return MakeError("cannot create " + out_dir + "/labels: " + ec.message());
  }
  Status cam_ok = CheckCamera(config);
  if (!cam_ok.ok()) return cam_ok;
  std::unique_ptr<SimScene> cam_scene;
  if (config.camera) {
    std::vector<std::string> subs{"image_2"};
    if (config.write_depth) subs.push_back("depth_2");
    if (config.camera_rear) subs.push_back("image_rear");
    for (const std::string& sub : subs) {
      fs::create_directories(fs::path(out_dir) / sub, ec);
      if (ec) return MakeError("cannot create " + out_dir + "/" + sub + ": " + ec.message());
    }
    auto cs = SimScene::Create(world, 200);
    if (!cs) return MakeError(cs.error());
    cam_scene = std::move(*cs);
  }
  auto scene = SimScene::Create(world);
  if (!scene) return MakeError(scene.error());
  const double reach = config.lidar.crop_range_m > 0 ? std::min(config.lidar.crop_range_m, config.lidar.max_range_m)
                                                     : config.lidar.max_range_m;
  std::vector<Pose> poses;
  std::string times;
  for (size_t k = 0; k < selected.size(); ++k) {
    const StampedPose& sp = route[selected[k]];
    Status st = (*scene)->Focus(sp.pose.translation().head<2>(), reach);
    if (!st.ok()) return st;
    ScanConfig sc = config.scan;
    sc.scan_index = selected[k];
    const Scan scan = SimulateScan(**scene, sp.pose, config.lidar, sc);
    const std::string name = KittiScanName(k);
    st = WriteKittiBin((fs::path(out_dir) / "velodyne" / name).string(), scan.cloud);
    if (!st.ok()) return st;
    if (config.write_labels) {
      const std::string label = name.substr(0, name.size() - 4) + ".label";
      st = WriteLabels((fs::path(out_dir) / "labels" / label).string(), scan);
      if (!st.ok()) return st;
    }
    if (config.camera && k % std::max(1, config.camera_every) == 0) {
      st = cam_scene->Focus(sp.pose.translation().head<2>(), config.camera->far_m);
      if (!st.ok()) return st;
      const CameraImage img = RenderCamera(*cam_scene, sp.pose, *config.camera, config.look,
                                           Hash(config.scan.seed, 0xca3e7aull, selected[k]), config.scan.threads);
      const std::string stem = name.substr(0, name.size() - 4);
      st = WriteCameraImage(img, (fs::path(out_dir) / "image_2" / (stem + "." + config.image_format)).string(),
                            config.look.jpeg_quality);
      if (!st.ok()) return st;
      if (config.write_depth) {
        st = WriteDepthPng16(img, (fs::path(out_dir) / "depth_2" / (stem + ".png")).string());
        if (!st.ok()) return st;
      }
      if (config.camera_rear) {
        const CameraImage rear = RenderCamera(*cam_scene, sp.pose, RearCamera(*config.camera), config.look,
                                              Hash(config.scan.seed, 0x4ea7ull, selected[k]), config.scan.threads);
        st = WriteCameraImage(rear, (fs::path(out_dir) / "image_rear" / (stem + "." + config.image_format)).string(),
                              config.look.jpeg_quality);
        if (!st.ok()) return st;
      }
    }
    poses.push_back(sp.pose);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6e\n", (sp.time_ns - route.front().time_ns) * 1e-9);
    times += buf;
    if (progress) progress(k + 1, selected.size());
  }
  if (config.camera) {  // KITTI's poses.txt holds camera poses: Tr * P_lidar * Tr^-1
    const Pose tr = VeloToCamera(*config.camera), tr_inv = tr.inverse();
    for (Pose& p : poses) p = tr * p * tr_inv;
  }
  Status st = WriteKittiPoses((fs::path(out_dir) / "poses.txt").string(), poses);
  if (!st.ok()) return st;
  st = WriteText((fs::path(out_dir) / "times.txt").string(), times);
  if (!st.ok()) return st;
  if (config.camera && config.camera_rear) {
    Status st = WriteText((fs::path(out_dir) / "calib_rear.txt").string(), CalibText(RearCamera(*config.camera)));
    if (!st.ok()) return st;
  }
  if (config.camera) return WriteText((fs::path(out_dir) / "calib.txt").string(), CalibText(*config.camera));
  // KITTI calib.txt: camera projections are meaningless here; Tr (velodyne
  // to camera 0) is the identity so poses.txt is the LiDAR pose.
  const std::string id =
      "1.000000000000e+00 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
      "0.000000000000e+00 1.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
      "0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00\n";
  return WriteText((fs::path(out_dir) / "calib.txt").string(),
                   "P0: " + id + "P1: " + id + "P2: " + id + "P3: " + id + "Tr: " + id);
}

}  // namespace cairn::sim
