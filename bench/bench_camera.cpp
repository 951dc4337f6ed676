// Camera query latency, in process, per image: the query sent as a JPEG (as
// a vehicle would; the simulator writes PNG, re-encoded here at --jpeg-quality),
// decoded and described (ORB + bag of words), retrieved, verified by PnP and
// turned into a prior. One core; a map with keyframes from cairn-eval --camera.
//
//   bench_camera --map OUT/sim-camera-map.db --queries OUT/sim/q1 --vocabulary models/cairn-vocab.safetensors
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "bench_util.h"
#include "ingest/ingest.h"
#include "io/kitti.h"
#include "localize/camera_localizer.h"

namespace {

using namespace cairn;
namespace fs = std::filesystem;

using bench::Pct;

}  // namespace

int main(int argc, char** argv) {
  std::string map_path, queries, vocab;
  int quality = 90, max_queries = 60;
  CLI::App app{"bench_camera: camera query latency per JPEG, in process"};
  app.add_option("--map", map_path, "store with camera keyframes (cairn-eval --camera writes one)")->required();
  app.add_option("--queries", queries, "KITTI-layout session with image_2/ and calib.txt")->required();
  app.add_option("--vocabulary", vocab, "visual vocabulary")->required();
  app.add_option("--jpeg-quality", quality, "JPEG quality of the sent images")->capture_default_str();
  app.add_option("--max-queries", max_queries, "images timed (spread over the session)")->capture_default_str();
  bench::AddKeepFreedMbOption(app);
  CLI11_PARSE(app, argc, argv);

  auto v = LoadVocabulary(vocab);
  if (!v) return std::fprintf(stderr, "%s\n", v.error().c_str()), 1;
  PlaceConfig place;
  place.vocabulary = std::make_shared<const Vocabulary>(std::move(v).value());
  auto store = OpenSqliteStore({map_path, false});
  if (!store) return std::fprintf(stderr, "%s\n", store.error().c_str()), 1;
  auto map = LoadPlaceMap(**store, place);
  if (!map) return std::fprintf(stderr, "%s\n", map.error().c_str()), 1;
  auto cam = ReadKittiCamera((fs::path(queries) / "calib.txt").string());
  if (!cam) return std::fprintf(stderr, "%s\n", cam.error().c_str()), 1;
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(fs::path(queries) / "image_2")) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) return std::fprintf(stderr, "no images in %s/image_2\n", queries.c_str()), 1;
  std::vector<std::string> picked;
  for (int i = 0; i < max_queries && i < static_cast<int>(files.size()); ++i)
    picked.push_back(files[i * files.size() / std::min<size_t>(max_queries, files.size())]);

  std::vector<double> total, features, retrieval, pnp, bytes;
  int width = 0, height = 0;
  for (size_t i = 0; i < picked.size(); ++i) {
    const cv::Mat img = cv::imread(picked[i], cv::IMREAD_COLOR);
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality});
    width = img.cols;
    height = img.rows;
    CameraFrame f;
    f.image.assign(jpeg.begin(), jpeg.end());
    f.camera.width = img.cols;
    f.camera.height = img.rows;
    f.camera.fx = cam->fx;
    f.camera.fy = cam->fy;
    f.camera.cx = cam->cx;
    f.camera.cy = cam->cy;
    f.camera.camera_in_sensor = cam->camera_in_lidar;
    const auto t0 = std::chrono::steady_clock::now();
    auto q = ComputeImageQueryFeatures({f}, place);
    if (!q) return std::fprintf(stderr, "%s\n", q.error().c_str()), 1;
    auto r = LocalizeImages(**map, *q, {});
    if (!r) return std::fprintf(stderr, "%s\n", r.error().c_str()), 1;
    total.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    features.push_back(q->ms);
    retrieval.push_back(r->times.retrieval_ms);
    pnp.push_back(r->times.verification_ms + r->times.pose_ms);
    bytes.push_back(static_cast<double>(jpeg.size()));
    std::fprintf(stderr, "\rquery %zu/%zu  %.1f ms   ", i + 1, picked.size(), total.back());
  }
  std::fprintf(stderr, "\n");
  std::printf("camera queries: %zu images %dx%d (JPEG quality %d) against %zu submaps (%zu keyframe bags), one core\n",
              picked.size(), width, height, quality, (*map)->size(), (*map)->image_index().size());
  std::printf("| stage | p50 ms | p99 ms |\n|---|---|---|\n");
  std::printf("| decode + ORB + bag of words | %.1f | %.1f |\n", Pct(features, 0.5), Pct(features, 0.99));
  std::printf("| retrieval | %.2f | %.2f |\n", Pct(retrieval, 0.5), Pct(retrieval, 0.99));
  std::printf("| matching + PnP + prior | %.1f | %.1f |\n", Pct(pnp, 0.5), Pct(pnp, 0.99));
  std::printf("| total | %.1f | %.1f |\n", Pct(total, 0.5), Pct(total, 0.99));
  std::printf("bytes per query: median %.1f kB, max %.1f kB\n", Pct(bytes, 0.5) / 1e3, Pct(bytes, 1.0) / 1e3);
  return 0;
}
