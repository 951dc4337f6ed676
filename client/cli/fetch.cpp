// cairn fetch: the region's submaps as PLY files, one per submap.
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>

#include "api/convert.h"
#include "commands.h"
#include "io/ply.h"

namespace cairn::cli {
namespace {

constexpr uint32_t kMaxPointsPerSubmap = 5'000'000;

Result<Eigen::Vector2d> ParseXY(const std::string& s) {
  const auto comma = s.find(',');
  Eigen::Vector2d xy;
  auto parse = [](std::string_view v, double* out) {
    auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), *out);
    return ec == std::errc() && end == v.data() + v.size() && std::isfinite(*out);
  };
  if (comma == std::string::npos || !parse(std::string_view(s).substr(0, comma), &xy.x()) ||
      !parse(std::string_view(s).substr(comma + 1), &xy.y()))
    return MakeError("--around '" + s + "': expected X,Y in metres, e.g. --around 120.5,-40");
  return xy;
}

// One file per id that cannot collide with another id's or leave the
// folder: every byte but [A-Za-z0-9_-] and a non-leading '.' is written as
// %XX, so 's/a/b' -> 's%2Fa%2Fb' and 's_a/b' -> 's_a%2Fb' (reversible).
std::string FileName(const std::string& id, const std::string& format) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string f;
  for (size_t i = 0; i < id.size(); ++i) {
    const unsigned char ch = static_cast<unsigned char>(id[i]);
    if (std::isalnum(ch) || ch == '_' || ch == '-' || (ch == '.' && i > 0)) {
      f += static_cast<char>(ch);
    } else {
      f += '%';
      f += kHex[ch >> 4];
      f += kHex[ch & 15];
    }
  }
  return f + "." + format;
}

// The submap's points from its geometry, or (model given) from its latent
// cloud, in the submap's own frame.
Result<PointCloud> SubmapPoints(const v1::Submap& s, const LearnedModel* model, int grid_side) {
  Result<PointCloud> cloud = MakeError("submap " + s.id() + " came without learned features");
  if (!model)
    cloud = api::DecodeCloud(s.geometry(), kMaxPointsPerSubmap, "submap " + s.id() + " geometry");
  else if (s.learned_features_size() > 0)
    cloud = api::DecodeLatentFeatures(*model, s.learned_features(0), kMaxPointsPerSubmap,
                                      "submap " + s.id() + " learned_features[0]", DecodeConfig{grid_side});
  return cloud;
}

// Map frame: x y z as doubles, since map coordinates (UTM: 5e6 m) are
// beyond float32's centimetres; the submap frame stays float32.
Status WriteSubmapFile(const std::string& path, const std::string& format, const PointCloud& cloud, const v1::Submap& s,
                       bool map_frame) {
  if (!map_frame) return format == "pcd" ? WritePcd(path, cloud) : WritePly(path, cloud);
  auto origin = api::ToPose(s.origin(), "submap " + s.id() + " origin");
  if (!origin) return MakeError(origin.error());
  return format == "pcd" ? WritePcdInFrame(path, cloud, *origin) : WritePlyInFrame(path, cloud, *origin);
}

}  // namespace

int RunFetch(const GlobalOptions& g, const FetchOptions& o) {
  auto xy = ParseXY(o.around);
  if (!xy) return ReportBadInput(xy.error());
  std::error_code ec;
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) return ReportBadInput(o.out_dir + ": cannot create the folder: " + ec.message());

  std::optional<LearnedModel> model;
  if (o.encoding == "learned") {
    if (o.model.empty()) return ReportBadInput("--encoding learned needs --model (the server's learned weights)");
    auto m = LoadLearnedModel(o.model);
    if (!m) return ReportBadInput("--model: " + m.error());
    model = std::move(m).value();
  }
  client::Client c(MakeClientConfig(g));
  client::RegionCache region(c, model ? v1::SUBMAP_ENCODING_LEARNED : v1::SUBMAP_ENCODING_DRACO);
  if (auto st = region.UpdateCircle(xy->x(), xy->y(), o.radius_m); !st.ok()) return ReportRpcError(g, "fetch", st);
  if (region.submaps().empty()) {
    std::fprintf(stderr, "cairn fetch: no committed submaps within %.1f m of (%.1f, %.1f)\n", o.radius_m, xy->x(),
                 xy->y());
    return kExitOk;
  }
  size_t bytes = 0;
  for (const auto& [id, submap] : region.submaps()) {
    auto cloud = SubmapPoints(submap, model ? &*model : nullptr, o.decode_grid);
    if (!cloud) {
      std::fprintf(stderr, "cairn fetch: %s\n", cloud.error().c_str());
      return kExitError;
    }
    const std::string path = (std::filesystem::path(o.out_dir) / FileName(id, o.format)).string();
    const Status st = WriteSubmapFile(path, o.format, *cloud, submap, o.frame == "map");
    if (!st.ok()) return ReportBadInput(st.error());
    const size_t got = model ? submap.learned_features(0).data().size() : submap.geometry().draco().blob().size();
    bytes += got;
    std::printf("%s  %zu points  %s frame  %zu bytes %s\n", path.c_str(), cloud->size(), o.frame.c_str(), got,
                o.encoding.c_str());
  }
  std::printf("%zu submaps, %zu bytes of %s geometry\n", region.submaps().size(), bytes, o.encoding.c_str());
  return kExitOk;
}

}  // namespace cairn::cli
