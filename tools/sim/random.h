#pragma once
// Counter-based randomness: every random draw is a pure function of an
// explicit seed and the indices of what it decides (object, scan, beam...).
// Results are therefore bit-identical across runs and independent of the
// order or thread in which things are computed.
#include <cmath>
#include <cstdint>

namespace cairn::sim {

// SplitMix64 finaliser: a strong 64-bit mixer.
inline uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

inline uint64_t Hash(uint64_t a) { return Mix64(a); }
template <class... Rest>
inline uint64_t Hash(uint64_t a, uint64_t b, Rest... rest) {
  return Hash(Mix64(a) ^ (b + 0x632be59bd9b4e019ull + (a << 6)), static_cast<uint64_t>(rest)...);
}

// Uniform in [0, 1) from the top 53 bits.
inline double Unit(uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }
inline double Uniform(uint64_t h, double lo, double hi) { return lo + (hi - lo) * Unit(h); }

// Standard normal from one hash (Box-Muller on two derived uniforms).
inline double Gaussian(uint64_t h) {
  const double u1 = Unit(Mix64(h ^ 0x5bf03635f0b1c9a5ull)) + 0x1.0p-54;  // never 0
  const double u2 = Unit(Mix64(h ^ 0x2f8d1e55a3b0c7e1ull));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

// A tiny sequential stream on top of the hash, for code that draws many
// values for one entity: Stream s(Hash(seed, id)); s.Uniform(...).
class Stream {
 public:
  explicit Stream(uint64_t key) : key_(key) {}
  uint64_t Next() { return Mix64(key_ + 0x9e3779b97f4a7c15ull * ++n_); }
  double Unit() { return sim::Unit(Next()); }
  double Uniform(double lo, double hi) { return sim::Uniform(Next(), lo, hi); }
  int Int(int lo, int hi_inclusive) {
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi_inclusive - lo + 1));
  }
  bool Chance(double p) { return Unit() < p; }
  double Gaussian() { return sim::Gaussian(Next()); }

 private:
  uint64_t key_;
  uint64_t n_ = 0;
};

}  // namespace cairn::sim
