// Query latency on one core: the stages of Localize() end to end, on a map
// grown to a target size, for the configuration before the fast path
// ("previous") and the current defaults, measured in the same run.
//
//   bench_localize --map map.db --queries KITTI_DIR [--grow-to 10000] [--max-queries 200] [--rerank trigger]
//                  [--learned-model models/cairn-learned.safetensors] [--descriptor auto]
//                  [--configs previous,default]
//
// Growing: the stored submaps are replicated at distinct far-away positions
// (20 km apart) with their Scan Context bins jittered by +-5 cm (Retriever
// descriptors by 1%), so the index holds that many distinct entries;
// replicas share the original's geometry and local features. Latency
// depends on index size and on top-k work, not on which copy is hit; the
// reliable share printed is not an accuracy figure: a copy at another place
// fits as well as the original, so the prior is (rightly) ambiguous.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <random>

#include "bench_util.h"
#include "ingest/ingest.h"
#include "io/kitti.h"
#include "learned/learned_model.h"
#include "localize/localizer.h"

using namespace cairn;

namespace {

using bench::Pct;

struct BenchConfig {
  std::string name;
  PlaceConfig place;
  LocalizerConfig localizer;
};

// The configuration this bench measured before the fast path: PCL's FPFH
// and the single-level GICP with every check of the pose prior off that
// came with the fast path.
BenchConfig Previous(const PlaceConfig& base, const LocalizerConfig& lc) {
  BenchConfig c{"previous", base, lc};
  c.place.local_features = kFpfhKind;
  c.place.retriever_query = {};  // the model's 24 yaws
  c.localizer.pose = PreviousPosePrior();
  return c;
}

struct Timings {
  std::vector<double> total, desc, ret, ver, pose, geom, prep, sc, retr, feat, src;
  size_t fired = 0, reliable = 0;
  std::map<std::string, size_t> reasons;  // of unreliable priors, by their first words
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Localize latency on one core"};
  std::string map_path, queries_dir, rerank = "trigger", model_path, descriptor = "auto";
  std::vector<std::string> config_names = {"previous", "default"};
  size_t grow_to = 10000, max_queries = 200;
  app.add_option("--map", map_path, "store built by cairn-map or cairn-eval")->required()->check(CLI::ExistingFile);
  app.add_option("--queries", queries_dir, "KITTI-layout query folder")->required();
  app.add_option("--grow-to", grow_to, "submaps in the index (replicas added)")->capture_default_str();
  app.add_option("--max-queries", max_queries, "queries timed")->capture_default_str();
  app.add_option("--rerank", rerank, "none, trigger, always")->capture_default_str();
  app.add_option("--learned-model", model_path, "weights: the server's learned path (as learned_model)");
  app.add_option("--descriptor", descriptor, "auto (fusion with a model, else scan_context), scan_context, retriever, fusion")
      ->capture_default_str();
  app.add_option("--configs", config_names, "previous (before the fast path), default")
      ->delimiter(',')
      ->capture_default_str();
  RetrieverQueryConfig rq = PlaceConfig{}.retriever_query;
  app.add_option("--retriever-yaws", rq.yaw_hypotheses, "yaw hypotheses of a query (0: the model's)")
      ->capture_default_str();
  app.add_option("--retriever-tokens", rq.max_tokens, "tokens of a query (0: the model's)")->capture_default_str();
  bench::AddKeepFreedMbOption(app);
  CLI11_PARSE(app, argc, argv);

  auto store = OpenSqliteStore({map_path});
  if (!store) return std::fprintf(stderr, "%s\n", store.error().c_str()), 2;
  auto records = (*store)->ListSubmapBlobs(IndexBlobs());
  if (!records || records->empty()) return std::fprintf(stderr, "no submaps in %s\n", map_path.c_str()), 2;
  MapStore& s = **store;
  PlaceConfig base;
  base.retriever_query = rq;
  if (!model_path.empty()) {
    auto m = LoadLearnedModel(model_path);
    if (!m) return std::fprintf(stderr, "%s\n", m.error().c_str()), 2;
    base.learned = std::make_shared<const LearnedModel>(std::move(m).value());
  }
  LocalizerConfig base_lc;
  base_lc.rerank =
      rerank == "none" ? RerankMode::kNever : rerank == "always" ? RerankMode::kAlways : RerankMode::kTrigger;
  std::vector<BenchConfig> configs;
  for (const auto& name : config_names) {
    if (name == "previous") configs.push_back(Previous(base, base_lc));
    else if (name == "default") configs.push_back({"default", base, base_lc});
    else return std::fprintf(stderr, "--configs: unknown '%s' (previous, default)\n", name.c_str()), 2;
  }
  auto seq = OpenKittiSequence(queries_dir);
  if (!seq) return std::fprintf(stderr, "%s\n", seq.error().c_str()), 2;
  const size_t n = std::min(max_queries, seq->scan_paths.size());
  std::vector<PointCloud> scans;
  for (size_t i = 0; i < n; ++i) {
    auto scan = ReadKittiBin(seq->scan_paths[i * seq->scan_paths.size() / n]);
    if (!scan) return std::fprintf(stderr, "%s\n", scan.error().c_str()), 2;
    scans.push_back(std::move(scan).value());
  }

