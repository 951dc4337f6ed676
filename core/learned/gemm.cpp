// The learned networks' float kernels (products, softmax, GELU, anchor
// bias) and the HNSW index's L2 distance, with AVX2 + FMA where the CPU has
// them. This file alone is compiled with -mavx2 -mfma (core/CMakeLists.txt)
// and includes no Eigen, so no inline function built for AVX2 can end up
// in code that runs on a CPU without it; the caller checks the CPU first
// (GemmAvx2Available, defined in learned_model.cpp: built without AVX2).
#include "learned/gemm.h"

#include <algorithm>

#if defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define CAIRN_GEMM_AVX2 1
#endif

namespace cairn::nn {

#ifdef CAIRN_GEMM_AVX2
namespace {

// One scalar element of C = X B + bias (the blocks' edges).
inline void Edge(int i, int j, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc,
                 const Epilogue& e) {
  float s = 0.f;
  for (int p = 0; p < k; ++p) s += x[i + p * ldx] * b[p + j * ldb];
  if (e.bias) s += e.bias[i];
  c[i + j * ldc] = e.relu ? std::max(s, 0.f) : s;
}

// What the epilogue does to 8 finished accumulators of rows i..i+7: the
// same single rounding as adding the bias afterwards.
inline __m256 Finish(__m256 acc, const Epilogue& e, int i) {
  if (e.bias) acc = _mm256_add_ps(acc, _mm256_loadu_ps(e.bias + i));
  return e.relu ? _mm256_max_ps(acc, _mm256_setzero_ps()) : acc;
}

// A tile of C: V x 8 rows by C columns (at most 2 x 6, twelve accumulators
// in registers) while p runs over the depth: per p, V loads of X, C
// broadcasts of B and V x C FMAs. The loops have constant bounds and are
// unrolled, so the accumulator array is kept in registers (GCC's scalar
// replacement); a loop it cannot unroll would keep it in memory, a load and
// a store per FMA.
template <int V, int C>
__attribute__((always_inline)) inline void Tile(int i, int j, int k, const float* x, int ldx, const float* b, int ldb,
                                                float* c, int ldc, const Epilogue& e) {
  __m256 acc[C][V];
#pragma GCC unroll 6
  for (int jj = 0; jj < C; ++jj)
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v) acc[jj][v] = _mm256_setzero_ps();
  const float* bj = b + static_cast<long>(j) * ldb;
  for (int p = 0; p < k; ++p) {
    const float* xp = x + i + static_cast<long>(p) * ldx;
    __m256 xv[V];
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v) xv[v] = _mm256_loadu_ps(xp + 8 * v);
#pragma GCC unroll 6
    for (int jj = 0; jj < C; ++jj) {
      const __m256 bv = _mm256_broadcast_ss(bj + static_cast<long>(jj) * ldb + p);
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v) acc[jj][v] = _mm256_fmadd_ps(xv[v], bv, acc[jj][v]);
    }
  }
#pragma GCC unroll 6
  for (int jj = 0; jj < C; ++jj)
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v)
      _mm256_storeu_ps(c + i + 8 * v + static_cast<long>(j + jj) * ldc, Finish(acc[jj][v], e, i + 8 * v));
}

// Columns j..j+C-1 of rows [i0, i1): tiles of 16 rows, one of 8, then single rows.
template <int C>
void Columns(int i0, int i1, int j, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc,
             const Epilogue& e) {
  int i = i0;
  for (; i + 16 <= i1; i += 16) Tile<2, C>(i, j, k, x, ldx, b, ldb, c, ldc, e);
  if (i + 8 <= i1) Tile<1, C>(i, j, k, x, ldx, b, ldb, c, ldc, e), i += 8;
  for (; i < i1; ++i)
    for (int jj = 0; jj < C; ++jj) Edge(i, j + jj, k, x, ldx, b, ldb, c, ldc, e);
}

}  // namespace

// C = X B, all column-major. X is walked in panels of rows that stay in
// the L2 cache (128 kB) while every block of six columns passes over them,
// so a wide X with few columns of B (the Retriever's head, 256 x 2560 against
// 16 hypotheses) is read from memory once instead of once per column block.
void GemmAvx2(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc,
              const Epilogue& e) {
  const int panel = std::max(16, (128 * 1024 / 4 / std::max(k, 1)) / 16 * 16);
  for (int i0 = 0; i0 < m; i0 += panel) {
    const int i1 = std::min(m, i0 + panel);
    int j = 0;
    for (; j + 6 <= n; j += 6) Columns<6>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e);
    switch (n - j) {
      case 5: Columns<5>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e); break;
      case 4: Columns<4>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e); break;
      case 3: Columns<3>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e); break;
      case 2: Columns<2>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e); break;
      case 1: Columns<1>(i0, i1, j, k, x, ldx, b, ldb, c, ldc, e); break;
      default: break;
    }
  }
}

