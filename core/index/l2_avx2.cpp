#include "index/l2_avx2.h"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

namespace cairn {

#if defined(__AVX2__) && defined(__FMA__)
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
  const __m256 s = _mm256_add_ps(s0, s1);
  __m128 h = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  h = _mm_add_ps(h, _mm_movehl_ps(h, h));
  h = _mm_add_ss(h, _mm_movehdup_ps(h));
  return _mm_cvtss_f32(h);
}
#else
// Not an x86-64 build: never called (GemmAvx2Available() is false).
float L2SqrAvx2(const void* av, const void* bv, const void* dim) {
  const float* a = static_cast<const float*>(av);
  const float* b = static_cast<const float*>(bv);
  float s = 0.f;
  for (size_t i = 0, n = *static_cast<const size_t*>(dim); i < n; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return s;
}
#endif

}  // namespace cairn
