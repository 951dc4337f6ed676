// Rate-distortion of the learned codec (EncodeCloud -> latent blob) against
// the Draco geometry codec, on the same leveled clouds.
//
//   bench_compression [--model M] [--dataset FILE]... [--every K]... [--max M]...
//                     [--kitti-bin SCAN.bin]... [--code-bits 8,6,5,4] [--grid-sides 8,12,16]
//                     [--curves curves.json]
//
// --every / --max: once for all datasets, or once per --dataset in order.
//
// --dataset: files written by `cairn-map dataset` (already leveled and
// cropped); each file is one input set. --kitti-bin: raw KITTI scans,
// prepared as LeveledPlaceCloud does (isolated returns removed, leveled,
// 40 m horizontal crop); all of them together are one input set.
//
// Per set and method: bits per original point (blob bytes x 8 / original
// points, summed over the set), mean symmetric Chamfer distance
// 0.5 (mean_orig NN(orig -> rec) + mean_rec NN(rec -> orig)) and the p95 of
// orig -> rec, both averaged over clouds, and mean encode / decode ms per
// cloud (one thread). Draco is xyz only (intensity_bits 0).
//
// --code-bits: a learned rate-distortion curve without retraining. For each
// b, the 8-bit codes of EncodeCloud are requantized to their top b bits
// (q = code >> (8 - b)); the blob stores q (so Draco's entropy coder sees the
// 2^b alphabet) and the decoder feeds DecodeLatent the centre of q's bin,
// (q << (8 - b)) + (1 << (7 - b)) (the code itself for b = 8). The encode
// time of every b includes the one shared EncodeCloud.
//
// --grid-sides: the decoder's sampling density (DecodeConfig::grid_side;
// side^2 points per cell; default: the trained fold). The blob is the same
// for every side; only the decoded cloud changes. Rows report decoded points
// per original point, since a denser reconstruction lowers NN(orig -> rec),
// and both halves of the Chamfer distance, so that one sees whether the
// added points lie on the surface (rec -> orig does not grow).
//
// Per learned point, learned bytes / Draco bytes at equal Chamfer: the Draco
// sweep linearly interpolated in (Chamfer, log bytes); n/a outside its range.
//
// --curves: the Chamfer vs bits/point curves as JSON, for
// `tools/plot_eval.py --compression FILE` (NaN and infinity as null):
//   {"format": "cairn-compression-curves", "version": 1,
//    "sets": [{"name", "series": [{"label", "method": "draco" | "learned",
//              "grid_side" (learned only), "rows": [row names],
//              "bits_per_point": [...], "chamfer_m": [...], "p95_m": [...]}, ...]}, ...],
//    "reference": {"label", "bits_per_point": [...], "chamfer_m": [...]}}
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "codec/draco_codec.h"
#include "codec/latent_codec.h"
#include "geometry/kdtree.h"
#include "geometry/voxel.h"
#include "io/kitti.h"
#include "learned/learned_model.h"
#include "localize/place_map.h"

using namespace cairn;
using Points = std::vector<Eigen::Vector3f>;