  std::map<std::string, Timings> results;
  for (BenchConfig& bc : configs) {
    const auto t_build = std::chrono::steady_clock::now();
    auto original = [](const std::string& id) { return id.rfind("copy", 0) == 0 ? id.substr(id.find('|') + 1) : id; };
    GeometryLoader geometry = [&s, original](const std::string& id) -> Result<PointCloud> {
      auto r = s.GetSubmap(original(id));
      if (!r) return MakeError(r.error());
      return DecodeDraco(r->geometry);
    };
    // "previous" decodes and prepares every target; the defaults load the
    // registration cloud stored at ingest where the map has one.
    RegistrationLoader registration;
    if (bc.name != "previous")
      registration = [&s, original, &bc](const std::string& id) -> Result<GicpCloud> {
        auto r = s.GetSubmap(original(id));
        if (!r) return MakeError(r.error());
        return RegistrationTarget(*r, bc.place);
      };
    PlaceMap map(bc.place, geometry, registration);
    std::vector<std::map<std::string, std::string>> features;  // per record, of this config's recipe
    for (const auto& r : *records) {
      if (auto st = map.Add(r.meta, r.descriptors, r.local_features); !st)
        return std::fprintf(stderr, "%s\n", st.error().c_str()), 2;
      features.push_back({{bc.place.local_features, SerializeLocalFeatures(map.submap(map.size() - 1).features)}});
    }
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> jitter(-0.05f, 0.05f);
    for (size_t k = 1; map.size() < grow_to; ++k) {
      for (size_t ri = 0; ri < records->size() && map.size() < grow_to; ++ri) {
        const auto& r = (*records)[ri];
        Submap meta = r.meta;
        meta.id = "copy" + std::to_string(k) + "|" + r.meta.id;
        meta.origin.translation().x() += 20000.0 * k;
        auto sc =
            DeserializeScanContext(r.descriptors.at(kScanContextKind), bc.place.scan_context.ring_key_harmonics).value();
        sc.bins = (sc.bins.array() + sc.bins.unaryExpr([&](float) { return jitter(rng); }).array()).max(0.f).matrix();
        auto d = r.descriptors;
        d[kScanContextKind] = SerializeScanContext(sc, bc.place.scan_context.max_radius_m);
        for (const char* kind : {kRetrieverKind, kRetrieverScanKind}) {
          auto it = d.find(kind);
          if (it == d.end()) continue;
          auto v = DeserializeDescriptorVector(it->second);
          if (!v) continue;
          v->v += 0.01f * v->v.unaryExpr([&](float) { return jitter(rng); });
          v->v.normalize();
          it->second = SerializeDescriptorVector(*v);
        }
        if (auto st = map.Add(meta, d, features[ri]); !st)
          return std::fprintf(stderr, "%s\n", st.error().c_str()), 2;
      }
    }
    LocalizerConfig& lc = bc.localizer;
    if (descriptor == "auto") {
      lc.descriptor = map.retriever_complete() ? DescriptorKind::kFusion : DescriptorKind::kScanContext;
    } else {
      auto kind = ParseDescriptorKind(descriptor);
      if (!kind) return std::fprintf(stderr, "%s\n", kind.error().c_str()), 2;
      lc.descriptor = *kind;
    }
    std::fprintf(stderr, "%s: map of %zu submaps in %.1f s (%zu local features computed from geometry)\n",
                 bc.name.c_str(), map.size(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t_build).count(),
                 map.recomputed_features());
    Timings& t = results[bc.name];
    for (size_t i = 0; i < n; ++i) {
      PlaceQuery q;
      q.scan = scans[i];
      auto r = Localize(map, q, lc);
      if (!r) return std::fprintf(stderr, "%s\n", r.error().c_str()), 1;
      t.total.push_back(r->times.total_ms());
      t.desc.push_back(r->times.descriptor_ms);
      t.ret.push_back(r->times.retrieval_ms);
      t.ver.push_back(r->times.verification_ms);
      t.pose.push_back(r->times.pose_ms);
      t.geom.push_back(r->times.geometry_ms);
      t.prep.push_back(r->feature_times.prepare_ms);
      t.sc.push_back(r->feature_times.scan_context_ms);
      t.retr.push_back(r->feature_times.retriever_ms);
      t.feat.push_back(r->feature_times.local_features_ms);
      t.src.push_back(r->feature_times.registration_source_ms);
      t.fired += r->trigger_fired;
      t.reliable += r->prior.reliable;
      if (!r->prior.reliable) ++t.reasons[r->prior.reason.substr(0, r->prior.reason.find_first_of(":(0123456789"))];
      std::fprintf(stderr, "\r%s: query %zu/%zu", bc.name.c_str(), i + 1, n);
    }
    std::fprintf(stderr, "\n");
    std::printf(
        "%s: %zu submaps (%zu stored + replicas), index %.1f MiB; %zu queries, descriptor %s, rerank %s, local "
        "features %s, trigger fired %.0f%%, reliable priors %.0f%%\n",
        bc.name.c_str(), map.size(), records->size(),
        (map.ring_index().MemoryBytes() + map.retriever_index().MemoryBytes() +
         map.retriever_scan_index().MemoryBytes()) /
            1048576.0,
        n, ToString(lc.descriptor), rerank.c_str(), bc.place.local_features.c_str(), 100.0 * t.fired / std::max<size_t>(n, 1),
        100.0 * t.reliable / std::max<size_t>(n, 1));
    for (const auto& [why, count] : t.reasons) std::printf("  unreliable: %zu x %s\n", count, why.c_str());
  }

