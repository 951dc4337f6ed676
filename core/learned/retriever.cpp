// Retriever descriptor: token inputs (export.py retriever_inputs) and the
// T-Net + Perceiver forward pass (model.py Retriever.forward, mask all ones).
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <utility>

#include "learned/learned_internal.h"
#include "learned/nn.h"

namespace cairn {
namespace {

// One attention block on the latents of `groups` descriptors laid side by
// side ([width x groups * latents]), pre-norm residual, one head. Cross
// blocks attend to the same context columns for every group, so the yaw
// hypotheses of one query share one product over the tokens; self blocks
// attend within each group.
// Keys and values are never formed per context column: with K = Wk C + bk,
// K^T Q = C^T (Wk^T Q) + bk^T Q, and V P = Wv (C P) + bv since softmax
// columns sum to one. Cross blocks see ~1000 tokens but only 16 latents, so
// this turns the two [width x dkv] projections of every token into two thin
// products: about 4x fewer flops for the whole descriptor's cross blocks.
// `ctx` is LayerNorm(tokens) of this block and `ctx_t` its transpose
// (cross blocks only): both products over the tokens go through nn::Product.
void RunBlock(const LearnedModel::Block& b, const Eigen::MatrixXf* ctx, const Eigen::MatrixXf* ctx_t,
              const Eigen::MatrixXf* bias, int groups, Eigen::MatrixXf* lat) {
  Eigen::MatrixXf h, q, wk_t, kq, s, cs, ht, a, o, f1, f2;
  Eigen::VectorXf kb;
  nn::LayerNormCols(b.ln_x, *lat, &h);
  nn::Dense(b.q, h, &q);
  // The scale goes into Wk^T Q and bk^T Q before the products over the
  // tokens; where it is a power of two (width 4, 16, 64, ...; the committed
  // model's is 1/8) that changes no float.
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(q.rows())));
  wk_t = b.k.w.transpose();
  nn::Product(wk_t, q, &kq);
  kq *= scale;
  kb.noalias() = q.transpose() * b.k.b;
  kb *= scale;
  if (b.cross) {
    nn::Product(*ctx_t, kq, &s);  // [context x latents]: softmax runs down columns
    nn::SoftmaxCols(&s, kb.data(), bias ? bias->data() : nullptr);  // anchored latents: bias [context x latents]
    nn::Product(*ctx, s, &cs);
  } else {
    const int w = static_cast<int>(h.rows()), n = static_cast<int>(lat->cols() / groups);
    ht = h.transpose();  // group g's H^T: rows g n .. g n + n - 1
    s.resize(n, lat->cols());
    cs.resize(w, lat->cols());
    for (int g = 0; g < groups; ++g)
      nn::ProductBlock(n, n, w, ht.data() + static_cast<long>(g) * n, static_cast<int>(ht.rows()),
                       kq.data() + static_cast<long>(g) * n * w, w, s.data() + static_cast<long>(g) * n * n, n);
    nn::SoftmaxCols(&s, kb.data());
    for (int g = 0; g < groups; ++g)
      nn::ProductBlock(w, n, n, h.data() + static_cast<long>(g) * n * w, w, s.data() + static_cast<long>(g) * n * n,
                       n, cs.data() + static_cast<long>(g) * n * w, w);
  }
  nn::Dense(b.v, cs, &a);
  nn::Dense(b.o, a, &o);
  *lat += o;
  nn::LayerNormCols(b.ln_ff, *lat, &h);
  nn::Dense(b.ff1, h, &f1);
  nn::Gelu(&f1);
  nn::Dense(b.ff2, f1, &f2);
  *lat += f2;
}

