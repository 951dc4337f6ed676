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
      __m256 acc[6][2];
      for (auto& col : acc) col[0] = col[1] = _mm256_setzero_ps();
      for (int p = 0; p < k; ++p) {
        const float* xp = x + i + static_cast<long>(p) * ldx;
        const __m256 x0 = _mm256_loadu_ps(xp), x1 = _mm256_loadu_ps(xp + 8);
        for (int jj = 0; jj < 6; ++jj) {
          const __m256 bv = _mm256_broadcast_ss(b + p + static_cast<long>(j + jj) * ldb);
          acc[jj][0] = _mm256_fmadd_ps(x0, bv, acc[jj][0]);
          acc[jj][1] = _mm256_fmadd_ps(x1, bv, acc[jj][1]);
        }
      }
      for (int jj = 0; jj < 6; ++jj) {
        float* cj = c + i + static_cast<long>(j + jj) * ldc;
        _mm256_storeu_ps(cj, acc[jj][0]);
        _mm256_storeu_ps(cj + 8, acc[jj][1]);
      }
    }
    for (int i = m16; i < m; ++i)
      for (int jj = 0; jj < 6; ++jj) Edge(i, j + jj, k, x, ldx, b, ldb, c, ldc);
  }
  for (int j = n6; j < n; ++j)
    for (int i = 0; i < m; ++i) Edge(i, j, k, x, ldx, b, ldb, c, ldc);
}
#else
void GemmAvx2(int, int, int, const float*, int, const float*, int, float*, int) {}
#endif

}  // namespace cairn::nn
