#pragma once
// Grid cells in (x, y, z) lexicographic order by sorting instead of hashing:
// the three coordinates packed into one key, each offset by its minimum so
// the key is as short as the cloud, then a stable LSD radix sort (11-bit
// digits). Equal keys keep index order. A hash map insert per point cost
// several times more (docs/RESULTS.md, "A cheaper query and ingest path").
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace cairn {

struct PackedCellKeys {
  std::vector<uint64_t> key;
  int bits = 0;  // over 63 the coordinates do not fit one key, and key is left empty
  bool fits() const { return bits <= 63; }
};

// cell(i, axis) is point i's cell coordinate on axis 0, 1, 2.
template <class Cell>
PackedCellKeys PackCellKeys(size_t n, Cell cell) {
  PackedCellKeys out;
  std::array<uint32_t, 3> lo{UINT32_MAX, UINT32_MAX, UINT32_MAX}, hi{0, 0, 0};
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      const uint32_t c = cell(i, a);
      lo[a] = std::min(lo[a], c);
      hi[a] = std::max(hi[a], c);
    }
  std::array<int, 3> w{};
  for (int a = 0; a < 3 && n > 0; ++a)
    while (w[a] < 32 && (static_cast<uint64_t>(hi[a] - lo[a]) >> w[a]) != 0) ++w[a];
  out.bits = w[0] + w[1] + w[2];
  if (!out.fits()) return out;
  out.key.resize(n);
  for (size_t i = 0; i < n; ++i)
    out.key[i] = (static_cast<uint64_t>(cell(i, 0) - lo[0]) << (w[1] + w[2])) |
                 (static_cast<uint64_t>(cell(i, 1) - lo[1]) << w[2]) | static_cast<uint64_t>(cell(i, 2) - lo[2]);
  return out;
}

// Indices in key order, equal keys in index order.
inline std::vector<uint32_t> StableCellOrder(const PackedCellKeys& k) {
  const size_t n = k.key.size();
  std::vector<uint32_t> order(n), next(n);
  std::iota(order.begin(), order.end(), 0u);
  constexpr int kDigit = 11;
  constexpr uint64_t kMask = (1u << kDigit) - 1;
  std::vector<uint32_t> count(1u << kDigit);
  for (int shift = 0; shift < k.bits; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0u);
    for (size_t i = 0; i < n; ++i) ++count[(k.key[i] >> shift) & kMask];
    uint32_t sum = 0;
    for (auto& c : count) sum += std::exchange(c, sum);
    for (uint32_t i : order) next[count[(k.key[i] >> shift) & kMask]++] = i;
    order.swap(next);
  }
  return order;
}

// Calls run(first, last) for each cell's indices [first, last) of `order`.
template <class Run>
void ForEachCell(const PackedCellKeys& k, const std::vector<uint32_t>& order, Run run) {
  for (size_t a = 0; a < order.size();) {
    size_t b = a + 1;
    while (b < order.size() && k.key[order[b]] == k.key[order[a]]) ++b;
    run(order.data() + a, order.data() + b);
    a = b;
  }
}

}  // namespace cairn