namespace {

// exp(x) for 8 floats (Cephes' expf: x = n ln2 + r, |r| <= ln2 / 2, a
// degree-5 polynomial in r, 2^n through the exponent bits). Below -87.3
// it returns 0 and above 88.3 +inf, as expf's range does.
inline __m256 Exp8(__m256 x) {
  const __m256 hi = _mm256_set1_ps(88.3762626647949f), lo = _mm256_set1_ps(-87.3365447504019f);
  const __m256 under = _mm256_cmp_ps(x, lo, _CMP_LT_OQ);
  x = _mm256_min_ps(x, hi);
  x = _mm256_max_ps(x, lo);
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
  __m256 y = _mm256_set1_ps(1.9875691500e-4f);
  y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.3981999507e-3f));
  y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(8.3334519073e-3f));
  y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(4.1665795894e-2f));
  y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(1.6666665459e-1f));
  y = _mm256_fmadd_ps(y, r, _mm256_set1_ps(5.0000001201e-1f));
  y = _mm256_fmadd_ps(y, _mm256_mul_ps(r, r), _mm256_add_ps(r, _mm256_set1_ps(1.f)));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  y = _mm256_mul_ps(y, _mm256_castsi256_ps(e));
  return _mm256_andnot_ps(under, y);
}

inline float Sum8(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
  return _mm_cvtss_f32(s);
}

inline float Max8(__m256 v) {
  __m128 s = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_max_ps(s, _mm_movehl_ps(s, s));
  s = _mm_max_ss(s, _mm_shuffle_ps(s, s, 1));
  return _mm_cvtss_f32(s);
}

// The tail of a row (fewer than 8 floats) as a vector padded with `fill`.
inline __m256 LoadTail(const float* p, int n, float fill) {
  alignas(32) float buf[8];
  for (int i = 0; i < 8; ++i) buf[i] = i < n ? p[i] : fill;
  return _mm256_load_ps(buf);
}

inline void StoreTail(float* p, int n, __m256 v) {
  alignas(32) float buf[8];
  _mm256_store_ps(buf, v);
  for (int i = 0; i < n; ++i) p[i] = buf[i];
}

}  // namespace

void SoftmaxColsAvx2(float* data, int rows, int cols, const float* col_add, const float* add) {
  const int r8 = rows - rows % 8, tail = rows - r8;
  for (int j = 0; j < cols; ++j) {
    float* c = data + static_cast<long>(j) * rows;
    if (col_add || add) {  // the logits' terms, added in the order (s + col_add[j]) + add
      const __m256 cv = _mm256_set1_ps(col_add ? col_add[j] : 0.f);
      const float* a = add ? add + static_cast<long>(j) * rows : nullptr;
      for (int i = 0; i < r8; i += 8) {
        __m256 v = _mm256_loadu_ps(c + i);
        if (col_add) v = _mm256_add_ps(v, cv);
        if (a) v = _mm256_add_ps(v, _mm256_loadu_ps(a + i));
        _mm256_storeu_ps(c + i, v);
      }
      for (int i = r8; i < rows; ++i) {
        if (col_add) c[i] += col_add[j];
        if (a) c[i] += a[i];
      }
    }
    __m256 mx = _mm256_set1_ps(-__builtin_inff());
    for (int i = 0; i < r8; i += 8) mx = _mm256_max_ps(mx, _mm256_loadu_ps(c + i));
    if (tail) mx = _mm256_max_ps(mx, LoadTail(c + r8, tail, -__builtin_inff()));
    const __m256 m = _mm256_set1_ps(Max8(mx));
    __m256 sum = _mm256_setzero_ps();
    for (int i = 0; i < r8; i += 8) {
      const __m256 e = Exp8(_mm256_sub_ps(_mm256_loadu_ps(c + i), m));
      _mm256_storeu_ps(c + i, e);
      sum = _mm256_add_ps(sum, e);
    }
    float total = Sum8(sum);
    if (tail) {
      const __m256 e = Exp8(_mm256_sub_ps(LoadTail(c + r8, tail, 0.f), m));
      StoreTail(c + r8, tail, e);
      for (int i = r8; i < rows; ++i) total += c[i];
    }
    const __m256 inv = _mm256_set1_ps(1.f / total);
    for (int i = 0; i < r8; i += 8) _mm256_storeu_ps(c + i, _mm256_mul_ps(_mm256_loadu_ps(c + i), inv));
    for (int i = r8; i < rows; ++i) c[i] *= 1.f / total;
  }
}

