// Localize over gRPC vs the in-process core call, on the same map and the
// same queries, for each way a scan can travel; then Localize throughput at
// several concurrent streams. Prints tables; asserts nothing.
//
//   bench_service [--data ../shared/data] [--reps 15] [--per-stream 4] [--streams 1,4,16]
//
// The map: the real KITTI 08 scan 000720 as a submap (crop 40 m, voxel
// 0.2 m, Draco) at the origin plus two decoys (mirrored at 500 m, shifted
// at 1000 m), ingested into a real cairn-server on a loopback port and
// committed; the in-process PlaceMap is LoadPlaceMap on the same store file.
// Queries: scans 001500 and 000720 and rotated/shifted copies of them.
// Then, with --learned-model, ingest into a learned server: the server
// encoding each submap against the client sending its latent cloud.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include "bench_util.h"
#include "client/cairn_client.h"
#include "api/convert.h"
#include "codec/draco_codec.h"
#include "geometry/voxel.h"
#include "io/kitti.h"
#include "localize/localizer.h"
#include "ingest/ingest.h"
#include "map/submap_builder.h"
#include "support/kitti_fixtures.h"
#include "support/server_process.h"
#include "store/map_store.h"

using namespace cairn;
using Clock = std::chrono::steady_clock;

namespace {

using bench::Ms;

using bench::Pct;

[[noreturn]] void Die(const std::string& m) {
  std::fprintf(stderr, "bench_service: %s\n", m.c_str());
  std::exit(2);
}

PointCloud SubmapCloud(const PointCloud& scan) {
  auto c = testing::SingleScanSubmap(scan);
  if (!c) Die(c.error());
  return std::move(c).value();
}

v1::Submap WireSubmap(const std::string& id, const PointCloud& cloud, double x_m) {
  v1::Submap s;
  s.set_id(id);
  s.set_session_id("kitti");
  *s.mutable_origin() = api::FromPose(PoseFromQuaternion(Eigen::Quaterniond::Identity(), {x_m, 0, 0}));
  s.set_time_ns(1'000'000'000);
  auto g = api::DracoCloud(cloud);
  if (!g) Die(g.error());
  *s.mutable_geometry() = *g;
  return s;
}

struct Form {
  std::string name;
  std::vector<v1::PointCloud> wire;  // per query, as sent
  std::vector<PointCloud> seen;      // per query, what the server decodes
  std::vector<double> prep_ms;       // client-side downsampling + encoding
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Localize over loopback gRPC vs the in-process core call"};
  std::string data = CAIRN_SHARED_DATA;
  int reps = 15, per_stream = 4;
  std::vector<int> stream_counts = {1, 4, 16};
  float voxel_m = 0.2f;
  app.add_option("--data", data, "folder with kitti08_loop_pair/")->capture_default_str();
  app.add_option("--reps", reps, "timed repetitions of each query per form")->capture_default_str();
  app.add_option("--per-stream", per_stream, "scans per stream in the throughput runs")->capture_default_str();
  app.add_option("--streams", stream_counts, "concurrent stream counts")->delimiter(',')->capture_default_str();
  app.add_option("--voxel-m", voxel_m, "client-side downsampling voxel")->capture_default_str();
  int ingest_submaps = 60;
  std::string learned_model = CAIRN_LEARNED_MODEL;
  app.add_option("--learned-model", learned_model, "weights for the learned ingest comparison ('': skip)")
      ->capture_default_str();
  app.add_option("--ingest-submaps", ingest_submaps, "submaps in the ingest throughput run (0: skip)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto read = [&](const std::string& name) {
    auto c = ReadKittiBin(data + "/kitti08_loop_pair/" + name);
    if (!c) Die(c.error());
    return *c;
  };
  const PointCloud s720 = read("000720.bin"), s1500 = read("001500.bin");

  testing::ServerProcess server({"--log-level", "warn", "--shutdown-grace-s", "2"});
  if (!server.started()) Die(server.error());
  client::ClientConfig cc;
  cc.target = server.target();
  client::Client client(cc);
  if (!client.WaitConnected(std::chrono::seconds(10))) Die("server unreachable");
  const PointCloud match = SubmapCloud(s720);
  PointCloud mirror = match;
  for (auto& p : mirror.xyz) p.y() = -p.y();
  const PointCloud shifted = SubmapCloud(testing::TransformedCloud(s720, 0, {18.f, 6.f, 0.f}));
  if (auto st = client.CreateSession("kitti", "KITTI 08", "HDL-64E"); !st.ok()) Die(st.error_message());
  if (auto st = client.IngestSubmaps({WireSubmap("kitti/000720", match, 0), WireSubmap("kitti/mirror", mirror, 500),
                                      WireSubmap("kitti/shifted", shifted, 1000)});
      !st.ok())
    Die(st.error_message());
  if (auto st = client.CommitSession("kitti"); !st.ok()) Die(st.error_message());

  auto store = OpenSqliteStore({(server.dir() / "map.db").string()});
  if (!store) Die(store.error());
  auto map = LoadPlaceMap(**store);
  if (!map) Die(map.error());
  std::printf("map: %zu submaps (server and in-process, same store); server %s\n", (*map)->size(),
              server.target().c_str());

  const std::vector<PointCloud> queries = {s1500, s720, testing::TransformedCloud(s1500, 0.5f, {1.f, -2.f, 0.f}),
                                           testing::TransformedCloud(s720, -1.0f, {0.5f, 0.5f, 0.f})};
  std::vector<Form> forms(4);
  forms[0].name = "raw full scan";
  forms[1].name = "raw voxel " + std::to_string(voxel_m).substr(0, 4) + " m";
  forms[2].name = "Draco voxel " + std::to_string(voxel_m).substr(0, 4) + " m";
  forms[3].name = "packed voxel " + std::to_string(voxel_m).substr(0, 4) + " m";
  for (const auto& q : queries) {
    auto t0 = Clock::now();
    forms[0].wire.push_back(api::RawCloud(q));
    forms[0].prep_ms.push_back(Ms(Clock::now() - t0));
    forms[0].seen.push_back(q);
    t0 = Clock::now();
    PointCloud v = VoxelDownsample(q, voxel_m);
    forms[1].wire.push_back(api::RawCloud(v));
    forms[1].prep_ms.push_back(Ms(Clock::now() - t0));
    forms[1].seen.push_back(v);
    t0 = Clock::now();
    v = VoxelDownsample(q, voxel_m);
    auto d = api::DracoCloud(v);
    if (!d) Die(d.error());
    forms[2].wire.push_back(*d);
    forms[2].prep_ms.push_back(Ms(Clock::now() - t0));
    auto decoded = api::DecodeCloud(*d, 5'000'000, "cloud");
    if (!decoded) Die(decoded.error());
    forms[2].seen.push_back(*decoded);
    t0 = Clock::now();
    v = VoxelDownsample(q, voxel_m);
    auto p = api::PackedCloud(v);
    if (!p) Die(p.error());
    forms[3].wire.push_back(*p);
    forms[3].prep_ms.push_back(Ms(Clock::now() - t0));
    decoded = api::DecodeCloud(*p, 5'000'000, "cloud");
    if (!decoded) Die(decoded.error());
    forms[3].seen.push_back(*decoded);
  }

  std::printf(
      "\nLocalize round trip (one stream, one scan at a time) vs cairn::Localize in-process on the\n"
      "cloud the server decodes; %zu queries x %d reps per form; ms\n",
      queries.size(), reps);
  std::printf("%-19s %8s %10s %9s %9s %9s %9s %9s %9s %9s %7s\n", "form", "points", "bytes", "prep p50", "core p50",
              "core p99", "rpc p50", "rpc p99", "added p50", "added p99", "ratio");
  LocalizerConfig lc;
  for (const auto& f : forms) {
    std::vector<double> core, rpc, added;
    size_t points = 0, bytes = 0;
    for (size_t i = 0; i < queries.size(); ++i) {
      points += f.seen[i].size();
      bytes += f.wire[i].ByteSizeLong();
    }
    auto stream = client.OpenLocalize();
    uint64_t seq = 0;
    for (int rep = -1; rep < reps; ++rep) {  // rep -1: warm-up
      for (size_t i = 0; i < queries.size(); ++i) {
        PlaceQuery pq;
        pq.scan = f.seen[i];
        auto t0 = Clock::now();
        auto r = Localize(**map, pq, lc);
        const double core_ms = Ms(Clock::now() - t0);
        if (!r) Die(r.error());
        v1::Scan scan;
        scan.set_sequence(++seq);
        *scan.mutable_cloud() = f.wire[i];
        t0 = Clock::now();
        v1::LocalizationResult res;
        if (!stream->Send(scan) || !stream->Read(&res))
          Die("Localize stream broke: " + stream->Finish().error_message());
        const double rpc_ms = Ms(Clock::now() - t0);
        if (res.error_code() != 0) Die(res.error_message());
        if (rep < 0) continue;
        core.push_back(core_ms);
        rpc.push_back(rpc_ms);
        added.push_back(rpc_ms - core_ms);
      }
    }
    stream->Finish();
    std::printf("%-19s %8zu %10zu %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f %7.2f\n", f.name.c_str(),
                points / queries.size(), bytes / queries.size(), Pct(f.prep_ms, 0.5), Pct(core, 0.5), Pct(core, 0.99),
                Pct(rpc, 0.5), Pct(rpc, 0.99), Pct(added, 0.5), Pct(added, 0.99), Pct(rpc, 0.5) / Pct(core, 0.5));
  }
  std::printf(
      "(added = round trip - in-process core time of the same query, paired; ratio = rpc p50 / core p50;\n"
      " prep = client-side downsampling/encoding, not included in rpc)\n");

  const Form& def = forms[3];
  std::printf(
      "\nLocalize throughput, %s (the client default), %d scans per stream, streams pipelined\n"
      "one scan at a time; latency per scan in ms\n",
      def.name.c_str(), per_stream);
  std::printf("%8s %8s %10s %9s %9s\n", "streams", "scans", "scans/s", "p50", "p99");
  for (int n : stream_counts) {
    std::vector<std::vector<double>> lat(n);
    std::atomic<int> failures{0}, ready{0};
    std::vector<std::thread> threads;
    Clock::time_point start;
    std::atomic<bool> go{false};
    for (int s = 0; s < n; ++s) {
      threads.emplace_back([&, s] {
        auto stream = client.OpenLocalize();
        ready.fetch_add(1);
        while (!go.load()) std::this_thread::yield();
        for (int k = 0; k < per_stream; ++k) {
          v1::Scan scan;
          scan.set_sequence(k);
          *scan.mutable_cloud() = def.wire[(s + k) % def.wire.size()];
          const auto t0 = Clock::now();
          v1::LocalizationResult res;
          if (!stream->Send(scan) || !stream->Read(&res) || res.error_code() != 0) {
            failures.fetch_add(1);
            break;
          }
          lat[s].push_back(Ms(Clock::now() - t0));
        }
        if (!stream->Finish().ok()) failures.fetch_add(1);
      });
    }
    while (ready.load() < n) std::this_thread::yield();
    start = Clock::now();
    go = true;
    for (auto& t : threads) t.join();
    const double wall_s = Ms(Clock::now() - start) / 1000.0;
    std::vector<double> all;
    for (auto& v : lat) all.insert(all.end(), v.begin(), v.end());
    std::printf("%8d %8zu %10.2f %9.1f %9.1f%s\n", n, all.size(), all.size() / wall_s, Pct(all, 0.5), Pct(all, 0.99),
                failures ? ("  (" + std::to_string(failures.load()) + " failed)").c_str() : "");
  }
  std::printf("(%u hardware threads on this machine)\n", std::thread::hardware_concurrency());
  // Ingest throughput end to end: Draco submaps over IngestSubmaps, the
  // server decodes, computes descriptors and commits each message durably.
  if (ingest_submaps > 0) {
    std::vector<v1::Submap> bulk;
    for (int i = 0; i < ingest_submaps; ++i) {
      v1::Submap sm = WireSubmap("bulk/" + std::to_string(i), match, 2000.0 + 100.0 * i);
      sm.set_session_id("bulk");
      bulk.push_back(std::move(sm));
    }
    if (auto st = client.CreateSession("bulk", "ingest benchmark", "HDL-64E"); !st.ok()) Die(st.error_message());
    const auto t0 = Clock::now();
    if (auto st = client.IngestSubmaps(bulk); !st.ok()) Die(st.error_message());
    if (auto st = client.CommitSession("bulk"); !st.ok()) Die(st.error_message());
    const double s_total = Ms(Clock::now() - t0) / 1000.0;
    std::printf(
        "\nIngest: %d submaps of %zu points (Draco, descriptors computed by the server, durable commits) in %.1f s: "
        "%.1f submaps/s\n",
        ingest_submaps, match.size(), s_total, ingest_submaps / s_total);
  }
  server.Stop();

  // Ingest into a server with the learned model, which encodes each submap
  // itself, against the same submaps sent with their latent clouds
  // (Submap.learned_features, encoded on the client: cairn ingest --model).
  if (ingest_submaps > 0 && !learned_model.empty()) {
    auto model = LoadLearnedModel(learned_model);
    if (!model) Die(model.error());
    testing::ServerProcess learned(
        {"--log-level", "warn", "--shutdown-grace-s", "2", "--learned-model", learned_model});
    if (!learned.started()) Die(learned.error());
    client::ClientConfig lc;
    lc.target = learned.target();
    client::Client lclient(lc);
    if (!lclient.WaitConnected(std::chrono::seconds(10))) Die("learned server unreachable");
    double encode_ms = 0;
    auto batch = [&](const std::string& session, bool with_latent) {
      std::vector<v1::Submap> out;
      for (int i = 0; i < ingest_submaps; ++i) {
        v1::Submap sm = WireSubmap(session + "/" + std::to_string(i), match, 2000.0 + 100.0 * i);
        sm.set_session_id(session);
        sm.set_travel_yaw_rad(0.f);
        if (with_latent) {
          const auto t0 = Clock::now();
          auto stored = DecodeDraco(sm.geometry().draco().blob());
          if (!stored) Die(stored.error());
          auto lf = api::EncodeLatentSubmap(*model, *stored, 0.f);
          if (!lf) Die(lf.error());
          encode_ms += Ms(Clock::now() - t0);
          *sm.add_learned_features() = std::move(lf).value();
        }
        out.push_back(std::move(sm));
      }
      return out;
    };
    std::printf("\nIngest into a learned server (%s), %d submaps per way, one message each:\n", learned_model.c_str(),
                ingest_submaps);
    std::printf("%-34s %10s %12s %12s\n", "way", "ingest_s", "submaps/s", "commit_s");
    double server_encodes_s = 0;
    for (bool with_latent : {false, true}) {
      const std::string session = with_latent ? "sent" : "encoded";
      const auto submaps = batch(session, with_latent);
      if (auto st = lclient.CreateSession(session, "ingest benchmark", "HDL-64E"); !st.ok()) Die(st.error_message());
      const auto t0 = Clock::now();
      if (auto st = lclient.IngestSubmaps(submaps); !st.ok()) Die(st.error_message());
      const double ingest_s = Ms(Clock::now() - t0) / 1000.0;
      const auto t1 = Clock::now();
      if (auto st = lclient.CommitSession(session); !st.ok()) Die(st.error_message());
      const double commit_s = Ms(Clock::now() - t1) / 1000.0;
      if (!with_latent) server_encodes_s = ingest_s;
      std::printf("%-34s %10.2f %12.1f %12.2f\n", with_latent ? "latent sent (learned_features)" : "server encodes",
                  ingest_s, ingest_submaps / ingest_s, commit_s);
      if (with_latent)
        std::printf(
            "sent latents: ingest %.2fx the time of server encoding; the client spent %.1f ms per submap "
            "encoding (Draco decode + EncodeLatentSubmap)\n",
            ingest_s / server_encodes_s, encode_ms / ingest_submaps);
    }
    learned.Stop();
  }
  return 0;
}
