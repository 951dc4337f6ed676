#include "io/kitti.h"

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <array>
#include <cstring>
#include <optional>

#include "io/text.h"

namespace cairn {

std::string KittiScanName(size_t index) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu.bin", index);
  return buf;
}

Result<PointCloud> ReadKittiBin(const std::string& path, const KittiReadConfig& config) {
  auto bytes = ReadFileBytes(path, static_cast<uint64_t>(config.max_points) * 16);
  if (!bytes) return MakeError(bytes.error());
  const std::string& b = *bytes;
  if (b.size() % 16 != 0)
    return MakeError(path + ": size " + std::to_string(b.size()) +
                     " is not a multiple of 16 bytes (float32 x y z intensity); truncated at byte " +
                     std::to_string(b.size() - b.size() % 16) + "?");
  const size_t n = b.size() / 16;
  PointCloud cloud;
  cloud.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    float v[4];
    std::memcpy(v, b.data() + i * 16, 16);
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]) || !std::isfinite(v[3]))
      return MakeError(path + ": point " + std::to_string(i) + " at byte offset " + std::to_string(i * 16) +
                       " has a NaN or Inf value");
    cloud.push_back({v[0], v[1], v[2]}, v[3]);
  }
  return cloud;
}

Status WriteKittiBin(const std::string& path, const PointCloud& cloud) {
  if (!cloud.consistent()) return MakeError(path + ": cloud columns have different lengths");
  std::string b(cloud.size() * 16, '\0');
  for (size_t i = 0; i < cloud.size(); ++i) {
    const float v[4] = {cloud.xyz[i].x(), cloud.xyz[i].y(), cloud.xyz[i].z(), cloud.intensity[i]};
    std::memcpy(b.data() + i * 16, v, 16);
  }
  return WriteFileBytes(path, b);
}

Result<std::vector<Pose>> ReadKittiPoses(const std::string& path) {
  auto text = ReadFileBytes(path, 1ull << 30);
  if (!text) return MakeError(text.error());
  std::vector<Pose> poses;
  LineReader lines(*text);
  std::string_view line;
  while (lines.Next(&line)) {
    const auto fields = SplitFields(line, false);
    if (fields.empty()) continue;
    if (fields.size() != 12)
      return LineError(path, lines.line_number(),
                       "expected 12 numbers (3x4 row-major pose), found " + std::to_string(fields.size()));
    std::array<double, 12> row{};
    for (size_t i = 0; i < 12; ++i)
      if (!ParseFiniteDouble(fields[i], &row[i]))
        return LineError(path, lines.line_number(),
                         "field " + std::to_string(i + 1) + " '" + std::string(fields[i]) + "' is not a finite number");
    auto pose = PoseFromKittiRow(row);
    if (!pose) return LineError(path, lines.line_number(), pose.error());
    poses.push_back(*pose);
  }
  return poses;
}

Status WriteKittiPoses(const std::string& path, const std::vector<Pose>& poses) {
  std::string out;
  out.reserve(poses.size() * 200);
  for (const auto& p : poses) {
    out += FormatKittiRow(p);
    out += '\n';
  }
  return WriteFileBytes(path, out);
}

}  // namespace cairn

#include <filesystem>

