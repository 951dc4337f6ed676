// The float products over the tokens, with AVX2 + FMA where the CPU has
// them. This file alone is compiled with -mavx2 -mfma (core/CMakeLists.txt)
// and includes no Eigen, so no inline function built for AVX2 can end up
// in code that runs on a CPU without it; the caller checks the CPU first
// (GemmAvx2Available, defined in learned_model.cpp: built without AVX2).
#include "learned/gemm.h"

#if defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define CAIRN_GEMM_AVX2 1
#endif

namespace cairn::nn {

#ifdef CAIRN_GEMM_AVX2
namespace {

// One scalar element of C += X B (the blocks' edges).
inline void Edge(int i, int j, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc) {
  float s = 0.f;
  for (int p = 0; p < k; ++p) s += x[i + p * ldx] * b[p + j * ldb];
  c[i + j * ldc] = s;
}

}  // namespace

// C = X B, all column-major. Blocks of 16 rows x 6 columns keep their 12
// accumulators in registers while p runs over the depth: per p two loads of
// X, six broadcasts of B and twelve FMAs.
void GemmAvx2(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc) {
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
      _mm256_storeu_ps(cj, c00), _mm256_storeu_ps(cj + 8, c01), cj += ldc;
      _mm256_storeu_ps(cj, c10), _mm256_storeu_ps(cj + 8, c11), cj += ldc;
      _mm256_storeu_ps(cj, c20), _mm256_storeu_ps(cj + 8, c21), cj += ldc;
      _mm256_storeu_ps(cj, c30), _mm256_storeu_ps(cj + 8, c31), cj += ldc;
      _mm256_storeu_ps(cj, c40), _mm256_storeu_ps(cj + 8, c41), cj += ldc;
      _mm256_storeu_ps(cj, c50), _mm256_storeu_ps(cj + 8, c51);
    }
    for (int i = m16; i < m; ++i)
      for (int jj = 0; jj < 6; ++jj) Edge(i, j + jj, k, x, ldx, b, ldb, c, ldc);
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
      _mm256_storeu_ps(cj, c0), _mm256_storeu_ps(cj + 8, c1);
    }
    for (int i = m16; i < m; ++i) Edge(i, j, k, x, ldx, b, ldb, c, ldc);
  }
}
#else
void GemmAvx2(int, int, int, const float*, int, const float*, int, float*, int) {}
#endif

}  // namespace cairn::nn
