#pragma once
// Inference of the learned path's networks (training/cairn_learned/model.py),
// op for op in Eigen, float32: a per-keypoint compression autoencoder
// (PointNet encoder to dc 8-bit codes, folding decoder back to fold^2
// points) and a yaw-robust retrieval descriptor (T-Net + Perceiver) computed
// from the codes alone, so a stored latent cloud can be searched without
// decoding it.
//
// Keypoints are the occupied cells (edge voxel_m) of a leveled cloud; local
// geometry lives in each cell's radial frame (offsets from the cell centre in
// voxel units, rotated by minus the azimuth of the centre about the sensor).
// The preprocessing matches training/cairn_learned/data.py and export.py
// exactly (including where they compute in float64); the parity test holds
// the two to 1e-4.
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/result.h"

namespace cairn {

// Architecture and preprocessing, from the weights file's __metadata__.
struct LearnedConfig {
  std::string format;  // must be "cairn-learned-1"
  // "pointnet": the trained compression encoder; "cell_stats": the ablation
  // without learned features (each cell's raw point statistics as its 8
  // codes: centroid, spread, log count), which has no encoder/decoder weights.
  std::string encoder = "pointnet";
  double voxel_m = 1.0;
  int code_bytes = 8;  // learned 8-bit codes per keypoint (metadata key "dc")
  int enc_h1 = 32, enc_h2 = 64;
  int dec_hidden = 128;
  int decoder_side = 8;    // the decoder emits side x side points per keypoint ("fold")
  int context_width = 32;  // neighbourhood context features per token ("ctx")
  std::vector<int> tnet = {64, 128, 64};
  std::vector<int> token = {64, 128};
  int latents = 16, width = 64;
  int self_blocks = 2, cross_rounds = 2;  // cross-attention rounds, each followed by self_blocks ("rounds")
  int out = 256;                          // descriptor size
  int ff_expansion = 2;                   // feed-forward width / model width ("ff")
  int max_tokens = 1024;
  double radius_scale = 40.0, z_scale = 5.0;  // token inputs r / radius_scale, z / z_scale
  // > 0: Retriever tokens are the cloud's visible shell, the cell nearest the
  // origin per bin of this many degrees of azimuth x elevation, so a submap
  // (scans from many positions) is compared as the scan from its centre
  // would see it. 0: every cell (models exported before this key).
  double visible_bin_deg = 0.0;

  // Token position: [r, z] plus sin/cos of pi 2^j r and of pi 2^j z, j < pos_freqs,
  // then sin k a, cos k a (k = 1..az_freqs) of the cell azimuth a plus the query yaw.
  int pos_freqs = 0;
  // > 0: tokens know their azimuth, so the descriptor keeps the scene's
  // layout and is not yaw invariant; queries are then described at
  // yaw_hypotheses yaws (2 pi j / yaw_hypotheses) and the nearest taken, as
  // Scan Context searches column shifts. 0: a yaw-invariant bag of rings.
  int az_freqs = 0;
  int yaw_hypotheses = 1;
  // 1: the unit descriptor is whitened (retriever.whiten: x -> W x + b,
  // PCA whitening fitted on the training sessions' descriptors) and
  // normalized again, so the few directions that carry most of the raw
  // descriptor's variance stop deciding the distance (README, Whitening).
  // 0: no whitening (models exported before this key).
  int whiten = 0;
  // > 0: anchored latents (model.py): latent l sits at a fixed point a_l of a
  // polar grid with this many sectors and attends to tokens near it (logit
  // bias -|xy - a_l|^2 inv2s2_l); it starts from latents_l + log1p(sum of
  // exp(bias)) x mass. The anchors are tensors of the file. Not yaw
  // invariant: queries use the rotation search, as with az_freqs.
  int anchor_sectors = 0;

  // Whether queries are described at yaw_hypotheses yaws.
  bool yaw_search() const { return az_freqs > 0 || anchor_sectors > 0; }

