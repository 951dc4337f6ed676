// Camera query latency, in process, per image: the query sent as a JPEG (as
// a vehicle would; the simulator writes PNG, re-encoded here at --jpeg-quality),
// decoded and described (ORB + bag of words), retrieved, verified by PnP and
// turned into a prior. One core; a map with keyframes from cairn-eval --camera.
// Each image is answered by the configurations of --configs, the order
// alternating per image: "default" (CameraLocalizerConfig{}: with
// --image-model, retrieval by the learned descriptor), "bow"
// (the bag of words alone, the query not described by the model) and
// "ratio-0.85" (bow, ORB matches with a 0.85 ratio test, 4 px, covariance 4,
// 40 inliers); the ratio of the last to the first is printed.
//
//   bench_camera --map OUT/sim-camera-map.db --queries OUT/sim/q1 --vocabulary models/cairn-vocab.safetensors
//     --image-model models/cairn-image.safetensors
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
  std::string map_path, queries, vocab, image_model;
  int quality = 90, max_queries = 60;
  CLI::App app{"bench_camera: camera query latency per JPEG, in process"};
  app.add_option("--map", map_path, "store with camera keyframes (cairn-eval --camera writes one)")->required();
  app.add_option("--queries", queries, "KITTI-layout session with image_2/ and calib.txt")->required();
  app.add_option("--vocabulary", vocab, "visual vocabulary")->required();
  app.add_option("--image-model", image_model, "learned image descriptor (the map must have been built with it)");
  app.add_option("--jpeg-quality", quality, "JPEG quality of the sent images")->capture_default_str();
  app.add_option("--max-queries", max_queries, "images timed (spread over the session)")->capture_default_str();
  std::vector<std::string> configs{"bow", "default"};
  app.add_option("--configs", configs, "camera localizer configurations timed on every image (bow, ratio-0.85, default)")
      ->delimiter(',')
      ->capture_default_str();
  bench::AddKeepFreedMbOption(app);
  CLI11_PARSE(app, argc, argv);
  struct Timed {
    std::string name;
    CameraLocalizerConfig config;
    bool learned = true;  // the query described by the image model (when there is one)
    std::vector<double> total, features, retrieval, pnp;
  };
  std::vector<Timed> timed;
  for (const auto& name : configs) {
    Timed t{name, {}, true, {}, {}, {}, {}};
    if (name == "bow" || name == "ratio-0.85") {
      t.config.retrieval = ImageRetrieval::kBow;
      t.learned = false;
    }
    if (name == "ratio-0.85") {
      t.config.pose.match.ratio = 0.85f;
      t.config.pose.reprojection_px = 4.0;
      t.config.pose.covariance_scale = 4.0;
      t.config.reliability.min_inliers = 40;
    } else if (name != "default" && name != "bow") {
      return std::fprintf(stderr, "--configs: unknown configuration '%s' (known: bow, ratio-0.85, default)\n",
                          name.c_str()),
             1;
    }
    timed.push_back(std::move(t));
  }

  auto v = LoadVocabulary(vocab);
  if (!v) return std::fprintf(stderr, "%s\n", v.error().c_str()), 1;
  PlaceConfig place;
  place.vocabulary = std::make_shared<const Vocabulary>(std::move(v).value());
  if (!image_model.empty()) {
    auto m = LoadImageDescriptorModel(image_model);
    if (!m) return std::fprintf(stderr, "%s\n", m.error().c_str()), 1;
    place.image_model = std::make_shared<const ImageDescriptorModel>(std::move(m).value());
  }
  PlaceConfig bow_place = place;
  bow_place.image_model.reset();
  auto store = OpenSqliteStore({map_path, false});
  if (!store) return std::fprintf(stderr, "%s\n", store.error().c_str()), 1;
  auto map = LoadPlaceMap(**store, place);
  if (!map) return std::fprintf(stderr, "%s\n", map.error().c_str()), 1;
  if (place.image_model && (*map)->stale_image_global() > 0)
    return std::fprintf(stderr, "%s: %zu submaps lack keyframe descriptors of --image-model; build the map with it\n",
                        map_path.c_str(), (*map)->stale_image_global()),
           1;
  auto cam = ReadKittiCamera((fs::path(queries) / "calib.txt").string());
  if (!cam) return std::fprintf(stderr, "%s\n", cam.error().c_str()), 1;
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(fs::path(queries) / "image_2")) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) return std::fprintf(stderr, "no images in %s/image_2\n", queries.c_str()), 1;
  std::vector<std::string> picked;
  for (int i = 0; i < max_queries && i < static_cast<int>(files.size()); ++i)
    picked.push_back(files[i * files.size() / std::min<size_t>(max_queries, files.size())]);

  std::vector<double> bytes;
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
    bytes.push_back(static_cast<double>(jpeg.size()));
    for (size_t k = 0; k < timed.size(); ++k) {
      Timed& t = timed[i % 2 ? timed.size() - 1 - k : k];  // alternating: neither always runs on warm caches
      const auto t0 = std::chrono::steady_clock::now();
      auto q = ComputeImageQueryFeatures({f}, t.learned ? place : bow_place);
      if (!q) return std::fprintf(stderr, "%s\n", q.error().c_str()), 1;
      auto r = LocalizeImages(**map, *q, {}, t.config);
      if (!r) return std::fprintf(stderr, "%s\n", r.error().c_str()), 1;
      t.total.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      t.features.push_back(q->ms);
      t.retrieval.push_back(r->times.retrieval_ms);
      t.pnp.push_back(r->times.verification_ms + r->times.pose_ms);
    }
    std::fprintf(stderr, "\rquery %zu/%zu  %.1f ms   ", i + 1, picked.size(), timed.back().total.back());
  }
  std::fprintf(stderr, "\n");
  std::printf("camera queries: %zu images %dx%d (JPEG quality %d) against %zu submaps (%zu keyframe bags, %zu learned), one "
              "core\n",
              picked.size(), width, height, quality, (*map)->size(), (*map)->image_index().size(),
              (*map)->image_global_index().size());
  std::printf("| stage, p50 / p99 ms |");
  for (const Timed& t : timed) std::printf(" %s |", t.name.c_str());
  std::printf("\n|---|");
  for (size_t k = 0; k < timed.size(); ++k) std::printf("---|");
  std::printf("\n");
  auto row = [&](const char* stage, std::vector<double> Timed::*v, const char* fmt) {
    std::printf("| %s |", stage);
    for (const Timed& t : timed) std::printf(fmt, Pct(t.*v, 0.5), Pct(t.*v, 0.99));
    std::printf("\n");
  };
  row("decode + ORB + bag of words (+ learned descriptor)", &Timed::features, " %.1f / %.1f |");
  row("retrieval", &Timed::retrieval, " %.2f / %.2f |");
  row("matching + PnP + prior", &Timed::pnp, " %.1f / %.1f |");
  row("total", &Timed::total, " %.1f / %.1f |");
  if (timed.size() >= 2)
    std::printf("%s against %s, same run: %.2fx at p50, %.2fx at p99\n", timed.back().name.c_str(),
                timed.front().name.c_str(), Pct(timed.back().total, 0.5) / Pct(timed.front().total, 0.5),
                Pct(timed.back().total, 0.99) / Pct(timed.front().total, 0.99));
  std::printf("bytes per query: median %.1f kB, max %.1f kB\n", Pct(bytes, 0.5) / 1e3, Pct(bytes, 1.0) / 1e3);
  return 0;
}