  std::printf("\n| stage | %s |\n|---|", [&] {
    std::string h;
    for (const auto& c : configs) h += (h.empty() ? "" : " | ") + c.name + " p50 / p99 ms";
    return h;
  }().c_str());
  for (size_t i = 0; i < configs.size(); ++i) std::printf("---|");
  std::printf("\n");
  const std::pair<const char*, std::vector<double> Timings::*> rows[] = {
      {"descriptor (all of the below)", &Timings::desc},
      {"- prepare (range, voxel, isolated, leveling)", &Timings::prep},
      {"- Scan Context", &Timings::sc},
      {"- Retriever (encoder + yaw hypotheses)", &Timings::retr},
      {"- registration source (alone where no local features are computed)", &Timings::src},
      {"- local features (fpfh_sparse: with the registration source, one pass)", &Timings::feat},
      {"retrieval (HNSW + descriptor distances)", &Timings::ret},
      {"trigger + verification", &Timings::ver},
      {"pose prior (registration + checks)", &Timings::pose},
      {"- candidates' geometry (decode + prepare, cache misses)", &Timings::geom},
      {"total", &Timings::total}};
  for (const auto& [name, member] : rows) {
    std::printf("| %s |", name);
    for (const auto& c : configs) {
      const auto& v = results[c.name].*member;
      std::printf(" %.2f / %.2f |", Pct(v, 0.5), Pct(v, 0.99));
    }
    std::printf("\n");
  }
  if (results.count("previous") && results.count("default")) {
    const auto& a = results["previous"].total;
    const auto& b = results["default"].total;
    std::printf("\ndefault vs previous, same run: p50 %.2f -> %.2f ms (%.1fx faster), p99 %.2f -> %.2f ms (%.1fx)\n",
                Pct(a, 0.5), Pct(b, 0.5), Pct(a, 0.5) / std::max(1e-9, Pct(b, 0.5)), Pct(a, 0.99), Pct(b, 0.99),
                Pct(a, 0.99) / std::max(1e-9, Pct(b, 0.99)));
  }
  for (const auto& c : configs) {
    const double p99 = Pct(results[c.name].total, 0.99);
    std::printf("%s: one core at its p99 serves %.1f queries/s\n", c.name.c_str(), p99 > 0 ? 1000.0 / p99 : 0.0);
  }
  return 0;
}
