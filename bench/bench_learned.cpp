// Learned codec and descriptor timings, one core: EncodeCloud, the
// RetrieverDescriptor of the stored latent, and DecodeLatent.
//
//   bench_learned [--model M] [--golden G] [--reps 10] [--synthetic 120000]
//
// Clouds: the golden file's input.points (a real submap), and a synthetic
// cloud (ground plane, walls and clutter; --synthetic 0 skips it). Prints
// median milliseconds per call and the cell count; tokens_ms is the part of
// descriptor_ms spent building the token inputs (neighbour context).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "bench_util.h"
#include "learned/learned_model.h"
#include "learned/safetensors.h"

using namespace cairn;

namespace {

double NowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

template <class F>
double MedianMs(int reps, F&& f) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const double t0 = NowMs();
    f();
    t.push_back(NowMs() - t0);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// Ground out to 50 m, a few walls and scattered clutter around the sensor.
std::vector<Eigen::Vector3f> Synthetic(size_t n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<Eigen::Vector3f> p;
  p.reserve(n);
  while (p.size() < n) {
    const float r = 50.f * std::sqrt(std::abs(u(rng))), a = 3.14159265f * u(rng);
    switch (p.size() % 4) {
      case 0:
      case 1: p.emplace_back(r * std::cos(a), r * std::sin(a), -1.7f + 0.02f * u(rng)); break;
      case 2: p.emplace_back(20.f + 0.05f * u(rng), 40.f * u(rng), -1.7f + 2.5f * (u(rng) + 1)); break;
      default: p.emplace_back(30.f * u(rng), 30.f * u(rng), -1.7f + 1.5f * (u(rng) + 1)); break;
    }
  }
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_path = CAIRN_SOURCE_DIR "/models/cairn-learned.safetensors";
  std::string golden_path = CAIRN_SOURCE_DIR "/models/cairn-learned-golden.safetensors";
  int reps = 10;
  size_t synthetic = 120000;
  CLI::App app{"Learned codec and descriptor timings"};
  app.add_option("--model", model_path, "weights (safetensors)");
  app.add_option("--golden", golden_path, "golden file whose input.points is the benchmark cloud");
  app.add_option("--reps", reps, "repetitions (median reported)")->check(CLI::PositiveNumber);
  app.add_option("--synthetic", synthetic, "points in the synthetic cloud (0: none)");
  bench::AddKeepFreedMbOption(app);
  CLI11_PARSE(app, argc, argv);

  auto model = LoadLearnedModel(model_path);
  if (!model.ok()) {
    std::fprintf(stderr, "%s\n", model.error().c_str());
    return 1;
  }
  std::vector<std::pair<std::string, std::vector<Eigen::Vector3f>>> clouds;
  if (auto golden = ReadSafeTensors(golden_path); golden.ok()) {
    if (auto xyz = golden->Floats("input.points"); xyz.ok()) {
      std::vector<Eigen::Vector3f> p(xyz->size() / 3);
      for (size_t i = 0; i < p.size(); ++i) p[i] = Eigen::Map<const Eigen::Vector3f>(xyz->data() + 3 * i);
      clouds.emplace_back("golden", std::move(p));
    }
  } else {
    std::fprintf(stderr, "note: %s (golden cloud skipped)\n", golden.error().c_str());
  }
  if (synthetic > 0) clouds.emplace_back("synthetic", Synthetic(synthetic));

  std::printf("model %s: voxel %.2f m, dc %d, fold %d, max_tokens %d; %d reps, one thread\n", model_path.c_str(),
              model->config.voxel_m, model->config.code_bytes, model->config.decoder_side, model->config.max_tokens,
              reps);
  const int hyp = model->config.yaw_search() ? model->config.yaw_hypotheses : 1;
  std::printf("%-10s %8s %7s %7s %10s %14s %16s %18s %10s\n", "cloud", "points", "cells", "tokens", "encode_ms",
              "descriptor_ms", "(tokens_ms)", ("query_x" + std::to_string(hyp) + "_ms").c_str(), "decode_ms");
  for (const auto& entry : clouds) {
    const auto& name = entry.first;  // named, not bound: lambdas capture it (clang 14)
    const auto& pts = entry.second;
    EncodedCloud enc;
    const double enc_ms = MedianMs(reps, [&] { enc = EncodeCloud(*model, pts); });
    RowMatrixXf tok;
    const double tok_ms = MedianMs(reps, [&] { tok = RetrieverTokens(*model, enc.latent); });
    Eigen::VectorXf d;
    const double desc_ms = MedianMs(reps, [&] { d = RetrieverDescriptor(*model, enc.latent); });
    // A query's descriptors, one per yaw hypothesis of the rotation search.
    std::vector<Eigen::VectorXf> q;
    const double query_ms = MedianMs(reps, [&] { q = RetrieverQueryDescriptors(*model, enc.latent); });
    std::vector<Eigen::Vector3f> dec;
    const double dec_ms = MedianMs(std::max(1, reps / 2), [&] { dec = DecodeLatent(*model, enc.latent); });
    std::printf("%-10s %8zu %7zu %7lld %10.2f %14.2f %16.2f %18.2f %10.2f\n", name.c_str(), pts.size(),
                enc.latent.size(), static_cast<long long>(tok.rows()), enc_ms, desc_ms, tok_ms, query_ms, dec_ms);
  }
  return 0;
}
