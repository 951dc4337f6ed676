// cairn-vocab: trains the camera path's visual vocabulary (k-majority ORB
// words with IDF weights) on mapping images and writes it with a manifest.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "camera/vocabulary.h"
#include "image_feature_options.h"
#include "io/text.h"

namespace {

using namespace cairn;
namespace fs = std::filesystem;

int Fail(const std::string& m) {
  std::fprintf(stderr, "cairn-vocab: error: %s\n", m.c_str());
  return 1;
}

// Images of a folder: its image_2/ (KITTI) or rgb/ (TUM) when present, else its own files.
std::vector<std::string> ImagesOf(const std::string& dir) {
  fs::path root(dir);
  for (const char* sub : {"image_2", "rgb"})
    if (fs::is_directory(root / sub)) root /= sub;
  std::vector<std::string> out;
  if (!fs::is_directory(root)) return out;
  for (const auto& e : fs::directory_iterator(root)) {
    const auto ext = e.path().extension().string();
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> dirs;
  std::string out, manifest;
  int every = 1;
  VocabularyTrainConfig vc;
  ImageFeatureConfig fc;
  CLI::App app{"cairn-vocab: train the visual vocabulary of camera queries"};
  app.add_option("--images", dirs, "session folders (KITTI image_2/, TUM rgb/) or folders of PNG/JPEG files")
      ->required();
  app.add_option("--every", every, "use every Nth image of each folder")->capture_default_str();
  app.add_option("--words", vc.words, "vocabulary size")->capture_default_str();
  app.add_option("--iterations", vc.iterations, "k-majority iterations")->capture_default_str();
  app.add_option("--max-descriptors", vc.max_descriptors, "descriptors clustered (sampled evenly)")
      ->capture_default_str();
  tools::AddImageFeatureOptions(app, fc, "", ", as the server extracts");
  app.add_option("--seed", vc.seed, "seeding of k-means++")->capture_default_str();
  app.add_option("--threads", vc.threads, "threads")->capture_default_str();
  app.add_option("--out", out, "vocabulary file (safetensors)")->required();
  app.add_option("--manifest", manifest, "manifest JSON to write beside it (what it was trained on, how)");
  CLI11_PARSE(app, argc, argv);
  if (every < 1) return Fail("--every must be >= 1");

  std::vector<std::string> files;
  for (const auto& d : dirs) {
    auto im = ImagesOf(d);
    if (im.empty()) return Fail(d + ": no PNG or JPEG images (looked in image_2/, rgb/ and the folder itself)");
    for (size_t i = 0; i < im.size(); i += every) files.push_back(im[i]);
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::vector<OrbDescriptor>> images;
  size_t total = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    auto read = ReadFileBytes(files[i]);
    if (!read) return Fail(read.error());
    const std::string& bytes = *read;
    auto size = EncodedImageSize(bytes);
    if (!size) return Fail(files[i] + ": " + size.error());
    PinholeCamera c;  // descriptors do not depend on the calibration
    c.width = size->x();
    c.height = size->y();
    c.fx = c.fy = c.width;
    c.cx = c.width / 2.0;
    c.cy = c.height / 2.0;
    auto feats = ExtractImageFeatures(bytes, c, fc);
    if (!feats) return Fail(files[i] + ": " + feats.error());
    total += feats->size();
    images.push_back(std::move(feats->descriptors));
    std::fprintf(stderr, "\rfeatures %zu/%zu images, %zu descriptors   ", i + 1, files.size(), total);
  }
  std::fprintf(stderr, "\n");
  auto v = TrainVocabulary(images, vc, [](int it, int n, double moved) {
    std::fprintf(stderr, "k-majority iteration %d/%d: %.2f%% reassigned\n", it, n, 100 * moved);
  });
  if (!v) return Fail(v.error());
  std::ostringstream on;
  on << files.size() << " images from";
  for (const auto& d : dirs) on << " " << fs::path(d).filename().string();
  v->trained_on = on.str();
  if (auto st = SaveVocabulary(*v, out); !st.ok()) return Fail(st.error());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("vocabulary: %zu words from %zu descriptors of %zu images, fingerprint %08x, %.1f s -> %s\n", v->size(),
              total, files.size(), v->fingerprint, s, out.c_str());
  if (!manifest.empty()) {
    std::ofstream m(manifest);
    m << "{\n  \"format\": \"cairn-vocab-1: safetensors, words U8 [K, 32] (ORB, 256 bits), idf F32 [K]\",\n"
      << "  \"words\": " << v->size() << ",\n  \"fingerprint\": \"" << std::hex << v->fingerprint << std::dec
      << "\",\n  \"images\": " << files.size() << ",\n  \"descriptors\": " << total << ",\n  \"every\": " << every
      << ",\n  \"max_features\": " << fc.max_features << ",\n  \"blur_sigma_px\": " << fc.blur_sigma_px
      << ",\n  \"clahe\": " << (fc.equalize ? "true" : "false") << ",\n  \"clahe_clip\": " << fc.clahe_clip
      << ",\n  \"iterations\": " << vc.iterations
      << ",\n  \"seed\": " << vc.seed << ",\n  \"trained_on\": \"" << v->trained_on << "\"\n}\n";
  }
  return 0;
}