namespace {

constexpr double kDracoErrors[] = {0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4};
// Deep Compression for PCD (Wiesmann et al., RA-L 2021), KITTI: bits/point, Chamfer m.
constexpr double kAnchor[][2] = {{0.068, 0.102}, {0.154, 0.084}, {0.422, 0.068}, {0.595, 0.064}};
// PlaceConfig defaults (core/localize/place_map.h), repeated here so the
// bench does not link the place-recognition library.

double NowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct InputSet {
  std::string name, note;
  std::vector<Points> clouds;
  size_t points() const {
    size_t n = 0;
    for (const auto& c : clouds) n += c.size();
    return n;
  }
};

// "CRNDSET1", u32 count, then per submap f64 pose[12], f64 travel_m, u32 n, f32 xyz[n][3].
Result<InputSet> ReadDataset(const std::string& path, int every, int max_clouds) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return MakeError("cannot open dataset " + path);
  char magic[8];
  uint32_t count = 0;
  if (!f.read(magic, 8) || std::string(magic, 8) != "CRNDSET1" || !f.read(reinterpret_cast<char*>(&count), 4))
    return MakeError(path + ": not a `cairn-map dataset` file (magic CRNDSET1 missing)");
  InputSet set;
  set.name = std::filesystem::path(path).filename().string();
  for (uint32_t s = 0; s < count && (max_clouds <= 0 || static_cast<int>(set.clouds.size()) < max_clouds); ++s) {
    double pose[13];
    uint32_t n = 0;
    if (!f.read(reinterpret_cast<char*>(pose), sizeof pose) || !f.read(reinterpret_cast<char*>(&n), 4))
      return MakeError(path + ": truncated at submap " + std::to_string(s) + " of " + std::to_string(count));
    if (s % every != 0) {
      f.seekg(12 * static_cast<std::streamoff>(n), std::ios::cur);
      continue;
    }
    Points p(n);
    if (!f.read(reinterpret_cast<char*>(p.data()), 12 * static_cast<std::streamsize>(n)))
      return MakeError(path + ": truncated in the points of submap " + std::to_string(s));
    set.clouds.push_back(std::move(p));
  }
  set.note = "every " + std::to_string(every) + (every == 1 ? "" : "th") + " of " + std::to_string(count) + " submaps" +
             (max_clouds > 0 ? ", at most " + std::to_string(max_clouds) : "");
  return set;
}

// The scan as the server's descriptors see a submap (LeveledPlaceCloud).
Result<Points> ReadLeveledScan(const std::string& path) {
  auto scan = ReadKittiBin(path);
  if (!scan) return MakeError(scan.error());
  return LeveledPlaceCloud(*scan, PlaceConfig{}).xyz;
}

// Nearest-neighbour distances of every query point to `reference`.
std::vector<float> NnDistances(const Points& query, const Points& reference) {
  std::vector<float> d(query.size(), std::numeric_limits<float>::infinity());
  if (reference.empty()) return d;
  const KdTree3 tree(reference);
  uint32_t idx;
  float d2;
  for (size_t i = 0; i < query.size(); ++i)
    if (tree.Knn(query[i], 1, &idx, &d2) == 1) d[i] = std::sqrt(d2);
  return d;
}

