// What a submap costs at ingest, stage by stage, in process: the server's
// Draco decode of the sent geometry, then each descriptor the server keeps
// (Scan Context, local features, the learned latent and Retriever
// descriptors, the registration target); then ComputeSubmapDescriptors
// over a batch on 1 and on N threads (ParallelFor, as IngestBatch runs a
// message). Prints tables; asserts nothing. bench_service measures the same end to end over gRPC.
//
//   bench_ingest [--data ../shared/data] [--learned-model models/cairn-learned.safetensors]
//                [--reps 15] [--batch 32] [--threads 2]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>

#include "bench_util.h"
#include "codec/draco_codec.h"
#include "codec/latent_codec.h"
#include "common/parallel.h"
#include "io/kitti.h"
#include "localize/place_map.h"
#include "map/query_cloud.h"
#include "registration/gicp.h"
#include "registration/gicp_blob.h"
#include "support/kitti_fixtures.h"

using namespace cairn;
using Clock = std::chrono::steady_clock;

namespace {

using bench::Ms;

using bench::Pct;

[[noreturn]] void Die(const std::string& m) {
  std::fprintf(stderr, "bench_ingest: %s\n", m.c_str());
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Ingest cost per submap, stage by stage, and batch throughput on 1 and N threads"};
  std::string data = "../shared/data";
  std::string learned_model = "models/cairn-learned.safetensors";
  int reps = 15, batch = 32, threads = 2;
  app.add_option("--data", data, "the shared data folder (kitti08_loop_pair)")->capture_default_str();
  app.add_option("--learned-model", learned_model, "weights of the learned descriptors ('': Scan Context path only)")
      ->capture_default_str();
  app.add_option("--reps", reps, "timed repetitions per stage")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--batch", batch, "submaps in the throughput run")->capture_default_str()->check(CLI::Range(1, 4096));
  app.add_option("--threads", threads, "threads of the parallel throughput run")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  bench::AddKeepFreedMbOption(app);
  CLI11_PARSE(app, argc, argv);

  auto scan = ReadKittiBin(data + "/kitti08_loop_pair/000720.bin");
  if (!scan) Die(scan.error());
  auto built = testing::SingleScanSubmap(*scan);
  if (!built) Die(built.error());
  const PointCloud submap = std::move(built).value();
  auto blob = EncodeDraco(submap);
  if (!blob) Die(blob.error());

  PlaceConfig config;
  if (!learned_model.empty()) {
    auto model = LoadLearnedModel(learned_model);
    if (!model) Die(model.error());
    config.learned = std::make_shared<const LearnedModel>(std::move(model).value());
  }
  std::printf("submap: KITTI 08 scan 000720 as the mapping pipeline builds it, %zu points, %zu B of Draco; %s\n",
              submap.size(), blob->size(), config.learned ? learned_model.c_str() : "no learned model");

  std::map<std::string, std::vector<double>> ms;
  std::vector<std::string> order;
  auto time = [&](const std::string& stage, auto&& fn) {
    if (!ms.count(stage)) order.push_back(stage);
    const auto t0 = Clock::now();
    fn();
    ms[stage].push_back(Ms(Clock::now() - t0));
  };
  for (int rep = -1; rep < reps; ++rep) {  // rep -1: warm-up, discarded below
    PointCloud cloud;
    time("Draco decode (the sent geometry)", [&] { cloud = DecodeDraco(*blob).value(); });
    PreparedSubmapCloud place;
    time("prepare (level, crop, isolated)", [&] { place = PrepareSubmapCloud(cloud, QueryCloud(config)); });
    time("Scan Context", [&] {
      (void)SerializeScanContext(ComputeScanContext(place.disc, config.scan_context), config.scan_context.max_radius_m);
    });
    if (config.local_features == kFpfhSparseKind) {
      GicpConfig surface_config = config.gicp;
      surface_config.voxel_m = config.sparse_surface_voxel_m;
      GicpCloud surface;
      time("local features: registration cloud (voxel, covariances)",
           [&] { surface = PrepareGicpCloud(cloud, surface_config); });
      time("registration target blob (stored for queries)", [&] {
        if (auto b = SerializeGicpCloud(surface, surface_config.voxel_m); !b) Die(b.error());
      });
      time("local features: FPFH at the keypoints", [&] {
        auto f = ComputeSparseFpfh(surface, config.fpfh);
        if (!f) Die(f.error());
        (void)SerializeLocalFeatures(*f);
      });
      time("local features: both in one pass (what ingest runs)", [&] {
        auto f = ComputeRegistrationCloudAndFeatures(cloud, config);
        if (!f) Die(f.error());
        (void)SerializeLocalFeatures(f->features);
      });
    } else {
      time("local features (" + config.local_features + ")", [&] {
        auto f = ComputeLocalFeatures(cloud, config);
        if (!f) Die(f.error());
        (void)SerializeLocalFeatures(*f);
      });
    }
    if (config.learned) {
      LatentCloud latent;
      time("learned latent (encoder)", [&] { latent = EncodeCloud(*config.learned, place.disc.xyz).latent; });
      time("latent blob (Draco, lossless)", [&] {
        if (auto b = EncodeLatentBlob(latent); !b) Die(b.error());
      });
      time("Retriever descriptor", [&] { (void)RetrieverDescriptorBlob(*config.learned, latent); });
    }
    time("ComputeSubmapDescriptors (all of the above but the decode)", [&] {
      if (auto d = ComputeSubmapDescriptors(cloud, config); !d) Die(d.error());
    });
    if (rep < 0)
      for (auto& [k, v] : ms) v.clear();
  }
  std::printf("\n| stage | p50 ms | p99 ms |\n|---|---|---|\n");
  for (const auto& stage : order) std::printf("| %s | %.2f | %.2f |\n", stage.c_str(), Pct(ms[stage], 0.5), Pct(ms[stage], 0.99));

  // A batch of distinct submaps (the scan turned), described as IngestBatch
  // describes one message: on one thread, then on `threads`.
  std::vector<PointCloud> clouds;
  for (int i = 0; i < batch; ++i)
    clouds.push_back(DecodeDraco(EncodeDraco(testing::TransformedCloud(submap, 0.19 * i, {0.f, 0.f, 0.f})).value()).value());
  std::printf("\nComputeSubmapDescriptors over %d submaps (%u hardware threads here):\n", batch,
              std::thread::hardware_concurrency());
  std::printf("| threads | s | submaps/s | ratio |\n|---|---|---|---|\n");
  double one = 0;
  for (int t : {1, threads}) {
    const auto t0 = Clock::now();
    ParallelFor(clouds.size(), t, [&](size_t i) {
      if (auto d = ComputeSubmapDescriptors(clouds[i], config, 0.19 * double(i)); !d) Die(d.error());
    });
    const double s = Ms(Clock::now() - t0) / 1000.0;
    if (t == 1) one = s;
    std::printf("| %d | %.2f | %.1f | %.2fx |\n", t, s, batch / s, one / s);
    if (threads == 1) break;
  }
  return 0;
}
