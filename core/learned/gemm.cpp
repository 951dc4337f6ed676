// The float products over the tokens, with AVX2 + FMA where the CPU has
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

}  // namespace

// C = X B, all column-major. Blocks of 16 rows x 6 columns keep their 12
// accumulators in registers while p runs over the depth: per p two loads of
// X, six broadcasts of B and twelve FMAs.
void GemmAvx2(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc,
              const Epilogue& e) {
  const int m16 = m - m % 16, n6 = n - n % 6;
  for (int j = 0; j < n6; j += 6) {
    for (int i = 0; i < m16; i += 16) {
      // Twelve named accumulators: an array indexed in a loop is kept in
      // memory at -O2, which costs a load and a store per FMA.
      __m256 c00 = _mm256_setzero_ps(), c01 = c00, c10 = c00, c11 = c00, c20 = c00, c21 = c00;
      __m256 c30 = c00, c31 = c00, c40 = c00, c41 = c00, c50 = c00, c51 = c00;
      const float* b0 = b + static_cast<long>(j) * ldb;
      const float* b1 = b0 + ldb;
      const float* b2 = b1 + ldb;
      const float* b3 = b2 + ldb;
      const float* b4 = b3 + ldb;
      const float* b5 = b4 + ldb;
      for (int p = 0; p < k; ++p) {
        const float* xp = x + i + static_cast<long>(p) * ldx;
        const __m256 x0 = _mm256_loadu_ps(xp), x1 = _mm256_loadu_ps(xp + 8);
        __m256 bv = _mm256_broadcast_ss(b0 + p);
        c00 = _mm256_fmadd_ps(x0, bv, c00), c01 = _mm256_fmadd_ps(x1, bv, c01);
        bv = _mm256_broadcast_ss(b1 + p);
        c10 = _mm256_fmadd_ps(x0, bv, c10), c11 = _mm256_fmadd_ps(x1, bv, c11);
        bv = _mm256_broadcast_ss(b2 + p);
        c20 = _mm256_fmadd_ps(x0, bv, c20), c21 = _mm256_fmadd_ps(x1, bv, c21);
        bv = _mm256_broadcast_ss(b3 + p);
        c30 = _mm256_fmadd_ps(x0, bv, c30), c31 = _mm256_fmadd_ps(x1, bv, c31);
        bv = _mm256_broadcast_ss(b4 + p);
        c40 = _mm256_fmadd_ps(x0, bv, c40), c41 = _mm256_fmadd_ps(x1, bv, c41);
        bv = _mm256_broadcast_ss(b5 + p);
        c50 = _mm256_fmadd_ps(x0, bv, c50), c51 = _mm256_fmadd_ps(x1, bv, c51);
      }
      float* cj = c + i + static_cast<long>(j) * ldc;
      auto put = [&](__m256 lo, __m256 hi) {
        _mm256_storeu_ps(cj, Finish(lo, e, i)), _mm256_storeu_ps(cj + 8, Finish(hi, e, i + 8)), cj += ldc;
      };
      put(c00, c01), put(c10, c11), put(c20, c21), put(c30, c31), put(c40, c41), put(c50, c51);
    }
    for (int i = m16; i < m; ++i)
      for (int jj = 0; jj < 6; ++jj) Edge(i, j + jj, k, x, ldx, b, ldb, c, ldc, e);
  }
  for (int j = n6; j < n; ++j) {  // the last columns one at a time, still 16 rows a step
    const float* bj = b + static_cast<long>(j) * ldb;
    for (int i = 0; i < m16; i += 16) {
      __m256 c0 = _mm256_setzero_ps(), c1 = c0;
      for (int p = 0; p < k; ++p) {
        const float* xp = x + i + static_cast<long>(p) * ldx;
        const __m256 bv = _mm256_broadcast_ss(bj + p);
        c0 = _mm256_fmadd_ps(_mm256_loadu_ps(xp), bv, c0), c1 = _mm256_fmadd_ps(_mm256_loadu_ps(xp + 8), bv, c1);
      }
      float* cj = c + i + static_cast<long>(j) * ldc;
      _mm256_storeu_ps(cj, Finish(c0, e, i)), _mm256_storeu_ps(cj + 8, Finish(c1, e, i + 8));
    }
    for (int i = m16; i < m; ++i) Edge(i, j, k, x, ldx, b, ldb, c, ldc, e);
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

void SoftmaxColsAvx2(float* data, int rows, int cols) {
  const int r8 = rows - rows % 8, tail = rows - r8;
  for (int j = 0; j < cols; ++j) {
    float* c = data + static_cast<long>(j) * rows;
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
#else
void GemmAvx2(int, int, int, const float*, int, const float*, int, float*, int, const Epilogue&) {}
void SoftmaxColsAvx2(float*, int, int) {}
float AnchorBiasAvx2(const float*, const float*, int, float, float, float, float*) { return 0.f; }
#endif

}  // namespace cairn::nn