double Mean(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

struct Quality {
  double chamfer = 0, p95 = 0;
  double orig_to_rec = 0, rec_to_orig = 0;  // the two halves: coverage of the original, accuracy of the decoded
};
Quality Compare(const Points& original, const Points& reconstruction) {
  std::vector<float> fwd = NnDistances(original, reconstruction);
  const std::vector<float> back = NnDistances(reconstruction, original);
  Quality q;
  q.orig_to_rec = Mean(fwd);
  q.rec_to_orig = back.empty() ? std::numeric_limits<double>::infinity() : Mean(back);
  q.chamfer = 0.5 * (q.orig_to_rec + q.rec_to_orig);
  if (!fwd.empty()) {
    const size_t k = std::min(fwd.size() - 1, static_cast<size_t>(std::ceil(0.95 * fwd.size())) - 1);
    std::nth_element(fwd.begin(), fwd.begin() + static_cast<std::ptrdiff_t>(k), fwd.end());
    q.p95 = fwd[k];
  }
  return q;
}

// Sums over the clouds of a set for one method.
struct Row {
  std::string name;
  int side = 0;  // learned: decoder grid side
  double bytes = 0, points = 0, chamfer = 0, p95 = 0, enc_ms = 0, dec_ms = 0, cells = 0, decoded = 0;
  double orig_to_rec = 0, rec_to_orig = 0;
  int clouds = 0;
  void Add(size_t blob_bytes, size_t n, const Quality& q, double enc, double dec) {
    bytes += blob_bytes, points += n, chamfer += q.chamfer, p95 += q.p95, enc_ms += enc, dec_ms += dec, ++clouds;
    orig_to_rec += q.orig_to_rec, rec_to_orig += q.rec_to_orig;
  }
  double bpp() const { return points > 0 ? 8 * bytes / points : 0; }
  double mean_chamfer() const { return clouds ? chamfer / clouds : 0; }
};

struct SetResult {
  std::string name;
  std::vector<Row> learned;  // per --grid-sides value, per --code-bits value, in that order
  std::vector<Row> draco;
};

// The stored form at b bits: every code replaced by its top b bits.
LatentCloud RequantizeCodes(const LatentCloud& latent, int bits) {
  LatentCloud out = latent;
  for (uint8_t& c : out.codes) c = static_cast<uint8_t>(c >> (8 - bits));
  return out;
}
// What the decoder feeds DecodeLatent: the centre of each b-bit bin.
void DequantizeCodes(LatentCloud& latent, int bits) {
  if (bits >= 8) return;
  for (uint8_t& c : latent.codes) c = static_cast<uint8_t>((c << (8 - bits)) + (1 << (7 - bits)));
}

Result<SetResult> RunSet(const InputSet& set, const LearnedModel& model, const std::vector<int>& code_bits,
                         const std::vector<int>& sides) {
  SetResult r;
  r.name = set.name;
  for (int g : sides)
    for (int b : code_bits)
      r.learned.push_back(
          {"learned " + std::to_string(b) + "b" + (sides.size() > 1 ? " g" + std::to_string(g) : ""), g});
  for (double e : kDracoErrors) {
    char name[32];
    std::snprintf(name, sizeof name, "draco %.2f m", e);
    r.draco.push_back({name});
  }
  for (size_t c = 0; c < set.clouds.size(); ++c) {
    std::fprintf(stderr, "\r%s: cloud %zu/%zu", set.name.c_str(), c + 1, set.clouds.size());
    const Points& pts = set.clouds[c];

    double t0 = NowMs();
    const LatentCloud latent = EncodeCloud(model, pts).latent;
    const double encode_cloud_ms = NowMs() - t0;
    double t1, t2;
    for (size_t k = 0; k < r.learned.size(); ++k) {
      const int b = code_bits[k % code_bits.size()];
      const std::string where = set.name + " cloud " + std::to_string(c) + " " + r.learned[k].name + ": ";
      t0 = NowMs();
      const LatentCloud stored = RequantizeCodes(latent, b);
      auto blob = EncodeLatentBlob(stored);
      t1 = NowMs();
      if (!blob) return MakeError(where + blob.error());
      auto back = DecodeLatentBlob(*blob);
      if (!back) return MakeError(where + back.error());
      if (back->codes != stored.codes || back->keys != stored.keys)
        return MakeError(where + "latent blob did not round-trip the requantized codes");
      DequantizeCodes(*back, b);
      const Points rec = DecodeLatent(model, *back, DecodeConfig{r.learned[k].side});
      t2 = NowMs();
      r.learned[k].Add(blob->size(), pts.size(), Compare(pts, rec), encode_cloud_ms + (t1 - t0), t2 - t1);
      r.learned[k].cells += latent.size();
      r.learned[k].decoded += rec.size();
    }

    PointCloud cloud;
    cloud.xyz = pts;
    cloud.intensity.assign(pts.size(), 0.f);
    for (size_t k = 0; k < r.draco.size(); ++k) {
      DracoEncodeConfig cfg;
      cfg.max_error_m = kDracoErrors[k];
      cfg.intensity_bits = 0;  // xyz only, like the learned codec
      t0 = NowMs();
      auto d = EncodeDraco(cloud, cfg);
      t1 = NowMs();
      if (!d) return MakeError(set.name + " cloud " + std::to_string(c) + ": " + d.error());
      auto dec = DecodeDraco(*d);
      t2 = NowMs();
      if (!dec) return MakeError(set.name + " cloud " + std::to_string(c) + ": " + dec.error());
      r.draco[k].Add(d->size(), pts.size(), Compare(pts, dec->xyz), t1 - t0, t2 - t1);
    }
  }
  std::fprintf(stderr, "\n");
  return r;
}

void PrintRow(const Row& r) {
  const double n = std::max(1, r.clouds);
  std::printf("%-14s %9.4f %11.4f %8.4f %9.1f %9.1f %12.0f", r.name.c_str(), r.bpp(), r.mean_chamfer(), r.p95 / n,
              r.enc_ms / n, r.dec_ms / n, r.bytes / n);
}

// Draco bytes at `chamfer`, linearly interpolated in (Chamfer, log bytes)
// between the two sweep rows around it; nullopt outside the sweep's range.
struct Interpolated {
  double bytes;
  const Row *lo, *hi;
};
std::optional<Interpolated> DracoBytesAtChamfer(const std::vector<Row>& draco, double chamfer) {
  std::vector<const Row*> rows;
  for (const Row& d : draco)
    if (d.clouds > 0 && d.bytes > 0 && std::isfinite(d.mean_chamfer())) rows.push_back(&d);
  std::sort(rows.begin(), rows.end(), [](const Row* a, const Row* b) { return a->mean_chamfer() < b->mean_chamfer(); });
  if (!std::isfinite(chamfer)) return std::nullopt;
  for (size_t i = 0; i + 1 < rows.size(); ++i) {
    const double c0 = rows[i]->mean_chamfer(), c1 = rows[i + 1]->mean_chamfer();
    if (chamfer < c0 || chamfer > c1) continue;
    const double t = c1 > c0 ? (chamfer - c0) / (c1 - c0) : 0.0;
    const double lb = (1 - t) * std::log(rows[i]->bytes) + t * std::log(rows[i + 1]->bytes);
    return Interpolated{std::exp(lb), rows[i], rows[i + 1]};
  }
  if (rows.size() == 1 && chamfer == rows[0]->mean_chamfer()) return Interpolated{rows[0]->bytes, rows[0], rows[0]};
  return std::nullopt;
}

void PrintSet(const InputSet& set, const SetResult& r, const LearnedModel& model) {
  const size_t n = set.points();
  std::printf("\n== %s: %zu clouds (%s), %zu points, %.0f points/cloud ==\n", set.name.c_str(), set.clouds.size(),
              set.note.c_str(), n, set.clouds.empty() ? 0.0 : double(n) / set.clouds.size());
  std::printf("%-14s %9s %11s %8s %9s %9s %12s\n", "method", "bits/pt", "chamfer_m", "p95_m", "enc_ms", "dec_ms",
              "bytes/cloud");
  for (const Row& l : r.learned) {
    PrintRow(l);
    const double n = std::max(1, l.clouds);
    std::printf(
        "   (%.0f cells/cloud, %.2f bits/cell, voxel %.2f m, dc %d, %d pts/cell decoded: %.2f per original;"
        " orig->rec %.4f, rec->orig %.4f m)\n",
        l.cells / n, l.cells > 0 ? 8 * l.bytes / l.cells : 0.0, model.config.voxel_m, model.config.code_bytes,
        l.side * l.side, l.points > 0 ? l.decoded / l.points : 0.0, l.orig_to_rec / n, l.rec_to_orig / n);
  }
  for (const Row& d : r.draco) {
    PrintRow(d);
    std::printf("\n");
  }
  std::printf("anchor (Deep Compression, KITTI): 0.068/0.102 m, 0.154/0.084, 0.422/0.068, 0.595/0.064\n");
  for (const Row& l : r.learned) {
    const Row* closest = nullptr;
    for (const Row& d : r.draco)
      if (!closest ||
          std::abs(d.mean_chamfer() - l.mean_chamfer()) < std::abs(closest->mean_chamfer() - l.mean_chamfer()))
        closest = &d;
    if (closest && closest->bytes > 0)
      std::printf("%s bytes / Draco bytes at the closest Chamfer (%s, %.4f vs %.4f m): %.3f\n", l.name.c_str(),
                  closest->name.c_str(), closest->mean_chamfer(), l.mean_chamfer(), l.bytes / closest->bytes);
  }
  std::printf("learned bytes / Draco bytes at equal Chamfer (Draco sweep interpolated in Chamfer, log bytes):\n");
  for (const Row& l : r.learned) {
    const auto at = DracoBytesAtChamfer(r.draco, l.mean_chamfer());
    if (!at) {
      std::printf("  %-12s chamfer %.4f m: n/a (outside the Draco sweep's Chamfer range)\n", l.name.c_str(),
                  l.mean_chamfer());
      continue;
    }
    const double n = std::max(1, l.clouds);
    std::printf("  %-12s chamfer %.4f m: %8.0f vs %8.0f bytes/cloud (between %s and %s): %.3f\n", l.name.c_str(),
                l.mean_chamfer(), l.bytes / n, at->bytes / n, at->lo->name.c_str(), at->hi->name.c_str(),
                l.bytes / at->bytes);
  }
}

using ojson = nlohmann::ordered_json;  // keeps the documented key order

ojson Number(double v) { return std::isfinite(v) ? ojson(v) : ojson(nullptr); }

// One plotted curve: rows of one method, in sweep order.
ojson SeriesJson(const std::string& label, const char* method, const Row* first, const Row* last) {
  ojson rows = ojson::array(), bpp = ojson::array(), chamfer = ojson::array(), p95 = ojson::array();
  for (const Row* r = first; r != last; ++r) {
    rows.push_back(r->name);
    bpp.push_back(Number(r->bpp()));
    chamfer.push_back(Number(r->mean_chamfer()));
    p95.push_back(Number(r->p95 / std::max(1, r->clouds)));
  }
  ojson j = ojson::object();
  j["label"] = label;
  j["method"] = method;
  if (first != last && std::string(method) == "learned") j["grid_side"] = first->side;
  j["rows"] = std::move(rows);
  j["bits_per_point"] = std::move(bpp);
  j["chamfer_m"] = std::move(chamfer);
  j["p95_m"] = std::move(p95);
  return j;
}

// Draco, then one learned curve per decoder grid side over the code widths.
ojson SetJson(const SetResult& r) {
  ojson series = ojson::array();
  series.push_back(SeriesJson("draco", "draco", r.draco.data(), r.draco.data() + r.draco.size()));
  for (size_t first = 0; first < r.learned.size();) {
    const int side = r.learned[first].side;
    size_t last = first;
    while (last < r.learned.size() && r.learned[last].side == side) ++last;
    series.push_back(SeriesJson("learned, " + std::to_string(side * side) + " pts/cell", "learned",
                                r.learned.data() + first, r.learned.data() + last));
    first = last;
  }
  ojson j = ojson::object();
  j["name"] = r.name;
  j["series"] = std::move(series);
  return j;
}

Status WriteCurves(const std::vector<SetResult>& results, const std::string& path) {
  ojson sets = ojson::array();
  for (const SetResult& r : results) sets.push_back(SetJson(r));
  ojson reference = ojson::object(), bpp = ojson::array(), chamfer = ojson::array();
  for (const auto& a : kAnchor) bpp.push_back(a[0]), chamfer.push_back(a[1]);
  reference["label"] = "Deep Compression (KITTI)";
  reference["bits_per_point"] = std::move(bpp);
  reference["chamfer_m"] = std::move(chamfer);
  ojson j = ojson::object();
  j["format"] = "cairn-compression-curves";  // lets tools/plot_eval.py reject other JSON files
  j["version"] = 1;
  j["sets"] = std::move(sets);
  j["reference"] = std::move(reference);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return MakeError("cannot open --curves file " + path + " for writing (does its folder exist?)");
  out << j.dump(1) << "\n";
  out.flush();
  if (!out) return MakeError("error writing --curves file " + path);
  return Status::Ok();
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_path = CAIRN_SOURCE_DIR "/models/cairn-learned.safetensors", curves;
  std::vector<std::string> datasets, scans;
  std::vector<int> every{1}, max_clouds{0};  // one value for all datasets, or one per --dataset
  CLI::App app{"Learned codec vs Draco: bits per point and Chamfer distance"};
  app.add_option("--model", model_path, "learned weights (safetensors)")->capture_default_str();
  app.add_option("--dataset", datasets, "`cairn-map dataset` file (repeatable; one input set each)")
      ->check(CLI::ExistingFile);
  app.add_option("--every", every, "take every K-th submap (once for all datasets, or once per --dataset)")
      ->check(CLI::PositiveNumber);
  app.add_option("--max", max_clouds, "at most M submaps per dataset, 0: all (once, or once per --dataset)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--kitti-bin", scans, "KITTI velodyne .bin scan (repeatable; together one input set)")
      ->check(CLI::ExistingFile);
  std::vector<int> code_bits{8, 6, 5, 4};
  app.add_option("--code-bits", code_bits, "learned code widths to evaluate, comma separated (requantized from 8 bits)")
      ->delimiter(',')
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  std::vector<int> sides;
  app.add_option("--grid-sides", sides,
                 "decoder grid sides to evaluate, comma separated (side^2 points per cell; default: the trained fold)")
      ->delimiter(',')
      ->check(CLI::Range(1, 64));
  app.add_option("--curves", curves,
                 "write the Chamfer vs bits/point curves as JSON (plot: tools/plot_eval.py --compression FILE)");
  CLI11_PARSE(app, argc, argv);
  if (code_bits.empty()) {
    std::fprintf(stderr, "bench_compression: --code-bits needs at least one width in 1..8\n");
    return 2;
  }
  if (datasets.empty() && scans.empty()) {
    std::fprintf(stderr, "bench_compression: give at least one --dataset or --kitti-bin\n");
    return 2;
  }
  for (auto* v : {&every, &max_clouds})
    if (v->size() != 1 && v->size() != datasets.size()) {
      std::fprintf(stderr, "bench_compression: give --every and --max once, or once per --dataset\n");
      return 2;
    }
  auto model = LoadLearnedModel(model_path);
  if (!model) {
    std::fprintf(stderr, "bench_compression: %s\n(pass --model with trained weights)\n", model.error().c_str());
    return 2;
  }
  std::printf("model %s: voxel %.2f m, dc %d, fold %d\n", model_path.c_str(), model->config.voxel_m,
              model->config.code_bytes, model->config.decoder_side);
  if (sides.empty()) sides.push_back(model->config.decoder_side);

  std::vector<InputSet> sets;
  for (size_t i = 0; i < datasets.size(); ++i) {
    const std::string& path = datasets[i];
    auto s = ReadDataset(path, every[every.size() == 1 ? 0 : i], max_clouds[max_clouds.size() == 1 ? 0 : i]);
    if (!s) {
      std::fprintf(stderr, "bench_compression: %s\n", s.error().c_str());
      return 2;
    }
    sets.push_back(std::move(s).value());
  }
  if (!scans.empty()) {
    InputSet s;
    s.name = "kitti scans";
    s.note = "leveled, " + std::to_string(static_cast<int>(PlaceConfig{}.query_radius_m)) + " m crop:";
    for (const auto& path : scans) {
      auto p = ReadLeveledScan(path);
      if (!p) {
        std::fprintf(stderr, "bench_compression: %s\n", p.error().c_str());
        return 2;
      }
      s.note += " " + std::filesystem::path(path).filename().string();
      s.clouds.push_back(std::move(p).value());
    }
    sets.push_back(std::move(s));
  }

  std::vector<SetResult> results;
  for (const InputSet& set : sets) {
    auto r = RunSet(set, *model, code_bits, sides);
    if (!r) {
      std::fprintf(stderr, "\nbench_compression: %s\n", r.error().c_str());
      return 1;
    }
    PrintSet(set, *r, *model);
    std::fflush(stdout);
    results.push_back(std::move(r).value());
  }
  if (!curves.empty()) {
    if (auto st = WriteCurves(results, curves); !st) {
      std::fprintf(stderr, "bench_compression: %s\n", st.error().c_str());
      return 1;
    }
    std::printf("\ncurves: %s (figure: tools/plot_eval.py --compression %s)\n", curves.c_str(), curves.c_str());
  }
  return 0;
}
