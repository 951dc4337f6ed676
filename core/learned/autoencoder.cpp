// Compression autoencoder: EncodeCloud (cells -> PointNet -> 8-bit codes) and
// DecodeLatent (codes -> folding decoder -> points). Preprocessing follows
// training/cairn_learned/data.py Cells, including its float64 steps.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include "common/cell_order.h"
#include "learned/learned_internal.h"
#include "learned/nn.h"

namespace cairn {
namespace {

constexpr int kPointChunk = 4096;  // points per encoder pass: activations stay cache-sized
constexpr int kCellChunk = 16;     // cells per decoder pass (x grid_side^2 columns)

}  // namespace

double LatentVoxel(const LearnedModel& model, const LatentCloud& latent) {
  // The float in the latent is the model's double rounded; use the exact
  // value whenever it is that, as the Python side does.
  return static_cast<float>(model.config.voxel_m) == latent.voxel_m ? model.config.voxel_m
                                                                    : static_cast<double>(latent.voxel_m);
}

CellFrame CellFrameOf(const Eigen::Vector3i& key, double voxel_m) {
  CellFrame f;
  f.centre = (key.cast<double>().array() + 0.5).matrix() * voxel_m;
  const double az = std::atan2(f.centre.y(), f.centre.x());
  f.c = std::cos(az);
  f.s = std::sin(az);
  return f;
}

EncodedCloud EncodeCloud(const LearnedModel& model, const std::vector<Eigen::Vector3f>& points) {
  const LearnedConfig& cfg = model.config;
  const auto& enc = model.encoder;
  const double v = cfg.voxel_m;
  const float vf = static_cast<float>(v);  // numpy divides the float32 cloud in float32

  // Cell key per point, then points grouped by cell in lexicographic key order.
  struct Entry {
    Eigen::Vector3i key;
    int index;
  };
  std::vector<Entry> entries;
  entries.reserve(points.size());
  constexpr float kMaxKey = 1073741824.f;  // 2^30
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    if (!p.allFinite()) continue;
    const float kx = std::floor(p.x() / vf), ky = std::floor(p.y() / vf), kz = std::floor(p.z() / vf);
    if (std::abs(kx) >= kMaxKey || std::abs(ky) >= kMaxKey || std::abs(kz) >= kMaxKey) continue;
    const Eigen::Vector3i key(static_cast<int>(kx), static_cast<int>(ky), static_cast<int>(kz));
    entries.push_back({key, static_cast<int>(i)});
  }
  // KeyLess order, then point index: a stable radix sort of packed keys
  // (common/cell_order.h) when they fit one integer, as every sensor cloud's do.
  const PackedCellKeys packed = PackCellKeys(entries.size(), [&](size_t i, int a) {
    return static_cast<uint32_t>(static_cast<int64_t>(entries[i].key[a]) + (int64_t{1} << 30));
  });
  if (packed.fits()) {
    const std::vector<uint32_t> order = StableCellOrder(packed);
    std::vector<Entry> sorted(entries.size());
    for (size_t i = 0; i < order.size(); ++i) sorted[i] = entries[order[i]];
    entries.swap(sorted);
  } else {
    std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
      return KeyLess(a.key, b.key) || (a.key == b.key && a.index < b.index);
    });
  }

  EncodedCloud out;
  LatentCloud& lat = out.latent;
  lat.voxel_m = vf;
  lat.code_bytes = cfg.code_bytes;
  lat.model = model.fingerprint;
  std::vector<int> cell_of(entries.size());
  std::vector<CellFrame> frames;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (i == 0 || entries[i].key != entries[i - 1].key) {
      lat.keys.push_back(entries[i].key);
      frames.push_back(CellFrameOf(entries[i].key, v));
    }
    cell_of[i] = static_cast<int>(lat.keys.size()) - 1;
  }
  const Eigen::Index n_cells = static_cast<Eigen::Index>(lat.keys.size());

  if (cfg.encoder == "cell_stats") {
    // The ablation: raw statistics of each cell's points (data.py cell_stats).
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(3, n_cells), sq = Eigen::MatrixXd::Zero(3, n_cells);
    Eigen::VectorXd count = Eigen::VectorXd::Zero(n_cells);
    std::vector<Eigen::Vector3d> offs(entries.size());
    for (size_t j = 0; j < entries.size(); ++j) {
      const CellFrame& f = frames[static_cast<size_t>(cell_of[j])];
      const Eigen::Vector3d d = (points[static_cast<size_t>(entries[j].index)].cast<double>() - f.centre) / v;
      offs[j] = Eigen::Vector3f(static_cast<float>(f.c * d.x() + f.s * d.y()),
                                static_cast<float>(-f.s * d.x() + f.c * d.y()), static_cast<float>(d.z()))
                    .cast<double>();
      sum.col(cell_of[j]) += offs[j];
      count(cell_of[j]) += 1;
    }
    const Eigen::MatrixXd mean = sum.array().rowwise() / count.transpose().array();
    for (size_t j = 0; j < entries.size(); ++j) sq.col(cell_of[j]) += (offs[j] - mean.col(cell_of[j])).cwiseAbs2();
    const Eigen::MatrixXd stdev = (sq.array().rowwise() / count.transpose().array()).sqrt();
    out.features.resize(n_cells, cfg.code_bytes);
    out.features.setZero();
    for (Eigen::Index i = 0; i < n_cells; ++i) {
      for (int k = 0; k < 3; ++k) {
        out.features(i, k) = static_cast<float>(std::clamp(mean(k, i) * 1.4, -1.0, 1.0));
        out.features(i, 3 + k) = static_cast<float>(std::clamp(stdev(k, i) * 4.0 - 1.0, -1.0, 1.0));
      }
      out.features(i, 6) = static_cast<float>(std::clamp(std::log(count(i)) / std::log(256.0) * 2.0 - 1.0, -1.0, 1.0));
    }
    lat.codes.resize(static_cast<size_t>(out.features.size()));
    for (Eigen::Index i = 0; i < n_cells; ++i)
      for (int k = 0; k < cfg.code_bytes; ++k) {
        const float q = std::nearbyint((out.features(i, k) + 1.f) * 127.5f);
        lat.codes[static_cast<size_t>(i * cfg.code_bytes + k)] = static_cast<uint8_t>(std::clamp(q, 0.f, 255.f));
      }
    return out;
  }

  // Per-point MLP and max pool per cell. Pooled values start at 0: they
  // come out of a ReLU, so an empty start never wins (as scatter_reduce on zeros).
  Eigen::MatrixXf pooled = Eigen::MatrixXf::Zero(enc.l2.w.rows(), n_cells);
  Eigen::MatrixXf x(3, kPointChunk), h1, h2;
  for (size_t start = 0; start < entries.size(); start += kPointChunk) {
    const size_t n = std::min<size_t>(kPointChunk, entries.size() - start);
    x.resize(3, static_cast<Eigen::Index>(n));
    for (size_t j = 0; j < n; ++j) {
      const CellFrame& f = frames[static_cast<size_t>(cell_of[start + j])];
      const Eigen::Vector3d d = (points[static_cast<size_t>(entries[start + j].index)].cast<double>() - f.centre) / v;
      x.col(static_cast<Eigen::Index>(j)) << static_cast<float>(f.c * d.x() + f.s * d.y()),
          static_cast<float>(-f.s * d.x() + f.c * d.y()), static_cast<float>(d.z());
    }
    nn::Dense(enc.l1, x, &h1, /*relu=*/true);
    nn::Dense(enc.l2, h1, &h2);
    for (size_t j = 0; j < n; ++j) {
      auto col = pooled.col(cell_of[start + j]);
      col = col.cwiseMax(h2.col(static_cast<Eigen::Index>(j)));  // max(pool, relu(h)) = max(pool, h) for pool >= 0
    }
  }

  Eigen::MatrixXf h3, feat;
  nn::Dense(enc.l3, pooled, &h3, /*relu=*/true);
  nn::Dense(enc.l4, h3, &feat);
  feat = feat.array().tanh().matrix();
  out.features = feat.transpose();
  // quantize(): clamp(round((f + 1) * 127.5), 0, 255); torch.round and
  // nearbyint (default mode) both round half to even.
  lat.codes.resize(static_cast<size_t>(feat.size()));
  for (Eigen::Index i = 0; i < feat.size(); ++i) {
    const float q = std::nearbyint((feat.data()[i] + 1.f) * 127.5f);
    lat.codes[static_cast<size_t>(i)] = static_cast<uint8_t>(std::clamp(q, 0.f, 255.f));
  }
  return out;
}

