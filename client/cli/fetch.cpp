// cairn fetch: the region's submaps as PLY files, one per submap.
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>

#include "client/convert.h"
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

// Submap ids may contain '/', which would become folders.
std::string FileName(const std::string& id, const std::string& format) {
  std::string f = id;
  for (char& ch : f)
    if (ch == '/' || ch == '\\') ch = '_';
  return f + "." + format;
}

// The submap's points from its geometry, or (model given) from its latent cloud.
Result<PointCloud> SubmapPoints(const v1::Submap& s, bool map_frame, const LearnedModel* model, int grid_side) {
  Result<PointCloud> cloud = MakeError("submap " + s.id() + " came without learned features");
  if (!model) cloud = api::DecodeCloud(s.geometry(), kMaxPointsPerSubmap, "submap " + s.id() + " geometry");
  else if (s.learned_features_size() > 0)
    cloud = api::DecodeLatentFeatures(*model, s.learned_features(0), kMaxPointsPerSubmap,
                                      "submap " + s.id() + " learned_features[0]", DecodeConfig{grid_side});
  if (!cloud || !map_frame) return cloud;
  auto origin = api::ToPose(s.origin(), "submap " + s.id() + " origin");
  if (!origin) return MakeError(origin.error());
  const Eigen::Isometry3f to_map = origin->cast<float>();
  for (auto& p : cloud->xyz) p = to_map * p;
  return cloud;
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
    auto cloud = SubmapPoints(submap, o.frame == "map", model ? &*model : nullptr, o.decode_grid);
    if (!cloud) {
      std::fprintf(stderr, "cairn fetch: %s\n", cloud.error().c_str());
      return kExitError;
    }
    const std::string path = (std::filesystem::path(o.out_dir) / FileName(id, o.format)).string();
    const Status st = o.format == "pcd" ? WritePcd(path, *cloud) : WritePly(path, *cloud);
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
