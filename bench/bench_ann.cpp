// ANN benchmark: HNSW (DescriptorIndex) recall@25 against exact search and
// query time, on clustered descriptors of the sizes Cairn indexes: 120-d
// Scan Context Fourier ring keys and 256-d global descriptors.
//
//   bench_ann [--n 100000] [--queries 500] [--ef 64,128,256]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <set>

#include "index/descriptor_index.h"

using namespace cairn;

int main(int argc, char** argv) {
  CLI::App app{"HNSW recall and latency against exact search"};
  size_t n = 100000, queries = 500;
  std::vector<int> dims = {120, 256};  // Fourier ring keys (20 rings x 6 harmonics), learned descriptors
  std::vector<int> efs = {64, 128, 256};
  app.add_option("--n", n, "descriptors in the index")->capture_default_str();
  app.add_option("--queries", queries, "queries")->capture_default_str();
  app.add_option("--dims", dims, "dimensions")->delimiter(',');
  app.add_option("--ef", efs, "ef_search values")->delimiter(',');
  CLI11_PARSE(app, argc, argv);
  std::printf(
      "| dim | n | M | ef | recall@25 vs exact | ANN p50 ms | ANN p99 ms | exact p50 ms | build s | memory MiB |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (int dim : dims) {
    std::mt19937 rng(42);
    std::normal_distribution<float> g;
    // Clustered like real places: 2000 centres, descriptors scattered around them.
    std::vector<Eigen::VectorXf> centres(2000);
    for (auto& c : centres) c = Eigen::VectorXf::NullaryExpr(dim, [&] { return g(rng); });
    auto sample = [&]() {
      return Eigen::VectorXf(centres[rng() % centres.size()] +
                             0.35f * Eigen::VectorXf::NullaryExpr(dim, [&] { return g(rng); }));
    };
    HnswConfig cfg;
    DescriptorIndex index(dim, cfg);
    const auto t0 = std::chrono::steady_clock::now();
    for (size_t i = 0; i < n; ++i) {
      if (!index.Add("d" + std::to_string(i), sample()).ok()) return 1;
      if (i % 10000 == 0) std::fprintf(stderr, "\rdim %d: inserted %zu/%zu", dim, i, n);
    }
    const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "\n");
    std::vector<Eigen::VectorXf> qs;
    for (size_t q = 0; q < queries; ++q) qs.push_back(sample());
    std::vector<std::set<uint32_t>> truth;
    std::vector<double> exact_ms;
    for (const auto& q : qs) {
      const auto a = std::chrono::steady_clock::now();
      const auto e = index.SearchExact(q, 25);
      exact_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
      std::set<uint32_t> s;
      for (const auto& x : e) s.insert(x.label);
      truth.push_back(std::move(s));
    }
    std::sort(exact_ms.begin(), exact_ms.end());
    for (int ef : efs) {
      index.SetEfSearch(static_cast<size_t>(ef));
      std::vector<double> ms;
      size_t hits = 0;
      for (size_t q = 0; q < qs.size(); ++q) {
        const auto a = std::chrono::steady_clock::now();
        const auto r = index.Search(qs[q], 25);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
        for (const auto& x : r) hits += truth[q].count(x.label);
      }
      std::sort(ms.begin(), ms.end());
      std::printf("| %d | %zu | %d | %d | %.4f | %.3f | %.3f | %.2f | %.1f | %.1f |\n", dim, n, cfg.m, ef,
                  static_cast<double>(hits) / (25.0 * qs.size()), ms[ms.size() / 2], ms[ms.size() * 99 / 100],
                  exact_ms[exact_ms.size() / 2], build_s, index.MemoryBytes() / 1048576.0);
    }
  }
  return 0;
}
