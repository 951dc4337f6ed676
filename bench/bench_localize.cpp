// Query latency on one core: descriptor, retrieval, trigger/verification,
// pose prior, end to end through Localize(), on a map grown to a target size.
//
//   bench_localize --map map.db --queries KITTI_DIR [--grow-to 10000] [--max-queries 200] [--rerank trigger]
//
// Growing: the stored submaps are replicated at distinct far-away positions
// (20 km apart) with their Scan Context bins jittered by +-5 cm, so the index
// holds that many distinct entries; replicas share the original's geometry.
// Latency depends on index size and on top-k work, not on which copy is hit.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <random>

#include "io/kitti.h"
#include "localize/localizer.h"
#include "ingest/ingest.h"

using namespace cairn;

namespace {

double Pct(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Localize latency on one core"};
  std::string map_path, queries_dir, rerank = "trigger";
  size_t grow_to = 10000, max_queries = 200;
  app.add_option("--map", map_path, "store built by cairn-map or cairn-eval")->required()->check(CLI::ExistingFile);
  app.add_option("--queries", queries_dir, "KITTI-layout query folder")->required();
  app.add_option("--grow-to", grow_to, "submaps in the index (replicas added)")->capture_default_str();
  app.add_option("--max-queries", max_queries, "queries timed")->capture_default_str();
  app.add_option("--rerank", rerank, "none, trigger, always")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto store = OpenSqliteStore({map_path});
  if (!store) return std::fprintf(stderr, "%s\n", store.error().c_str()), 2;
  auto records = (*store)->ListSubmapBlobs();
  if (!records || records->empty()) return std::fprintf(stderr, "no submaps in %s\n", map_path.c_str()), 2;
  MapStore& s = **store;
  PlaceConfig pc;
  PlaceMap map(pc, [&s](const std::string& id) -> Result<PointCloud> {
    const std::string original = id.rfind("copy", 0) == 0 ? id.substr(id.find('|') + 1) : id;
    auto r = s.GetSubmap(original);
    if (!r) return MakeError(r.error());
    return DecodeDraco(r->geometry);
  });
  for (const auto& r : *records)
    if (auto st = map.Add(r.meta, r.descriptors, r.local_features); !st)
      return std::fprintf(stderr, "%s\n", st.error().c_str()), 2;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> jitter(-0.05f, 0.05f);
  for (size_t k = 1; map.size() < grow_to; ++k) {
    for (const auto& r : *records) {
      if (map.size() >= grow_to) break;
      Submap meta = r.meta;
      meta.id = "copy" + std::to_string(k) + "|" + r.meta.id;
      meta.origin.translation().x() += 20000.0 * k;
      auto sc = DeserializeScanContext(r.descriptors.at(kScanContextKind), pc.scan_context.ring_key_harmonics).value();
      sc.bins = (sc.bins.array() + sc.bins.unaryExpr([&](float) { return jitter(rng); }).array()).max(0.f).matrix();
      auto d = r.descriptors;
      d[kScanContextKind] = SerializeScanContext(sc, pc.scan_context.max_radius_m);
      if (auto st = map.Add(meta, d, r.local_features); !st) return std::fprintf(stderr, "%s\n", st.error().c_str()), 2;
    }
  }
  auto seq = OpenKittiSequence(queries_dir);
  if (!seq) return std::fprintf(stderr, "%s\n", seq.error().c_str()), 2;
  LocalizerConfig lc;
  lc.rerank = rerank == "none" ? RerankMode::kNever : rerank == "always" ? RerankMode::kAlways : RerankMode::kTrigger;
  std::vector<double> total, desc, ret, ver, pose;
  size_t fired = 0;
  const size_t n = std::min(max_queries, seq->scan_paths.size());
  for (size_t i = 0; i < n; ++i) {
    const size_t idx = i * seq->scan_paths.size() / n;
    PlaceQuery q;
    q.scan = ReadKittiBin(seq->scan_paths[idx]).value();
    auto r = Localize(map, q, lc);
    if (!r) return std::fprintf(stderr, "%s\n", r.error().c_str()), 1;
    total.push_back(r->times.total_ms());
    desc.push_back(r->times.descriptor_ms);
    ret.push_back(r->times.retrieval_ms);
    ver.push_back(r->times.verification_ms);
    pose.push_back(r->times.pose_ms);
    fired += r->trigger_fired;
    std::fprintf(stderr, "\rquery %zu/%zu", i + 1, n);
  }
  std::fprintf(stderr, "\n");
  std::printf(
      "map: %zu submaps (%zu stored + replicas), index %.1f MiB; %zu queries, rerank %s, trigger fired %.0f%%\n",
      map.size(), records->size(), map.ring_index().MemoryBytes() / 1048576.0, n, rerank.c_str(),
      100.0 * fired / std::max<size_t>(n, 1));
  std::printf("| stage | p50 ms | p95 ms | p99 ms |\n|---|---|---|---|\n");
  const std::pair<const char*, std::vector<double>*> rows[] = {{"descriptor (SC + FPFH + GICP source)", &desc},
                                                               {"retrieval (HNSW + SC distance)", &ret},
                                                               {"trigger + verification", &ver},
                                                               {"pose prior (Umeyama + GICP)", &pose},
                                                               {"total", &total}};
  for (const auto& [name, v] : rows)
    std::printf("| %s | %.2f | %.2f | %.2f |\n", name, Pct(*v, 0.5), Pct(*v, 0.95), Pct(*v, 0.99));
  return 0;
}
