#pragma once
// What the benchmarks share: milliseconds of a steady-clock span and a
// percentile of a sample (nearest rank; 0 for an empty sample).
#include <algorithm>
#include <chrono>
#include <vector>

namespace cairn::bench {

inline double Ms(std::chrono::steady_clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

inline double Pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

}  // namespace cairn::bench
