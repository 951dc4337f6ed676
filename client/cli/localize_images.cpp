// cairn localize-images: camera queries from a folder of images, one at a
// time on a Localize stream. The client only reads the image files and
// their calibration: features are extracted on the server, so the thin
// client needs no image library.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "api/convert.h"
#include "commands.h"
#include "io/kitti.h"
#include "io/text.h"
#include "io/trajectory.h"

namespace cairn::cli {
namespace {

namespace fs = std::filesystem;

uint32_t Be(const std::string& b, size_t at, int n) {
  uint32_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | static_cast<uint8_t>(b[at + i]);
  return v;
}

// Width and height from a PNG's IHDR or a JPEG's start-of-frame marker.
Result<std::pair<uint32_t, uint32_t>> ImageSize(const std::string& b, const std::string& path) {
  if (b.size() >= 24 && b.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0) return std::make_pair(Be(b, 16, 4), Be(b, 20, 4));
  if (b.size() >= 4 && static_cast<uint8_t>(b[0]) == 0xFF && static_cast<uint8_t>(b[1]) == 0xD8) {
    size_t i = 2;
    while (i + 9 < b.size()) {
      if (static_cast<uint8_t>(b[i]) != 0xFF) break;
      const uint8_t m = static_cast<uint8_t>(b[i + 1]);
      const uint32_t len = Be(b, i + 2, 2);
      if ((m >= 0xC0 && m <= 0xC3) || (m >= 0xC5 && m <= 0xC7) || (m >= 0xC9 && m <= 0xCB) || (m >= 0xCD && m <= 0xCF))
        return std::make_pair(Be(b, i + 7, 2), Be(b, i + 5, 2));
      i += 2 + len;
    }
  }
  return MakeError(path + ": not a PNG or baseline/progressive JPEG (no size found)");
}

struct ImageFolder {
  std::vector<std::string> images;
  std::vector<std::optional<Pose>> truth;  // of the sensor the prior describes
  std::vector<double> times_s;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Pose camera_in_sensor = Pose::Identity();
  std::string layout;
};

std::vector<std::string> ImagesIn(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const auto ext = e.path().extension().string();
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// KITTI (image_2/ + calib.txt, poses.txt optional): priors of the LiDAR
// sensor, as the map's. TUM RGB-D (rgb/ + groundtruth.txt optional, named
// by timestamp): priors of the camera itself; intrinsics from the flags.
Result<ImageFolder> OpenImageFolder(const LocalizeImagesOptions& o) {
  const fs::path root(o.dir);
  ImageFolder f;
  if (fs::is_directory(root / "image_2")) {
    f.layout = "kitti";
    f.images = ImagesIn(root / "image_2");
    auto cam = ReadKittiCamera((root / "calib.txt").string());
    if (!cam) return MakeError(cam.error());
    f.fx = cam->fx;
    f.fy = cam->fy;
    f.cx = cam->cx;
    f.cy = cam->cy;
    f.camera_in_sensor = cam->camera_in_lidar;
    f.truth.resize(f.images.size());
    f.times_s.assign(f.images.size(), 0.0);
    if (fs::exists(root / "poses.txt")) {
      auto poses = ReadKittiPoses((root / "poses.txt").string());
      auto tr = ReadKittiCalibTr((root / "calib.txt").string());
      if (!poses) return MakeError(poses.error());
      if (!tr) return MakeError(tr.error());
      for (size_t i = 0; i < f.images.size(); ++i) {
        const size_t n = std::stoul(fs::path(f.images[i]).stem().string());
        if (n < poses->size()) f.truth[i] = tr->inverse() * (*poses)[n] * *tr;
      }
    }
  } else if (fs::is_directory(root / "rgb")) {
    f.layout = "tum";
    f.images = ImagesIn(root / "rgb");
    f.truth.resize(f.images.size());
    for (const auto& im : f.images) f.times_s.push_back(std::atof(fs::path(im).stem().string().c_str()));
    if (fs::exists(root / "groundtruth.txt")) {
      auto gt = ReadTumTrajectory((root / "groundtruth.txt").string());
      if (!gt) return MakeError(gt.error());
      for (size_t i = 0; i < f.images.size(); ++i) {
        double best = 0.05;  // TUM's association tolerance, seconds
        for (const auto& p : *gt)
          if (std::abs(p.time_ns * 1e-9 - f.times_s[i]) < best) {
            best = std::abs(p.time_ns * 1e-9 - f.times_s[i]);
            f.truth[i] = p.pose;
          }
      }
    }
  } else {
    return MakeError(o.dir + ": expected image_2/ with calib.txt (KITTI) or rgb/ (TUM RGB-D)");
  }
  if (o.fx > 0) f.fx = o.fx;
  if (o.fy > 0) f.fy = o.fy;
  if (o.cx > 0) f.cx = o.cx;
  if (o.cy > 0) f.cy = o.cy;
  if (!(f.fx > 0 && f.fy > 0 && f.cx > 0 && f.cy > 0))
    return MakeError(o.dir + ": no calibration; give --fx --fy --cx --cy (TUM freiburg2: 520.9 521.0 325.1 249.7)");
  if (f.images.empty()) return MakeError(o.dir + ": no PNG or JPEG images");
  return f;
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int RunLocalizeImages(const GlobalOptions& g, const LocalizeImagesOptions& o) {
  auto folder = OpenImageFolder(o);
  if (!folder) return ReportBadInput(folder.error());
  std::vector<size_t> indices;
  for (size_t i = 0; i < folder->images.size(); i += o.every) indices.push_back(i);
  client::ClientConfig cc = MakeClientConfig(g);
  cc.deadline += std::chrono::milliseconds(static_cast<int64_t>(5000 * indices.size()));
  client::Client c(cc);
  client::ResilientLocalize stream(c);
  std::set<std::string> tops;
  struct Row {
    size_t index;
    std::string top;
    std::optional<Pose> pose;
    bool reliable;
  };
  std::vector<Row> rows;
  double bytes = 0;
  std::vector<double> rtt;
  for (size_t i : indices) {
    auto read = ReadFileBytes(folder->images[i]);
    if (!read) return ReportBadInput(read.error());
    const std::string& data = *read;
    auto size = ImageSize(data, folder->images[i]);
    if (!size) return ReportBadInput(size.error());
    v1::Scan msg;
    msg.set_sequence(i);
    msg.set_time_ns(static_cast<int64_t>(folder->times_s[i] * 1e9));
    msg.set_top_k(o.top_k);
    auto* im = msg.add_images();
    im->set_camera_id("image_2");
    im->set_encoding(data.size() > 1 && static_cast<uint8_t>(data[0]) == 0x89 ? "png" : "jpeg");
    im->set_data(data);
    auto* k = im->mutable_intrinsics();
    k->set_width_px(size->first);
    k->set_height_px(size->second);
    k->set_fx_px(folder->fx);
    k->set_fy_px(folder->fy);
    k->set_cx_px(folder->cx);
    k->set_cy_px(folder->cy);
    *im->mutable_sensor_from_camera() = api::FromPose(folder->camera_in_sensor);
    bytes += static_cast<double>(msg.ByteSizeLong());
    v1::LocalizationResult r;
    const auto t0 = std::chrono::steady_clock::now();
    if (auto st = stream.Localize(msg, &r); !st.ok()) return ReportRpcError(g, "localize-images", st);
    rtt.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    Row row{i, r.candidates_size() ? r.candidates(0).submap_id() : "-", std::nullopt, r.pose_prior().reliable()};
    if (r.error_code() != 0) {
      std::printf("%s  error %d: %s\n", fs::path(folder->images[i]).filename().c_str(), r.error_code(),
                  r.error_message().c_str());
      continue;
    }
    if (r.pose_prior().valid())
      if (auto p = api::ToPose(r.pose_prior().pose(), "pose_prior.pose"); p) row.pose = *p;
    std::printf("%s  top %-20s inliers %4d  reliable %-3s %s  rtt %.1f ms\n",
                fs::path(folder->images[i]).filename().c_str(), row.top.c_str(), r.pose_prior().inliers(),
                row.reliable ? "yes" : "no", row.reliable ? "" : r.pose_prior().unreliable_reason().c_str(), rtt.back());
    tops.insert(row.top);
    rows.push_back(std::move(row));
  }
  if (auto st = stream.Finish(); !st.ok()) return ReportRpcError(g, "localize-images", st);
  if (rows.empty()) return kExitOk;
  std::printf("sent %.1f kB per image (%s layout); median round trip %.1f ms\n", bytes / rows.size() / 1e3,
              folder->layout.c_str(), Median(rtt));
  // Against ground truth, where the folder has it.
  std::vector<v1::Submap> submaps;
  tops.erase("-");
  if (!tops.empty())
    if (auto st = c.GetSubmaps({tops.begin(), tops.end()}, &submaps); !st.ok())
      return ReportRpcError(g, "localize-images (submap origins)", st);
  std::map<std::string, Eigen::Vector2d> origin;
  for (const auto& s : submaps) origin[s.id()] = {s.origin().translation_m().x(), s.origin().translation_m().y()};
  size_t with_truth = 0, hits = 0, reliable = 0, reliable_wrong = 0;
  std::vector<double> err_m, err_deg;
  for (const auto& row : rows) {
    const auto& t = folder->truth[row.index];
    if (!t) continue;
    ++with_truth;
    auto it = origin.find(row.top);
    if (it != origin.end() && (it->second - t->translation().head<2>()).norm() <= o.recall_radius_m) ++hits;
    if (!row.pose || !row.reliable) continue;
    ++reliable;
    const double em = (row.pose->translation() - t->translation()).norm();
    const double ed = RotationAngle(*row.pose, *t) * 180 / M_PI;
    err_m.push_back(em);
    err_deg.push_back(ed);
    reliable_wrong += em > 1.0 || ed > 5.0;
  }
  if (with_truth > 0) {
    std::printf("Recall@1 (%.0f m): %.3f (%zu/%zu)\n", o.recall_radius_m, double(hits) / with_truth, hits, with_truth);
    std::printf("reliable priors: %zu, median error %.3f m / %.2f deg, %zu wrong by more than 1 m or 5 deg\n",
                reliable, Median(err_m), Median(err_deg), reliable_wrong);
  }
  return kExitOk;
}

}  // namespace cairn::cli
