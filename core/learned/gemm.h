#pragma once
// A float matrix product for the Retriever's products over the tokens
// (gemm.cpp): AVX2 + FMA, chosen at run time. No Eigen here on purpose.
namespace cairn::nn {

// True when this CPU runs GemmAvx2 (AVX2 and FMA, and a build for x86-64).
bool GemmAvx2Available();

// C[m x n] = X[m x k] B[k x n], column-major with leading dimensions ldx,
// ldb, ldc. Only when GemmAvx2Available().
void GemmAvx2(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc);

}  // namespace cairn::nn