namespace cairn {

namespace {

// The 12 numbers of the first calib.txt row named one of `names`; none when absent.
using CalibRow = std::optional<std::array<double, 12>>;
Result<CalibRow> FindCalibRow(const std::string& text, const std::string& path,
                              std::initializer_list<std::string_view> names) {
  LineReader lines(text);
  std::string_view line;
  while (lines.Next(&line)) {
    auto f = SplitFields(line, false);
    if (f.empty() || std::find(names.begin(), names.end(), f[0]) == names.end()) continue;
    const std::string key(f[0].substr(0, f[0].size() - 1));
    if (f.size() != 13) return LineError(path, lines.line_number(), key + " needs 12 numbers");
    std::array<double, 12> row{};
    for (size_t i = 0; i < 12; ++i)
      if (!ParseFiniteDouble(f[i + 1], &row[i])) return LineError(path, lines.line_number(), key + " has a bad number");
    return CalibRow(row);
  }
  return CalibRow();
}

Result<Pose> CalibTr(const std::string& text, const std::string& path) {
  auto row = FindCalibRow(text, path, {"Tr:", "Tr_velo_cam:"});
  if (!row) return MakeError(row.error());
  if (!*row) return Pose(Pose::Identity());
  auto pose = PoseFromKittiRow(**row);
  if (!pose) return MakeError(path + ": Tr: " + pose.error());
  return *pose;
}

}  // namespace

Result<Pose> ReadKittiCalibTr(const std::string& path) {
  auto text = ReadFileBytes(path, 1 << 20);
  if (!text) return MakeError(text.error());
  return CalibTr(*text, path);
}

Result<KittiCamera> ReadKittiCamera(const std::string& path) {
  auto text = ReadFileBytes(path, 1 << 20);
  if (!text) return MakeError(text.error());
  auto tr = CalibTr(*text, path);
  if (!tr) return MakeError(tr.error());
  auto row = FindCalibRow(*text, path, {"P2:"});
  if (!row) return MakeError(row.error());
  if (!*row) return MakeError(path + ": no P2 line (the colour camera's projection)");
  const std::array<double, 12>& p = **row;
  KittiCamera c;
  c.fx = p[0];
  c.cx = p[2];
  c.fy = p[5];
  c.cy = p[6];
  if (!(c.fx > 0 && c.fy > 0)) return MakeError(path + ": P2's focal lengths must be positive");
  // P2 = K [I | t]: camera 2 sees a camera-0 point X at X + t.
  const Eigen::Vector3d t((p[3] - c.cx * p[11]) / c.fx, (p[7] - c.cy * p[11]) / c.fy, p[11]);
  c.camera_in_lidar = tr->inverse() * Eigen::Translation3d(-t);
  return c;
}

Result<KittiSequence> OpenKittiSequence(const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path root(dir);
  if (!fs::is_directory(root / "velodyne"))
    return MakeError(dir +
                     ": no velodyne/ folder; expected the KITTI odometry layout (velodyne/NNNNNN.bin, poses.txt)");
  auto poses = ReadKittiPoses((root / "poses.txt").string());
  if (!poses) return MakeError(poses.error());
  Pose tr = Pose::Identity();
  if (fs::exists(root / "calib.txt")) {
    auto t = ReadKittiCalibTr((root / "calib.txt").string());
    if (!t) return MakeError(t.error());
    tr = *t;
  }
  KittiSequence seq;
  for (const auto& e : fs::directory_iterator(root / "velodyne"))
    if (e.path().extension() == ".bin") seq.scan_paths.push_back(e.path().string());
  std::sort(seq.scan_paths.begin(), seq.scan_paths.end());
  if (seq.scan_paths.size() != poses->size())
    return MakeError(dir + ": " + std::to_string(seq.scan_paths.size()) + " scans but " +
                     std::to_string(poses->size()) + " poses in poses.txt");
  const Pose tr_inv = tr.inverse();
  for (const Pose& p : *poses) seq.lidar_poses.push_back(tr_inv * p * tr);
  if (fs::exists(root / "times.txt")) {
    auto text = ReadFileBytes((root / "times.txt").string(), 1 << 28);
    if (!text) return MakeError(text.error());
    LineReader lines(*text);
    std::string_view line;
    while (lines.Next(&line)) {
      auto f = SplitFields(line, false);
      if (f.empty()) continue;
      double t;
      if (f.size() != 1 || !ParseFiniteDouble(f[0], &t))
        return LineError((root / "times.txt").string(), lines.line_number(), "expected one time in seconds");
      seq.times_s.push_back(t);
    }
    if (seq.times_s.size() != seq.scan_paths.size())
      return MakeError(dir + ": times.txt has " + std::to_string(seq.times_s.size()) + " lines for " +
                       std::to_string(seq.scan_paths.size()) + " scans");
  } else {
    for (size_t i = 0; i < seq.scan_paths.size(); ++i) seq.times_s.push_back(0.1 * i);
  }
  return seq;
}

}  // namespace cairn
