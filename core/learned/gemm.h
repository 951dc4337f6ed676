#pragma once
// The float kernels on AVX2 + FMA, chosen at run time (gemm.cpp, the one
// file built for AVX2): the learned networks' matrix product, softmax, GELU
// and anchor bias, and the HNSW index's L2 distance. No Eigen here on purpose.
namespace cairn::nn {

// True when this CPU runs GemmAvx2 (AVX2 and FMA) and gemm.cpp was built for them.
bool GemmAvx2Available();
// Whether gemm.cpp was compiled with AVX2 + FMA (else its kernels are empty).
bool GemmAvx2Built();

// Applied to each finished element of C, in the kernel, where a separate
// pass over C would read it back from memory: + bias[row], then max(., 0).
struct Epilogue {
  const float* bias = nullptr;  // m floats, or none
  bool relu = false;
};

// C[m x n] = X[m x k] B[k x n] (then the epilogue), column-major with
// leading dimensions ldx, ldb, ldc. Only when GemmAvx2Available().
void GemmAvx2(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc,
              const Epilogue& epilogue = {});

// Softmax down each of `cols` contiguous columns of `rows` floats, in place
// (exp to within 2 ulp of libm's). Each column first gets col_add[j] added
// to every element and then `add` (rows x cols, column-major), where given:
// the attention logits' bias terms, in the pass that reads them anyway.
// Only when GemmAvx2Available().
void SoftmaxColsAvx2(float* data, int rows, int cols, const float* col_add = nullptr, const float* add = nullptr);

// x Phi(x) (F.gelu's exact form) in place, erf(x / sqrt 2) from Abramowitz
// and Stegun 7.1.26 (1.5e-7) plus float rounding. Only when GemmAvx2Available().
void GeluAvx2(float* data, long n);

// out[t] = -((px[t] - ax)^2 + (py[t] - ay)^2) * inv2s2 for t < n; returns
// the sum of exp(out[t]) (an anchored latent's bias and its mass). Only
// when GemmAvx2Available().
float AnchorBiasAvx2(const float* px, const float* py, int n, float ax, float ay, float inv2s2, float* out);

// Squared L2 distance in hnswlib's DISTFUNC form (the HNSW index's distance:
// hnswlib picks its SIMD at compile time, SSE on plain x86-64): a and b
// point at *static_cast<const size_t*>(dim) floats, a multiple of 8. Only
// when GemmAvx2Available().
float L2SqrAvx2(const void* a, const void* b, const void* dim);

}  // namespace cairn::nn