std::vector<size_t> VisibleOf(const std::vector<Eigen::Vector3i>& keys, size_t n, double voxel_m, double bin_deg) {
  if (!(bin_deg > 0)) return {};
  // Same float64 operations and libm calls as numpy, so bins agree exactly.
  const double step = bin_deg * (M_PI / 180.0);
  const int64_t n_el = static_cast<int64_t>(std::ceil(M_PI / step)) + 1;
  struct Entry {
    int64_t bin;
    double r2;
    size_t index;
  };
  std::vector<Entry> e(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d c = (keys[i].cast<double>().array() + 0.5).matrix() * voxel_m;
    const double az = std::atan2(c.y(), c.x());
    const double el = std::atan2(c.z(), std::hypot(c.x(), c.y()));
    const int64_t bin = static_cast<int64_t>(std::floor((az + M_PI) / step)) * n_el +
                        static_cast<int64_t>(std::floor((el + M_PI / 2) / step));
    e[i] = {bin, c.x() * c.x() + c.y() * c.y() + c.z() * c.z(), i};
  }
  // Ties go to the smaller key (numpy's index order on sorted keys), so the
  // shell does not depend on the order keys arrive in.
  std::sort(e.begin(), e.end(), [&](const Entry& a, const Entry& b) {
    if (a.bin != b.bin) return a.bin < b.bin;
    if (a.r2 != b.r2) return a.r2 < b.r2;
    return KeyLess(keys[a.index], keys[b.index]);
  });
  std::vector<size_t> out;
  for (size_t i = 0; i < n; ++i)
    if (i == 0 || e[i].bin != e[i - 1].bin) out.push_back(e[i].index);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::vector<size_t> VisibleCells(const LatentCloud& latent, double voxel_m, double bin_deg) {
  return VisibleOf(latent.keys, latent.keys.size(), voxel_m, bin_deg);
}

namespace {

// The azimuth terms of every token at one yaw (model.py Retriever.position:
// float64, rounded to float32).
void SetTokenYaw(const LearnedConfig& cfg, const std::vector<double>& azimuth, double yaw_rad, RowMatrixXf* tokens) {
  if (cfg.az_freqs == 0) return;
  const int first = cfg.pos_width() - 2 * cfg.az_freqs;
  for (Eigen::Index t = 0; t < tokens->rows(); ++t) {
    const double a = azimuth[static_cast<size_t>(t)] + yaw_rad;
    for (int k = 1; k <= cfg.az_freqs; ++k) {
      (*tokens)(t, first + k - 1) = static_cast<float>(std::sin(a * k));
      (*tokens)(t, first + cfg.az_freqs + k - 1) = static_cast<float>(std::cos(a * k));
    }
  }
}

// Token (x, y) turned by yaw (export.py TokenSource.positions: float64, rounded).
Eigen::Matrix2Xf TurnedPositions(const std::vector<Eigen::Vector2d>& xy, double yaw_rad) {
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  Eigen::Matrix2Xf out(2, static_cast<Eigen::Index>(xy.size()));
  for (size_t i = 0; i < xy.size(); ++i)
    out.col(static_cast<Eigen::Index>(i)) << static_cast<float>(c * xy[i].x() - s * xy[i].y()),
        static_cast<float>(s * xy[i].x() + c * xy[i].y());
  return out;
}

// Token inputs and each token cell's azimuth and (x, y), before any yaw.
struct TokenSet {
  RowMatrixXf tokens;
  std::vector<double> azimuth;
  std::vector<Eigen::Vector2d> xy;
};

TokenSet BuildTokens(const LearnedModel& model, const LatentCloud& full, int max_tokens = 0) {
  TokenSet out;
  const LearnedConfig& cfg = model.config;
  // Token cells: the visible shell, as a latent of its own (index order keeps keys sorted).
  LatentCloud shell;
  const LatentCloud* token_cells = &full;
  if (cfg.visible_bin_deg > 0) {
    const std::vector<size_t> vis =
        VisibleOf(full.keys, UsableCells(model, full), LatentVoxel(model, full), cfg.visible_bin_deg);
    shell.voxel_m = full.voxel_m;
    shell.code_bytes = full.code_bytes;
    const size_t dc = static_cast<size_t>(full.code_bytes);
    shell.keys.reserve(vis.size());
    shell.codes.reserve(vis.size() * dc);
    for (size_t i : vis) {
      shell.keys.push_back(full.keys[i]);
      shell.codes.insert(shell.codes.end(), full.codes.begin() + static_cast<std::ptrdiff_t>(i * dc),
                         full.codes.begin() + static_cast<std::ptrdiff_t>((i + 1) * dc));
    }
    token_cells = &shell;
  }
  const LatentCloud& latent = *token_cells;
  const auto& r = model.retriever;
  const int dc = cfg.code_bytes;
  const size_t n = UsableCells(model, latent);
  const size_t t_count = std::min(n, static_cast<size_t>(max_tokens > 0 ? max_tokens : cfg.max_tokens));
  RowMatrixXf& tokens = out.tokens;
  tokens.resize(static_cast<Eigen::Index>(t_count), cfg.token_input_width());
  out.azimuth.assign(t_count, 0.0);
  out.xy.assign(t_count, Eigen::Vector2d::Zero());
  if (t_count == 0) return out;
  // Row-major [T, din] is column-major [din, T]: one column per token.
  Eigen::Map<Eigen::MatrixXf> x(tokens.data(), cfg.token_input_width(), static_cast<Eigen::Index>(t_count));
  const double v = LatentVoxel(model, latent);

  // Neighbour lookup needs keys in sorted order; encoded latents already are.
  std::vector<int> order;
  const auto key_less = [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) { return KeyLess(a, b); };
  if (!std::is_sorted(latent.keys.begin(), latent.keys.begin() + static_cast<std::ptrdiff_t>(n), key_less)) {
    order.resize(n);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return KeyLess(latent.keys[a], latent.keys[b]); });
  }
  const auto sorted_key = [&](size_t i) -> const Eigen::Vector3i& { return latent.keys[order.empty() ? i : order[i]]; };
  const auto cell_at = [&](size_t i) { return order.empty() ? static_cast<int>(i) : order[i]; };

  // c1([offset, f_j]) = W_off offset + (W_f f_j + b): the second term per cell, once.
  const Eigen::MatrixXf f = Dequantize(latent, 0, n);
  Eigen::MatrixXf cell_term;
  nn::Dense({r.c1.w.rightCols(dc), r.c1.b}, f, &cell_term);
  const Eigen::MatrixXf w_off = r.c1.w.leftCols(3);

  Eigen::VectorXf acc(cfg.context_width);
  for (size_t t = 0; t < t_count; ++t) {
    // Fixed stride (integer arithmetic, as numpy's (arange(T) * N) // T).
    const size_t i = n > t_count ? static_cast<size_t>((static_cast<uint64_t>(t) * n) / t_count) : t;
    const Eigen::Vector3i& key = latent.keys[i];
    const CellFrame fr = CellFrameOf(key, v);
    auto col = x.col(static_cast<Eigen::Index>(t));
    col(0) = static_cast<float>(std::hypot(fr.centre.x(), fr.centre.y()) / cfg.radius_scale);
    col(1) = static_cast<float>(fr.centre.z() / cfg.z_scale);
    for (int ch = 0; ch < 2; ++ch) {  // model.py Retriever.position, float32 as torch
      const float u = col(ch);
      for (int j = 0; j < cfg.pos_freqs; ++j) {
        const float a = u * static_cast<float>(M_PI * static_cast<double>(1 << j));
        col(2 + ch * 2 * cfg.pos_freqs + j) = std::sin(a);
        col(2 + ch * 2 * cfg.pos_freqs + cfg.pos_freqs + j) = std::cos(a);
      }
    }
    col.segment(cfg.pos_width(), dc) = f.col(static_cast<Eigen::Index>(i));
    // Context: max over the occupied cells of the 3x3x3 neighbourhood of
    // ReLU(c1(...)); acc starts at 0 (= ReLU floor, and the value with none).
    // Max is exact and order-free, so walking (dx, dy) columns of the sorted
    // keys gives what the 26-offset loop gives.
    acc.setZero();
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        const Eigen::Vector3i lo(key.x() + dx, key.y() + dy, key.z() - 1);
        size_t a = 0, b = n;  // lower_bound of lo
        while (a < b) {
          const size_t mid = (a + b) / 2;
          if (KeyLess(sorted_key(mid), lo))
            a = mid + 1;
          else
            b = mid;
        }
        for (; a < n; ++a) {
          const Eigen::Vector3i& k = sorted_key(a);
          if (k.x() != lo.x() || k.y() != lo.y() || k.z() > key.z() + 1) break;
          const int dz = k.z() - key.z();
          if (dx == 0 && dy == 0 && dz == 0) continue;
          // Radial-frame offset in float64, rounded to float32, as export.py.
          const float ox = static_cast<float>(fr.c * dx + fr.s * dy);
          const float oy = static_cast<float>(-fr.s * dx + fr.c * dy);
          const float oz = static_cast<float>(dz);
          acc = acc.cwiseMax(cell_term.col(cell_at(a)) + w_off.col(0) * ox + w_off.col(1) * oy + w_off.col(2) * oz);
        }
      }
    }
    col.tail(cfg.context_width) = acc;
    out.azimuth[t] = std::atan2(fr.centre.y(), fr.centre.x());
    out.xy[t] = fr.centre.head<2>();
  }
  return out;
}

