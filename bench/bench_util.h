#pragma once
// What the benchmarks share: milliseconds of a steady-clock span, a
// percentile of a sample (nearest rank; 0 for an empty sample), and the
// server's allocator setting.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <vector>

#include "common/allocator.h"

namespace cairn::bench {

inline double Ms(std::chrono::steady_clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

inline double Pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

// --keep-freed-mb, as cairn-server has it, applied once the flags are parsed.
inline void AddKeepFreedMbOption(CLI::App& app) {
  auto mb = std::make_shared<size_t>(AllocatorConfig{}.keep_freed_mb);
  app.add_option("--keep-freed-mb", *mb, "freed memory kept for reuse, as cairn-server (0: the C library's default)")
      ->capture_default_str();
  app.callback([mb] {
    if (auto why = ConfigureAllocator({*mb}); !why.empty()) std::fprintf(stderr, "keep-freed-mb: %s\n", why.c_str());
  });
}

}  // namespace cairn::bench
