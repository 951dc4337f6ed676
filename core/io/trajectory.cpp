#include "io/trajectory.h"

#include <cmath>
#include <cstdio>

#include "io/text.h"

namespace cairn {
namespace {

bool IsHeader(std::string_view line) {
  for (char c : line)
    if (c != ' ' && c != '\t') return !(c == '-' || c == '+' || c == '.' || (c >= '0' && c <= '9'));
  return false;
}

}  // namespace

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path) {
  auto text = ReadFileBytes(path, 1ull << 30);
  if (!text) return MakeError(text.error());
  std::vector<StampedPose> out;
  LineReader lines(*text);
  std::string_view line;
  while (lines.Next(&line)) {
    const auto f = SplitFields(line, false);
    if (f.empty() || f[0].front() == '#') continue;
    if (f.size() != 8)
      return LineError(path, lines.line_number(),
                       "expected 8 fields 'timestamp tx ty tz qx qy qz qw', found " + std::to_string(f.size()));
    double v[8];
    for (int i = 0; i < 8; ++i)
      if (!ParseFiniteDouble(f[i], &v[i]))
        return LineError(path, lines.line_number(),
                         "field " + std::to_string(i + 1) + " '" + std::string(f[i]) + "' is not a finite number");
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-2)
      return LineError(path, lines.line_number(),
                       "quaternion norm is " + std::to_string(q.norm()) + ", expected a unit quaternion");
    int64_t time_ns = 0;
    if (!ParseSecondsToNs(f[0], &time_ns))
      return LineError(path, lines.line_number(), "timestamp '" + std::string(f[0]) + "' is not decimal seconds");
    if (!out.empty() && time_ns < out.back().time_ns)
      return LineError(path, lines.line_number(), "timestamps go backwards");
    out.push_back({time_ns, PoseFromQuaternion(q, Eigen::Vector3d(v[1], v[2], v[3]))});
  }
  return out;
}

Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  std::string out;
  for (const auto& p : poses) {
    out += FormatTumLine(static_cast<double>(p.time_ns) * 1e-9, p.pose);
    out += '\n';
  }
  return WriteFileBytes(path, out);
}

Result<std::vector<StampedPose>> ReadBoreasCsv(const std::string& path) {
  auto text = ReadFileBytes(path, 1ull << 30);
  if (!text) return MakeError(text.error());
  std::vector<StampedPose> out;
  LineReader lines(*text);
  std::string_view line;
  while (lines.Next(&line)) {
    if (SplitFields(line, false).empty()) continue;
    if (out.empty() && lines.line_number() == 1 && IsHeader(line)) continue;
    const auto f = SplitFields(line, true);
    if (f.size() < 10)
      return LineError(path, lines.line_number(),
                       "expected at least 10 comma-separated columns (GPSTime, easting, northing, altitude, "
                       "vel_east, vel_north, vel_up, roll, pitch, heading), found " +
                           std::to_string(f.size()));
    double v[10];
    for (int i = 0; i < 10; ++i)
      if (!ParseFiniteDouble(f[i], &v[i]))
        return LineError(path, lines.line_number(),
                         "column " + std::to_string(i + 1) + " '" + std::string(f[i]) + "' is not a finite number");
    const double roll = v[7], pitch = v[8], heading = v[9];
    if (std::abs(roll) > 2 * M_PI || std::abs(pitch) > 2 * M_PI || std::abs(heading) > 4 * M_PI)
      return LineError(path, lines.line_number(), "roll/pitch/heading out of range: angles must be radians");
    // Devkit convention: the sensor -> ENU rotation is C = Rx(-roll) Ry(-pitch)
    // Rz(-heading) (active rotations). Checked on the shared drives: with C the
    // travel direction seen from the LiDAR frame stays fixed (~47 deg off x);
    // with C^T it wanders with the heading.
    const Eigen::Matrix3d c =
        (Eigen::AngleAxisd(-roll, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(-heading, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    StampedPose sp;
    sp.time_ns = static_cast<int64_t>(std::llround(v[0] * 1e3));  // GPSTime is in microseconds
    sp.pose = Pose::Identity();
    sp.pose.linear() = c;
    sp.pose.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    if (!out.empty() && sp.time_ns < out.back().time_ns)
      return LineError(path, lines.line_number(), "GPSTime goes backwards");
    out.push_back(sp);
  }
  if (out.empty()) return MakeError(path + ": no poses found");
  return out;
}

}  // namespace cairn