// T-Net, token MLP and LayerNorm: token features [token width x T].
Eigen::MatrixXf TokenFeatures(const LearnedModel& model, const RowMatrixXf& tokens) {
  const auto& r = model.retriever;
  const int din = model.config.token_input_width();
  const Eigen::Map<const Eigen::MatrixXf> x(tokens.data(), din, tokens.rows());
  // T-Net: x' = x (I + T), i.e. per column x + T^T x. t4's output viewed as a
  // row-major [din, din] T is, read column-major, T^T.
  Eigen::MatrixXf h1, h2, g, t, xt, m1, m2, tok;
  nn::Dense(r.t1, x, &h1, /*relu=*/true);
  nn::Dense(r.t2, h1, &h2);
  const Eigen::VectorXf pooled = h2.rowwise().maxCoeff().cwiseMax(0.f);  // ReLU then max over tokens
  nn::Dense(r.t3, pooled, &g, /*relu=*/true);
  nn::Dense(r.t4, g, &t);
  const Eigen::Map<const Eigen::MatrixXf> t_transposed(t.data(), din, din);
  xt = x;
  xt.noalias() += t_transposed * x;
  nn::Dense(r.m1, xt, &m1, /*relu=*/true);
  nn::Dense(r.m2, m1, &m2);
  nn::LayerNormCols(r.m_ln, m2, &tok);
  return tok;
}

