#pragma once
// Layer primitives shared by the learned networks (internal to core/learned).
// Activations are one column per sample: [features x n] column-major, the
// same memory as PyTorch's row-major [n, features].
#include <Eigen/Core>
#include <cmath>

#include "learned/gemm.h"
#include "learned/learned_model.h"

namespace cairn::nn {

using ConstRef = Eigen::Ref<const Eigen::MatrixXf>;

// y = w x + b, then max(y, 0) with relu (the product as Product's: the AVX2
// kernel where the CPU has it, which adds the bias and clamps as it stores).
inline void Dense(const LinearLayer& l, const ConstRef& x, Eigen::MatrixXf* y, bool relu = false) {
  y->resize(l.w.rows(), x.cols());
  if (l.w.size() > 0 && x.size() > 0 && GemmAvx2Available()) {
    GemmAvx2(static_cast<int>(l.w.rows()), static_cast<int>(x.cols()), static_cast<int>(l.w.cols()), l.w.data(),
             static_cast<int>(l.w.rows()), x.data(), static_cast<int>(x.outerStride()), y->data(),
             static_cast<int>(y->rows()), Epilogue{l.b.data(), relu});  // l.b: w.rows() floats, checked at load
    return;
  }
  y->noalias() = l.w * x;
  y->colwise() += l.b;
  if (relu) y->array() = y->array().max(0.f);
}

// C[m x n] = X[m x k] B[k x n] on raw column-major blocks with leading
// dimensions (parts of a larger matrix): the AVX2 kernel, else Eigen's.
inline void ProductBlock(int m, int n, int k, const float* x, int ldx, const float* b, int ldb, float* c, int ldc) {
  if (m == 0 || n == 0) return;
  if (k > 0 && GemmAvx2Available()) return GemmAvx2(m, n, k, x, ldx, b, ldb, c, ldc);
  using Block = Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>;
  Eigen::Map<Eigen::MatrixXf, 0, Eigen::OuterStride<>> out(c, m, n, Eigen::OuterStride<>(ldc));
  out.noalias() = Block(x, m, k, Eigen::OuterStride<>(ldx)) * Block(b, k, n, Eigen::OuterStride<>(ldb));
}

// c = x b: the AVX2 kernel where the CPU has it (this build targets plain
// x86-64, so Eigen's own product runs at SSE2), else Eigen's.
inline void Product(const Eigen::MatrixXf& x, const Eigen::MatrixXf& b, Eigen::MatrixXf* c) {
  c->resize(x.rows(), b.cols());
  ProductBlock(static_cast<int>(x.rows()), static_cast<int>(b.cols()), static_cast<int>(x.cols()), x.data(),
               static_cast<int>(x.rows()), b.data(), static_cast<int>(b.rows()), c->data(), static_cast<int>(c->rows()));
}

inline void Relu(Eigen::MatrixXf* y) { y->array() = y->array().max(0.f); }

// nn.LayerNorm over each column (biased variance, eps 1e-5 as PyTorch).
inline void LayerNormCols(const LayerNormLayer& ln, const ConstRef& x, Eigen::MatrixXf* y) {
  y->resize(x.rows(), x.cols());
  const float inv_n = 1.f / static_cast<float>(x.rows());
  for (Eigen::Index j = 0; j < x.cols(); ++j) {
    const float mean = x.col(j).sum() * inv_n;
    const float var = (x.col(j).array() - mean).square().sum() * inv_n;
    const float rstd = 1.f / std::sqrt(var + 1e-5f);
    y->col(j) = (((x.col(j).array() - mean) * rstd) * ln.w.array() + ln.b.array()).matrix();
  }
}

// F.gelu's exact form: x * Phi(x) (on AVX2, erf from a polynomial within 1.5e-7).
inline void Gelu(Eigen::MatrixXf* y) {
  float* p = y->data();
  if (y->size() > 0 && GemmAvx2Available()) return GeluAvx2(p, static_cast<long>(y->size()));
  for (Eigen::Index i = 0; i < y->size(); ++i) p[i] = 0.5f * p[i] * (1.f + std::erf(p[i] * 0.70710678118654752f));
}

// Softmax down each column, max-shifted for range, of s + col_add (one term
// per column) + add (s's shape), each where given.
inline void SoftmaxCols(Eigen::MatrixXf* s, const float* col_add = nullptr, const float* add = nullptr) {
  if (s->size() > 0 && GemmAvx2Available())
    return SoftmaxColsAvx2(s->data(), static_cast<int>(s->rows()), static_cast<int>(s->cols()), col_add, add);
  if (col_add) s->rowwise() += Eigen::Map<const Eigen::RowVectorXf>(col_add, s->cols());
  if (add) *s += Eigen::Map<const Eigen::MatrixXf>(add, s->rows(), s->cols());
  for (Eigen::Index j = 0; j < s->cols(); ++j) {
    auto c = s->col(j).array();
    c = (c - c.maxCoeff()).exp();
    c *= 1.f / c.sum();
  }
}

}  // namespace cairn::nn