void GeluAvx2(float* data, long n) {
  // Abramowitz and Stegun 7.1.26 for erf(|x| / sqrt 2), |error| <= 1.5e-7:
  // erf(z) = 1 - t (a1 + t (a2 + ...)) e^(-z^2), t = 1 / (1 + p z); then
  // x Phi(x) = 0.5 x (1 + sign(x) erf(|x| / sqrt 2)).
  const __m256 half = _mm256_set1_ps(0.5f), one = _mm256_set1_ps(1.f), sign = _mm256_set1_ps(-0.f);
  const __m256 inv_sqrt2 = _mm256_set1_ps(0.70710678118654752f), p = _mm256_set1_ps(0.3275911f);
  const __m256 a1 = _mm256_set1_ps(0.254829592f), a2 = _mm256_set1_ps(-0.284496736f);
  const __m256 a3 = _mm256_set1_ps(1.421413741f), a4 = _mm256_set1_ps(-1.453152027f);
  const __m256 a5 = _mm256_set1_ps(1.061405429f);
  const long n8 = n - n % 8;
  auto gelu = [&](__m256 x) {
    const __m256 z = _mm256_andnot_ps(sign, _mm256_mul_ps(x, inv_sqrt2));
    const __m256 t = _mm256_div_ps(one, _mm256_fmadd_ps(p, z, one));
    __m256 y = _mm256_fmadd_ps(a5, t, a4);
    y = _mm256_fmadd_ps(y, t, a3);
    y = _mm256_fmadd_ps(y, t, a2);
    y = _mm256_fmadd_ps(y, t, a1);
    y = _mm256_mul_ps(_mm256_mul_ps(y, t), Exp8(_mm256_mul_ps(_mm256_xor_ps(z, sign), z)));  // erfc(z)
    // 1 + erf(x / sqrt 2): erfc(z) itself for x < 0 (no cancellation), 2 - erfc(z) otherwise.
    const __m256 negative = _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_LT_OQ);
    const __m256 one_plus_erf = _mm256_blendv_ps(_mm256_sub_ps(_mm256_add_ps(one, one), y), y, negative);
    return _mm256_mul_ps(_mm256_mul_ps(half, x), one_plus_erf);
  };
  for (long i = 0; i < n8; i += 8) _mm256_storeu_ps(data + i, gelu(_mm256_loadu_ps(data + i)));
  if (n > n8) StoreTail(data + n8, static_cast<int>(n - n8), gelu(LoadTail(data + n8, static_cast<int>(n - n8), 0.f)));
}

float AnchorBiasAvx2(const float* px, const float* py, int n, float ax, float ay, float inv2s2, float* out) {
  const __m256 vax = _mm256_set1_ps(ax), vay = _mm256_set1_ps(ay), vs = _mm256_set1_ps(-inv2s2);
  const int n8 = n - n % 8;
  __m256 sum = _mm256_setzero_ps();
  for (int t = 0; t < n8; t += 8) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(px + t), vax), dy = _mm256_sub_ps(_mm256_loadu_ps(py + t), vay);
    const __m256 b = _mm256_mul_ps(_mm256_fmadd_ps(dx, dx, _mm256_mul_ps(dy, dy)), vs);
    _mm256_storeu_ps(out + t, b);
    sum = _mm256_add_ps(sum, Exp8(b));
  }
  if (n > n8) {  // padded lanes sit far from the anchor: their exp is 0
    const __m256 dx = _mm256_sub_ps(LoadTail(px + n8, n - n8, 1e18f), vax);
    const __m256 dy = _mm256_sub_ps(LoadTail(py + n8, n - n8, 1e18f), vay);
    const __m256 b = _mm256_mul_ps(_mm256_fmadd_ps(dx, dx, _mm256_mul_ps(dy, dy)), vs);
    StoreTail(out + n8, n - n8, b);
    sum = _mm256_add_ps(sum, Exp8(b));
  }
  return Sum8(sum);
}
float L2SqrAvx2(const void* av, const void* bv, const void* dim) {
  const float* a = static_cast<const float*>(av);
  const float* b = static_cast<const float*>(bv);
  const size_t n = *static_cast<const size_t*>(dim);
  // Two accumulators: the adds of one FMA chain would wait on each other.
  __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps();
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m256 d0 = _mm256_sub_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i));
    const __m256 d1 = _mm256_sub_ps(_mm256_loadu_ps(a + i + 8), _mm256_loadu_ps(b + i + 8));
    s0 = _mm256_fmadd_ps(d0, d0, s0);
    s1 = _mm256_fmadd_ps(d1, d1, s1);
  }
  for (; i + 8 <= n; i += 8) {
    const __m256 d = _mm256_sub_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i));
    s0 = _mm256_fmadd_ps(d, d, s0);
  }
  return Sum8(_mm256_add_ps(s0, s1));
}

bool GemmAvx2Built() { return true; }
#else
bool GemmAvx2Built() { return false; }
void GemmAvx2(int, int, int, const float*, int, const float*, int, float*, int, const Epilogue&) {}
void SoftmaxColsAvx2(float*, int, int, const float*, const float*) {}
void GeluAvx2(float*, long) {}
float AnchorBiasAvx2(const float*, const float*, int, float, float, float, float*) { return 0.f; }
float L2SqrAvx2(const void*, const void*, const void*) { return 0.f; }
#endif

}  // namespace cairn::nn