// The Perceiver on token features to one unit descriptor per yaw: the
// latents of all yaws run as one batch (only the anchored latents' bias
// depends on the yaw, through the turned token positions).
std::vector<Eigen::VectorXf> PerceiverDescriptors(const LearnedModel& model, const Eigen::MatrixXf& tok,
                                                  const std::vector<Eigen::Matrix2Xf>& positions) {
  const auto& r = model.retriever;
  const bool anchored = model.config.anchor_sectors > 0;
  const int groups = static_cast<int>(positions.size());
  const Eigen::Index l_count = r.latents.cols(), n = tok.cols();
  Eigen::MatrixXf lat = r.latents.replicate(1, groups);  // width x (groups * latents)
  Eigen::MatrixXf bias;
  if (anchored) {
    // model.py Retriever.anchor_bias, float32: bias [tokens x latents], mass per latent.
    bias.resize(n, groups * l_count);
    const bool avx2 = nn::GemmAvx2Available();
    Eigen::VectorXf px, py;
    for (int g = 0; g < groups; ++g) {
      const Eigen::Matrix2Xf& p = positions[static_cast<size_t>(g)];
      px = p.row(0).transpose(), py = p.row(1).transpose();
      for (Eigen::Index l = 0; l < l_count; ++l) {
        auto col = bias.col(g * l_count + l);
        float mass;
        if (avx2) {
          mass = nn::AnchorBiasAvx2(px.data(), py.data(), static_cast<int>(n), r.anchors(0, l), r.anchors(1, l),
                                    r.anchor_inv2s2(l), col.data());
        } else {
          col.array() = -((px.array() - r.anchors(0, l)).square() + (py.array() - r.anchors(1, l)).square()) *
                        r.anchor_inv2s2(l);
          mass = col.array().exp().sum();
        }
        lat.col(g * l_count + l) += std::log1p(mass) * r.mass;
      }
    }
  }
  Eigen::MatrixXf ctx, ctx_t;
  for (const auto& b : r.blocks) {
    if (b.cross) {
      nn::LayerNormCols(b.ln_ctx, tok, &ctx);
      ctx_t = ctx.transpose();
    }
    RunBlock(b, b.cross ? &ctx : nullptr, b.cross ? &ctx_t : nullptr, anchored ? &bias : nullptr, groups, &lat);
  }

  // Flattened row-major [latents, width] is each group's column-major memory.
  const Eigen::Map<const Eigen::MatrixXf> flat(lat.data(), lat.rows() * l_count, groups);
  Eigen::MatrixXf d;
  nn::Dense(r.head, flat, &d);
  for (Eigen::Index g = 0; g < d.cols(); ++g) d.col(g) /= std::max(d.col(g).norm(), 1e-12f);  // F.normalize
  if (model.config.whiten) {  // as model.py Retriever.whitened
    Eigen::MatrixXf w;
    nn::Dense(r.whiten, d, &w);
    for (Eigen::Index g = 0; g < w.cols(); ++g) w.col(g) /= std::max(w.col(g).norm(), 1e-12f);
    d = std::move(w);
  }
  std::vector<Eigen::VectorXf> out;
  out.reserve(static_cast<size_t>(groups));
  for (Eigen::Index g = 0; g < d.cols(); ++g) out.emplace_back(d.col(g));
  return out;
}

}  // namespace

