#include "sim/route.h"

#include <Eigen/Geometry>
#include <cmath>

#include "sim/random.h"

namespace cairn::sim {

Result<Eigen::Vector3d> OriginFromBoreasCsv(const std::string& path) {
  auto poses = ReadBoreasCsv(path);
  if (!poses) return MakeError(poses.error());
  if (poses->empty()) return MakeError(path + ": no poses, cannot take a map origin from it");
  return Eigen::Vector3d(poses->front().pose.translation());
}

Result<std::vector<StampedPose>> LoadBoreasRoute(const std::string& path, const Eigen::Vector3d& origin) {
  auto poses = ReadBoreasCsv(path);
  if (!poses) return MakeError(poses.error());
  if (poses->size() < 2) return MakeError(path + ": a route needs at least 2 poses");
  for (auto& p : *poses) p.pose.translation() -= origin;
  return std::move(*poses);
}

std::vector<StampedPose> GenerateRoute(const GeneratedRouteConfig& c) {
  // Dense centreline first (0.25 m), then poses at constant speed.
  const double step = 0.25;
  const double r = std::min(c.turn_radius_m, 0.45 * c.block_m);
  std::vector<Eigen::Vector2d> line{Eigen::Vector2d::Zero()};
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  double heading = 0.0;
  double length = 0.0;
  // A stretch of road turning evenly by `turn` [rad] (0: straight).
  auto stretch = [&](double len, double turn) {
    const int n = std::max(1, static_cast<int>(std::round(len / step)));
    for (int i = 0; i < n; ++i) {
      const double h = heading + turn * (i + 0.5) / n;
      line.push_back(p += Eigen::Vector2d(std::cos(h), std::sin(h)) * (len / n));
    }
    heading += turn;
    length += len;
  };
  uint64_t piece = 0;
  auto straight = [&](double len) {
    if (c.bend_deg <= 0) return stretch(len, 0.0);
    const int pieces = std::max(1, static_cast<int>(std::round(len / 25.0)));  // ~25 m, each its own bend
    for (int k = 0; k < pieces; ++k)
      stretch(len / pieces, Uniform(Hash(c.seed, 0xbe9dull, piece++), -c.bend_deg, c.bend_deg) * M_PI / 180.0);
  };
  auto arc = [&](double turn) {  // turn = +-pi/2
    const double len = std::abs(turn) * r;
    const int n = std::max(2, static_cast<int>(std::round(len / step)));
    const Eigen::Vector2d left(-std::sin(heading), std::cos(heading));
    const Eigen::Vector2d centre = p + left * (turn > 0 ? r : -r);
    const double a0 = std::atan2(p.y() - centre.y(), p.x() - centre.x());
    for (int i = 1; i <= n; ++i) {
      const double a = a0 + turn * i / n;
      line.push_back(centre + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
    }
    p = line.back();
    heading += turn;
    length += len;
  };
  straight(0.5 * c.block_m - r);
  for (uint64_t k = 0; length < c.length_m; ++k) {
    const double u = Unit(Hash(c.seed, 0x7257ull, k));
    if (u < 0.5) {
      straight(2 * r);
    } else {
      arc(u < 0.75 ? M_PI / 2 : -M_PI / 2);
    }
    straight(c.block_m - 2 * r);
  }

  // Cumulative distance along the dense line, then constant-speed samples.
  std::vector<double> s(line.size(), 0.0);
  for (size_t i = 1; i < line.size(); ++i) s[i] = s[i - 1] + (line[i] - line[i - 1]).norm();
  const double wavelength = 600.0;
  const double amp = c.grade * wavelength / (2 * M_PI);
  const double ds = c.speed_mps / c.rate_hz;
  std::vector<StampedPose> out;
  size_t j = 0;
  for (int k = 0; k * ds <= std::min(s.back(), c.length_m); ++k) {
    const double sk = k * ds;
    while (j + 2 < s.size() && s[j + 1] < sk) ++j;
    const double f = (sk - s[j]) / std::max(1e-9, s[j + 1] - s[j]);
    const Eigen::Vector2d xy = line[j] + f * (line[j + 1] - line[j]);
    const Eigen::Vector2d t = (line[j + 1] - line[j]).normalized();
    StampedPose sp;
    sp.time_ns = static_cast<int64_t>(std::llround(k / c.rate_hz * 1e9));
    sp.pose = Pose::Identity();
    sp.pose.linear() = Eigen::AngleAxisd(std::atan2(t.y(), t.x()), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    sp.pose.translation() = Eigen::Vector3d(xy.x(), xy.y(), amp * std::sin(2 * M_PI * sk / wavelength));
    out.push_back(sp);
  }
  return out;
}

std::vector<double> TravelledDistance(const std::vector<StampedPose>& route) {
  std::vector<double> d(route.size(), 0.0);
  for (size_t i = 1; i < route.size(); ++i)
    d[i] = d[i - 1] + (route[i].pose.translation() - route[i - 1].pose.translation()).norm();
  return d;
}

Result<std::vector<size_t>> SelectScans(const std::vector<StampedPose>& route, const ScanSelectConfig& c) {
  if (route.empty()) return MakeError("route is empty");
  if (c.every_m < 0 || c.every_s < 0 || c.start_m < 0 || c.max_distance_m < 0)
    return MakeError("scan selection: every-m, every-s, start-m and max-distance-m must be >= 0");
  if (c.every_m == 0 && c.every_s == 0) return MakeError("scan selection: set every-m or every-s to a positive value");
  const std::vector<double> d = TravelledDistance(route);
  if (c.start_m > d.back())
    return MakeError("scan selection: start-m " + std::to_string(c.start_m) + " is past the end of the route (" +
                     std::to_string(d.back()) + " m)");
  std::vector<size_t> out;
  size_t first = 0;
  while (d[first] < c.start_m) ++first;
  for (size_t i = first; i < route.size(); ++i) {
    if (c.max_distance_m > 0 && d[i] - d[first] > c.max_distance_m) break;
    if (!out.empty()) {
      const size_t last = out.back();
      const bool due =
          c.every_m > 0 ? d[i] - d[last] >= c.every_m : (route[i].time_ns - route[last].time_ns) * 1e-9 >= c.every_s;
      if (!due) continue;
    }
    out.push_back(i);
    if (c.max_scans > 0 && out.size() >= c.max_scans) break;
  }
  return out;
}

std::vector<Eigen::Vector3d> ResampleByDistance(const std::vector<StampedPose>& route, double step_m) {
  std::vector<Eigen::Vector3d> out;
  if (route.empty()) return out;
  out.push_back(route.front().pose.translation());
  for (size_t i = 1; i < route.size(); ++i) {
    const Eigen::Vector3d p = route[i].pose.translation();
    if ((p - out.back()).norm() >= step_m || i + 1 == route.size()) out.push_back(p);
  }
  if (out.size() >= 2 && (out.back() - out[out.size() - 2]).norm() < 1e-6) out.pop_back();
  return out;
}

std::vector<StampedPose> ShiftLaterally(std::vector<StampedPose> route, double offset_m) {
  for (auto& p : route) {
    // Sideways in the horizontal plane, so a pitched pose does not lift the car.
    Eigen::Vector3d left = p.pose.linear().col(1);
    left.z() = 0.0;
    if (left.norm() < 1e-9) continue;
    p.pose.translation() += offset_m * left.normalized();
  }
  return route;
}

std::vector<StampedPose> Reversed(const std::vector<StampedPose>& route) {
  std::vector<StampedPose> out(route.rbegin(), route.rend());
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const int64_t t_end = route.empty() ? 0 : route.back().time_ns;
  const int64_t t_begin = route.empty() ? 0 : route.front().time_ns;
  for (auto& p : out) {
    p.pose.linear() = p.pose.linear() * turn;  // about the body's up: uphill becomes downhill
    p.time_ns = t_begin + (t_end - p.time_ns);
  }
  return out;
}

std::vector<StampedPose> Carry(std::vector<StampedPose> route, const CarryConfig& c) {
  if (route.empty()) return route;
  const double deg = M_PI / 180.0;
  const double ph_pitch = Uniform(Hash(c.seed, 0xca1ull), 0, 2 * M_PI);
  const double ph_roll = Uniform(Hash(c.seed, 0xca2ull), 0, 2 * M_PI);
  const double ph_yaw = Uniform(Hash(c.seed, 0xca3ull), 0, 2 * M_PI);
  const int64_t t0 = route.front().time_ns;
  const std::vector<double> travelled = TravelledDistance(route);
  // The attitude's waves: wavelengths in metres, a phase per axis and wave.
  const double waves_m[3] = {41.0, 97.0, 251.0};
  double phase[2][3];
  for (uint64_t axis = 0; axis < 2; ++axis)
    for (uint64_t k = 0; k < 3; ++k) phase[axis][k] = Uniform(Hash(c.seed, 0xa771ull + axis, k), 0, 2 * M_PI);
  auto attitude = [&](int axis, double s) {
    double a = 0.0;
    for (int k = 0; k < 3; ++k) a += std::sin(2 * M_PI * s / waves_m[k] + phase[axis][k]);
    return 0.5 * c.attitude_deg * a;
  };
  for (size_t i = 0; i < route.size(); ++i) {
    StampedPose& sp = route[i];
    const double w = 2 * M_PI * c.step_hz * (sp.time_ns - t0) * 1e-9;
    const double pitch = (c.pitch_deg + c.sway_deg * std::sin(w + ph_pitch) + attitude(0, travelled[i])) * deg;
    // Roll and yaw sway once per stride (two steps).
    const double roll = (c.roll_deg + 0.6 * c.sway_deg * std::sin(0.5 * w + ph_roll) + attitude(1, travelled[i])) * deg;
    const double yaw = c.yaw_sway_deg * std::sin(0.5 * w + ph_yaw) * deg;
    const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    sp.pose.linear() = sp.pose.linear() * tilt;
    sp.pose.translation().z() += c.bob_m * std::sin(w);
  }
  return route;
}

}  // namespace cairn::sim
