#include "sim/realism.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace cairn::sim {

const std::vector<double>& RangeEdges() {
  static const std::vector<double> e = {0, 5, 10, 20, 30, 40, 60, 80, std::numeric_limits<double>::infinity()};
  return e;
}

ScanStats ComputeStats(const PointCloud& cloud, const StatsConfig& config) {
  const auto& edges = RangeEdges();
  const size_t rings = config.elevation_deg.size();
  ScanStats s;
  s.points = static_cast<double>(cloud.size());
  s.range_fraction.assign(edges.size() - 1, 0.0);
  s.intensity_fraction.assign(10, 0.0);
  s.ring_points.assign(rings, 0.0);
  if (cloud.empty()) return s;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.xyz[i];
    const double r = p.norm();
    const size_t b = std::upper_bound(edges.begin(), edges.end(), r) - edges.begin() - 1;
    s.range_fraction[std::min(b, s.range_fraction.size() - 1)] += 1;
    const float in = cloud.intensity[i];
    s.intensity_fraction[std::clamp(static_cast<int>(in * 10), 0, 9)] += 1;
    s.ground_fraction += p.z() < config.ground_z_m;
    s.mean_range += r;
    s.mean_intensity += in;
    if (rings == 0) continue;
    size_t ring = 0;
    if (cloud.has_ring()) {
      ring = cloud.ring[i];
    } else {  // nearest beam by elevation
      const float el = static_cast<float>(std::atan2(p.z(), std::hypot(p.x(), p.y())) * 180.0 / M_PI);
      float best = std::numeric_limits<float>::max();
      for (size_t k = 0; k < rings; ++k)
        if (std::abs(config.elevation_deg[k] - el) < best) best = std::abs(config.elevation_deg[k] - el), ring = k;
    }
    if (ring < rings) s.ring_points[ring] += 1;
  }
  const double n = s.points;
  for (auto& v : s.range_fraction) v /= n;
  for (auto& v : s.intensity_fraction) v /= n;
  s.ground_fraction /= n;
  s.mean_range /= n;
  s.mean_intensity /= n;
  return s;
}

ScanStats Average(const std::vector<ScanStats>& all) {
  ScanStats a;
  if (all.empty()) return a;
  a = all.front();
  auto add = [](std::vector<double>& x, const std::vector<double>& y) {
    for (size_t i = 0; i < x.size() && i < y.size(); ++i) x[i] += y[i];
  };
  for (size_t k = 1; k < all.size(); ++k) {
    const ScanStats& s = all[k];
    a.points += s.points;
    a.ground_fraction += s.ground_fraction;
    a.mean_range += s.mean_range;
    a.mean_intensity += s.mean_intensity;
    add(a.range_fraction, s.range_fraction);
    add(a.intensity_fraction, s.intensity_fraction);
    add(a.ring_points, s.ring_points);
  }
  const double n = static_cast<double>(all.size());
  a.points /= n;
  a.ground_fraction /= n;
  a.mean_range /= n;
  a.mean_intensity /= n;
  for (auto* v : {&a.range_fraction, &a.intensity_fraction, &a.ring_points})
    for (auto& x : *v) x /= n;
  return a;
}

std::string FormatStatsTable(const std::vector<std::pair<std::string, ScanStats>>& cols) {
  std::string out;
  char buf[256];
  auto row = [&](const std::string& label, auto value) {
    std::snprintf(buf, sizeof buf, "| %-26s", label.c_str());
    out += buf;
    for (const auto& [name, s] : cols) {
      std::snprintf(buf, sizeof buf, " | %14s", value(s).c_str());
      out += buf;
    }
    out += " |\n";
  };
  auto fmt = [](const char* f, double v) {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return std::string(b);
  };
  std::snprintf(buf, sizeof buf, "| %-26s", "statistic");
  out += buf;
  for (const auto& c : cols) {
    std::snprintf(buf, sizeof buf, " | %14s", c.first.c_str());
    out += buf;
  }
  out += " |\n|" + std::string(28, '-');
  for (size_t i = 0; i < cols.size(); ++i) out += "|" + std::string(16, '-');
  out += "|\n";
  row("points per scan", [&](const ScanStats& s) { return fmt("%.0f", s.points); });
  row("ground fraction (z<-1.4m)", [&](const ScanStats& s) { return fmt("%.3f", s.ground_fraction); });
  row("mean range [m]", [&](const ScanStats& s) { return fmt("%.2f", s.mean_range); });
  const auto& e = RangeEdges();
  for (size_t b = 0; b + 1 < e.size(); ++b) {
    const std::string label = std::isinf(e[b + 1]) ? "range >" + fmt("%.0f", e[b]) + " m"
                                                   : "range " + fmt("%.0f", e[b]) + "-" + fmt("%.0f", e[b + 1]) + " m";
    row(label, [&](const ScanStats& s) { return fmt("%.3f", s.range_fraction[b]); });
  }
  row("mean intensity", [&](const ScanStats& s) { return fmt("%.3f", s.mean_intensity); });
  for (int b = 0; b < 10; ++b)
    row("intensity " + fmt("%.1f", b / 10.0) + "-" + fmt("%.1f", (b + 1) / 10.0),
        [&](const ScanStats& s) { return fmt("%.3f", s.intensity_fraction[b]); });
  const size_t rings = cols.empty() ? 0 : cols.front().second.ring_points.size();
  for (size_t g = 0; g < rings; g += 8) {
    const size_t g1 = std::min(rings, g + 8);
    row("points/ring, rings " + std::to_string(g) + "-" + std::to_string(g1 - 1), [&](const ScanStats& s) {
      double sum = 0;
      for (size_t k = g; k < g1 && k < s.ring_points.size(); ++k) sum += s.ring_points[k];
      return fmt("%.0f", sum / static_cast<double>(g1 - g));
    });
  }
  return out;
}

}  // namespace cairn::sim