double YawHypothesis(const LearnedConfig& config, int j) {
  return 2.0 * M_PI * j / config.yaw_hypotheses;  // export.py yaw_hypothesis
}

RowMatrixXf RetrieverTokens(const LearnedModel& model, const LatentCloud& latent, double yaw_rad) {
  TokenSet ts = BuildTokens(model, latent);
  SetTokenYaw(model.config, ts.azimuth, yaw_rad, &ts.tokens);
  return std::move(ts.tokens);
}

Eigen::Matrix2Xf RetrieverTokenPositions(const LearnedModel& model, const LatentCloud& latent, double yaw_rad) {
  return TurnedPositions(BuildTokens(model, latent).xy, yaw_rad);
}

Eigen::VectorXf RetrieverDescriptorFromTokens(const LearnedModel& model, const RowMatrixXf& tokens,
                                              const Eigen::Matrix2Xf& positions) {
  const LearnedConfig& cfg = model.config;
  const bool anchored = cfg.anchor_sectors > 0;
  if (tokens.rows() == 0 || tokens.cols() != cfg.token_input_width() || (anchored && positions.cols() != tokens.rows()))
    return Eigen::VectorXf::Zero(cfg.out);
  return PerceiverDescriptors(model, TokenFeatures(model, tokens), {positions}).front();
}

Eigen::VectorXf RetrieverDescriptor(const LearnedModel& model, const LatentCloud& latent, double yaw_rad) {
  TokenSet ts = BuildTokens(model, latent);
  SetTokenYaw(model.config, ts.azimuth, yaw_rad, &ts.tokens);
  return RetrieverDescriptorFromTokens(model, ts.tokens, TurnedPositions(ts.xy, yaw_rad));
}

Eigen::VectorXf MapRetrieverDescriptor(const LearnedModel& model, const LatentCloud& latent) {
  return RetrieverDescriptor(model, latent, -static_cast<double>(latent.travel_yaw_rad));
}

std::vector<Eigen::VectorXf> RetrieverQueryDescriptors(const LearnedModel& model, const LatentCloud& latent,
                                                       const RetrieverQueryConfig& query) {
  LearnedConfig cfg = model.config;
  if (query.yaw_hypotheses > 0) cfg.yaw_hypotheses = query.yaw_hypotheses;
  TokenSet ts = BuildTokens(model, latent, query.max_tokens);
  const int hypotheses = cfg.yaw_search() ? cfg.yaw_hypotheses : 1;
  std::vector<Eigen::VectorXf> out;
  out.reserve(static_cast<size_t>(hypotheses));
  if (ts.tokens.rows() == 0) {
    out.assign(static_cast<size_t>(hypotheses), Eigen::VectorXf::Zero(cfg.out));
    return out;
  }
  // Without azimuth inputs the token features do not depend on the yaw (only
  // the anchored latents' bias does): the T-Net and token MLP run once and
  // the Perceiver runs every hypothesis in one batch.
  std::vector<Eigen::Matrix2Xf> positions;
  for (int j = 0; j < hypotheses; ++j) positions.push_back(TurnedPositions(ts.xy, YawHypothesis(cfg, j)));
  if (cfg.az_freqs == 0) return PerceiverDescriptors(model, TokenFeatures(model, ts.tokens), positions);
  for (int j = 0; j < hypotheses; ++j) {
    SetTokenYaw(cfg, ts.azimuth, YawHypothesis(cfg, j), &ts.tokens);
    out.push_back(PerceiverDescriptors(model, TokenFeatures(model, ts.tokens), {positions[static_cast<size_t>(j)]}).front());
  }
  return out;
}

}  // namespace cairn
