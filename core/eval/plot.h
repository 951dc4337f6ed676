#pragma once
// Minimal PNG plots for evaluation reports, drawn into an RGB buffer with a
// built-in 5x7 bitmap font and written with libpng: line plots (PR curves,
// Recall@N) and top-down route maps. No antialiasing, so every series pixel
// has exactly its series colour.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "eval/metrics.h"

namespace cairn::eval {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

// Route-map category colours.
inline constexpr Rgb kCorrectColor{44, 160, 44};     // green
inline constexpr Rgb kWrongColor{214, 39, 40};       // red
inline constexpr Rgb kRejectedColor{150, 150, 150};  // grey
inline constexpr Rgb kDatabaseColor{150, 200, 240};  // light blue

// Distinct series colours (matplotlib's tab10), cycling.
Rgb SeriesColor(std::size_t index);

struct Series {
  std::string name;  // legend entry; empty = not in the legend
  std::vector<double> x, y;  // same length; a non-finite point breaks the line
  Rgb color = SeriesColor(0);
};

struct AxisRange {
  double min = 0.0, max = 1.0;
};

enum class LegendCorner { kTopRight, kTopLeft, kBottomRight, kBottomLeft, kNone };

struct LinePlotConfig {
  int width = 800, height = 600;  // pixels, each in [64, 8192]
  std::string title, x_label, y_label;
  std::optional<AxisRange> x_range, y_range;  // unset: data extent plus 5%
  bool markers = false;  // a dot at each point, for curves with few points
  int line_width = 2;
  LegendCorner legend = LegendCorner::kBottomRight;
};

Status WriteLinePlot(const std::vector<Series>& series, const LinePlotConfig& config, const std::string& path);

enum class PointCategory { kDatabase, kCorrect, kWrong, kRejected };

struct MapPoint {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  PointCategory category = PointCategory::kDatabase;
};

struct MapPlotConfig {
  int width = 800, height = 800;
  std::string title;
  std::string x_label = "x [m]", y_label = "y [m]";
  int point_radius = 3;  // queries; database points are one pixel smaller
  LegendCorner legend = LegendCorner::kTopRight;
};

// Top-down map with equal scaling on both axes. Drawn database first, then
// rejected, wrong, correct, so query outcomes sit on top of the map.
Status WriteRouteMap(const std::vector<MapPoint>& points, const MapPlotConfig& config, const std::string& path);

// Series helpers: x = recall, y = precision; x = N, y = Recall@N.
Series PrecisionRecallSeries(const std::vector<PrPoint>& curve, std::string name, Rgb color);
Series RecallAtNSeries(const RecallCurve& curve, std::string name, Rgb color);

}  // namespace cairn::eval