  int pos_width() const { return 2 + 4 * pos_freqs + 2 * az_freqs; }
  int token_input_width() const { return pos_width() + code_bytes + context_width; }  // Retriever token input
};

// Linear layers keep PyTorch's [out, in] weight layout: y = w x + b.
struct LinearLayer {
  Eigen::MatrixXf w;
  Eigen::VectorXf b;
};
struct LayerNormLayer {
  Eigen::VectorXf w, b;
};

struct LearnedModel {
  struct Encoder {
    LinearLayer l1, l2, l3, l4;
  };
  struct Decoder {
    LinearLayer a1, a2, a3, b1, b2;
    Eigen::MatrixXf grid;  // 2 x fold^2, fold_grid(): linspace(-0.4, 0.4, fold), x fastest
  };
  struct Block {
    bool cross = false;
    LayerNormLayer ln_x, ln_ctx, ln_ff;  // ln_ctx in cross blocks only
    LinearLayer q, k, v, o;
    LinearLayer ff1, ff2;
  };
  struct Retriever {
    LinearLayer c1, t1, t2, t3, t4, m1, m2;
    LayerNormLayer m_ln;
    Eigen::MatrixXf latents;  // width x latents: column l is latent l
    Eigen::MatrixXf anchors;  // 2 x latents (anchored latents only)
    Eigen::VectorXf anchor_inv2s2, mass;
    std::vector<Block> blocks;  // rounds x (cross, self_blocks x self)
    LinearLayer head;
    LinearLayer whiten;  // out x out (config.whiten only)
  };
  LearnedConfig config;
  // FNV-1a of the tensor bytes: stored with each submap's descriptor, so a
  // map ingested with other weights is never searched with these.
  uint32_t fingerprint = 0;
  Encoder encoder;
  Decoder decoder;
  Retriever retriever;
};

// Reads and validates a cairn-learned-1 safetensors file: every metadata key
// present and well formed, every tensor present with the shape the config
// implies, nothing unexpected.
Result<LearnedModel> LoadLearnedModel(const std::string& path);
// Parses __metadata__ alone (errors name the key and what was expected).
Result<LearnedConfig> ParseLearnedConfig(const std::map<std::string, std::string>& metadata);
// The tensors a config implies, state_dict name -> shape, as the loader checks them.
std::vector<std::pair<std::string, std::vector<int64_t>>> ExpectedLearnedTensors(const LearnedConfig& config);

// The stored form of a cloud: keypoint cells and their 8-bit codes.
struct LatentCloud {
  float voxel_m = 1.f;
  std::vector<Eigen::Vector3i> keys;  // floor(p / voxel_m), sorted lexicographically (kx, ky, kz)
  std::vector<uint8_t> codes;         // keys.size() x dc, row-major
  int code_bytes = 0;
  uint32_t model = 0;  // fingerprint of the weights that made the codes (0: unknown)
  // Direction of travel in this cloud's frame [rad about z] (0: along x, or
  // unknown). A map's submaps are described in the travel frame: the
  // Retriever learnt from sensors that look along travel, and a sensor
  // mounted at another yaw (Boreas': 47 degrees) otherwise shows it streets
  // at angles it never saw. Queries search every yaw and ignore it.
  float travel_yaw_rad = 0.f;
  size_t size() const { return keys.size(); }
};

// Whether `latent`'s codes are this model's: the same dc and voxel, and the
// same fingerprint where the latent records one (version-1 blobs do not).
// Codes of other weights would decode and describe to nonsense, not fail,
// so every reader of stored or sent codes checks this first.
Status CheckLatentModel(const LatentCloud& latent, const LearnedModel& model);

struct EncodedCloud {
  LatentCloud latent;
  Eigen::MatrixXf features;  // N x dc encoder outputs in (-1, 1), before quantization
};

// Non-finite points and points beyond +-2^30 cells are dropped (their cell
// key would not fit an int).
EncodedCloud EncodeCloud(const LearnedModel& model, const std::vector<Eigen::Vector3f>& leveled_points);

// The folding decoder maps a code and a point of the square [-0.4, 0.4]^2
// to a point; it was trained on a fold x fold lattice of that square, but
// it is a continuous map, so it can be sampled more densely when decoding:
// the stored codes and their bits do not change, the surface is drawn with
// more points (bench_compression measures the Chamfer distance per side).
struct DecodeConfig {
  int grid_side = 0;  // points per cell = grid_side^2; 0: the trained fold
};
// torch.linspace(-0.4, 0.4, side) squared, x fastest: 2 x side^2.
Eigen::MatrixXf FoldGrid(int side);

// grid_side^2 points per cell, cell-major then grid order, in cloud
// coordinates. A latent whose dc is not the model's decodes to nothing (as
// it gives no tokens).
std::vector<Eigen::Vector3f> DecodeLatent(const LearnedModel& model, const LatentCloud& latent,
                                          const DecodeConfig& config = {});

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Retriever token inputs [T x din] (export.py retriever_inputs): the token
// cells (visible shell or all, see visible_bin_deg), context over them, then
// at most max_tokens kept by a fixed stride; azimuths turned by yaw_rad.
RowMatrixXf RetrieverTokens(const LearnedModel& model, const LatentCloud& latent, double yaw_rad = 0.0);
// The query yaw of hypothesis j: 2 pi j / yaw_hypotheses.
double YawHypothesis(const LearnedConfig& config, int j);
// The visible shell (data.py visible_cells): ascending indices of the cells
// nearest the origin per azimuth x elevation bin of bin_deg degrees.
std::vector<size_t> VisibleCells(const LatentCloud& latent, double voxel_m, double bin_deg);
// The tokens' (x, y) turned by yaw_rad, 2 x T (what anchored latents attend by).
Eigen::Matrix2Xf RetrieverTokenPositions(const LearnedModel& model, const LatentCloud& latent, double yaw_rad = 0.0);
// Unit-norm descriptor [out] from token inputs (and, for anchored latents,
// their positions); all-zero for no tokens or positions that do not fit.
Eigen::VectorXf RetrieverDescriptorFromTokens(const LearnedModel& model, const RowMatrixXf& tokens,
                                              const Eigen::Matrix2Xf& positions = Eigen::Matrix2Xf());
// The descriptor of the cloud turned by yaw_rad about z.
Eigen::VectorXf RetrieverDescriptor(const LearnedModel& model, const LatentCloud& latent, double yaw_rad = 0.0);
// The stored (map-side) descriptor: the cloud in its travel frame, turned by
// -latent.travel_yaw_rad so that travel points along x.
Eigen::VectorXf MapRetrieverDescriptor(const LearnedModel& model, const LatentCloud& latent);
// How finely a query is described; 0 keeps the model's own value. Fewer
// yaws or tokens cost proportionally less (the cross blocks scale with both).
struct RetrieverQueryConfig {
  int yaw_hypotheses = 0;  // yaws 2 pi j / n searched
  int max_tokens = 0;      // token cells kept by the fixed stride
};
// A query's descriptors, one per yaw hypothesis (one when !yaw_search()).
// Tokens are built once; without az_freqs their features are computed once
// too, and only the anchored latents' bias turns with the yaw.
std::vector<Eigen::VectorXf> RetrieverQueryDescriptors(const LearnedModel& model, const LatentCloud& latent,
                                                       const RetrieverQueryConfig& config = {});

}  // namespace cairn