size_t UsableCells(const LearnedModel& model, const LatentCloud& latent) {
  const size_t dc = static_cast<size_t>(model.config.code_bytes);
  return latent.code_bytes == model.config.code_bytes ? std::min(latent.keys.size(), latent.codes.size() / dc) : 0;
}

Eigen::MatrixXf Dequantize(const LatentCloud& latent, size_t first, size_t count) {
  Eigen::MatrixXf f(latent.code_bytes, static_cast<Eigen::Index>(count));
  const uint8_t* c = latent.codes.data() + first * static_cast<size_t>(latent.code_bytes);
  for (Eigen::Index i = 0; i < f.size(); ++i) f.data()[i] = static_cast<float>(c[i]) / 127.5f - 1.f;
  return f;
}

std::vector<Eigen::Vector3f> DecodeLatent(const LearnedModel& model, const LatentCloud& latent,
                                          const DecodeConfig& config) {
  if (model.config.encoder != "pointnet") return {};  // raw cell statistics do not decode
  const auto& dec = model.decoder;
  const int dc = model.config.code_bytes;
  const bool trained = config.grid_side <= 0 || config.grid_side == model.config.decoder_side;
  const Eigen::MatrixXf dense = trained ? Eigen::MatrixXf() : FoldGrid(config.grid_side);
  const Eigen::MatrixXf& grid = trained ? dec.grid : dense;
  const Eigen::Index m = grid.cols();
  const size_t n_cells = UsableCells(model, latent);
  std::vector<Eigen::Vector3f> out;
  out.reserve(n_cells * static_cast<size_t>(m));
  const double v = LatentVoxel(model, latent);

  // Layers whose input is a concatenation [f, g] are split into per-cell and
  // per-grid-point parts, so each is multiplied once rather than fold^2 times.
  Eigen::MatrixXf grid_part;  // a1 on the grid + bias, hidden x fold^2
  nn::Dense({dec.a1.w.rightCols(2), dec.a1.b}, grid, &grid_part);
  const LinearLayer b1_q{dec.b1.w.rightCols(3), dec.b1.b};  // b1 on q1 + bias
  Eigen::MatrixXf cell_a, cell_b, h1, h2, q1, h3, q2;
  for (size_t first = 0; first < n_cells; first += kCellChunk) {
    const size_t n = std::min<size_t>(kCellChunk, n_cells - first);
    const Eigen::Index cols = static_cast<Eigen::Index>(n) * m;
    const Eigen::MatrixXf f = Dequantize(latent, first, n);
    cell_a.noalias() = dec.a1.w.leftCols(dc) * f;
    cell_b.noalias() = dec.b1.w.leftCols(dc) * f;
    h1.resize(grid_part.rows(), cols);
    for (Eigen::Index c = 0; c < static_cast<Eigen::Index>(n); ++c)
      h1.middleCols(c * m, m) = (grid_part.colwise() + cell_a.col(c)).cwiseMax(0.f);
    nn::Dense(dec.a2, h1, &h2, /*relu=*/true);
    nn::Dense(dec.a3, h2, &q1);
    nn::Dense(b1_q, q1, &h3);
    for (Eigen::Index c = 0; c < static_cast<Eigen::Index>(n); ++c) h3.middleCols(c * m, m).colwise() += cell_b.col(c);
    nn::Relu(&h3);
    nn::Dense(dec.b2, h3, &q2);
    q2 += q1;
    // Cells.to_world, in float64 like numpy.
    for (size_t c = 0; c < n; ++c) {
      const CellFrame fr = CellFrameOf(latent.keys[first + c], v);
      for (Eigen::Index g = 0; g < m; ++g) {
        const Eigen::Vector3d q = q2.col(static_cast<Eigen::Index>(c) * m + g).cast<double>();
        const Eigen::Vector3d r(fr.c * q.x() - fr.s * q.y(), fr.s * q.x() + fr.c * q.y(), q.z());
        out.push_back((fr.centre + v * r).cast<float>());
      }
    }
  }
  return out;
}

}  // namespace cairn
