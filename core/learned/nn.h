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

// c = x b: the AVX2 kernel where the CPU has it (this build targets plain
// x86-64, so Eigen's own product runs at SSE2), else Eigen's.
inline void Product(const Eigen::MatrixXf& x, const Eigen::MatrixXf& b, Eigen::MatrixXf* c) {
  c->resize(x.rows(), b.cols());
  if (x.size() > 0 && b.size() > 0 && GemmAvx2Available())
    GemmAvx2(static_cast<int>(x.rows()), static_cast<int>(b.cols()), static_cast<int>(x.cols()), x.data(),
             static_cast<int>(x.rows()), b.data(), static_cast<int>(b.rows()), c->data(), static_cast<int>(c->rows()));
  else
    c->noalias() = x * b;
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

// F.gelu's exact form: x * Phi(x).
inline void Gelu(Eigen::MatrixXf* y) {
  float* p = y->data();
  for (Eigen::Index i = 0; i < y->size(); ++i) p[i] = 0.5f * p[i] * (1.f + std::erf(p[i] * 0.70710678118654752f));
}

// Softmax down each column, max-shifted for range.
inline void SoftmaxCols(Eigen::MatrixXf* s) {
  if (s->size() > 0 && GemmAvx2Available())
    return SoftmaxColsAvx2(s->data(), static_cast<int>(s->rows()), static_cast<int>(s->cols()));
  for (Eigen::Index j = 0; j < s->cols(); ++j) {
    auto c = s->col(j).array();
    c = (c - c.maxCoeff()).exp();
    c *= 1.f / c.sum();
  }
}

}  // namespace cairn::nn
