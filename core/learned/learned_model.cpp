// Config and weight loading; the networks are in autoencoder.cpp and retriever.cpp.
#include "learned/learned_model.h"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "learned/gemm.h"
#include "learned/safetensors.h"

namespace cairn {

namespace nn {
bool GemmAvx2Available() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  static const bool has = GemmAvx2Built() && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
#else
  return false;  // gemm.cpp is built for AVX2 on x86-64 only
#endif
}
}  // namespace nn
namespace {

constexpr const char* kFormat = "cairn-learned-1";

using Shape = std::vector<int64_t>;

class MetaReader {
 public:
  explicit MetaReader(const std::map<std::string, std::string>& m) : m_(m) {}

  const std::string* Get(const char* key) {
    const auto it = m_.find(key);
    if (it != m_.end()) return &it->second;
    Fail(std::string("metadata key \"") + key + "\" is missing");
    return nullptr;
  }

  // Strict: the whole value must be an integer >= min.
  void Int(const char* key, int min, int* out) {
    const std::string* s = Get(key);
    if (!s) return;
    if (!ParseInt(*s, out) || *out < min)
      Fail(std::string("metadata key \"") + key + "\" = \"" + *s + "\": expected an integer >= " + std::to_string(min));
  }

  void PositiveReal(const char* key, double* out) { Real(key, false, out); }
  void NonNegativeReal(const char* key, double* out) { Real(key, true, out); }

  void Real(const char* key, bool zero_ok, double* out) {
    const std::string* s = Get(key);
    if (!s) return;
    char* end = nullptr;
    errno = 0;
    const double v = s->empty() ? NAN : std::strtod(s->c_str(), &end);
    if (s->empty() || errno != 0 || end != s->c_str() + s->size() || !std::isfinite(v) || v < 0 || (v == 0 && !zero_ok))
      Fail(std::string("metadata key \"") + key + "\" = \"" + *s + "\": expected a " +
           (zero_ok ? "non-negative" : "positive") + " number");
    else
      *out = v;
  }

  // "64,128,64": exactly `count` integers >= 1.
  void IntList(const char* key, size_t count, std::vector<int>* out) {
    const std::string* s = Get(key);
    if (!s) return;
    std::vector<int> v;
    size_t start = 0;
    bool ok = true;
    while (ok) {
      const size_t comma = s->find(',', start);
      int x = 0;
      ok = ParseInt(s->substr(start, comma == std::string::npos ? std::string::npos : comma - start), &x) && x >= 1;
      v.push_back(x);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (!ok || v.size() != count)
      Fail(std::string("metadata key \"") + key + "\" = \"" + *s + "\": expected " + std::to_string(count) +
           " comma-separated integers >= 1");
    else
      *out = v;
  }

  const std::string& error() const { return error_; }

 private:
  static bool ParseInt(const std::string& s, int* out) {
    if (s.empty() || (s[0] != '-' && (s[0] < '0' || s[0] > '9'))) return false;
    char* end = nullptr;
    errno = 0;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (errno != 0 || end != s.c_str() + s.size() || v < INT_MIN || v > INT_MAX) return false;
    *out = static_cast<int>(v);
    return true;
  }
  void Fail(const std::string& e) {
    if (error_.empty()) error_ = e;  // the first problem is the useful one
  }

  const std::map<std::string, std::string>& m_;
  std::string error_;
};

void AddLinear(const std::string& name, int64_t out, int64_t in, std::vector<std::pair<std::string, Shape>>* t) {
  t->emplace_back(name + ".weight", Shape{out, in});
  t->emplace_back(name + ".bias", Shape{out});
}
void AddNorm(const std::string& name, int64_t d, std::vector<std::pair<std::string, Shape>>* t) {
  t->emplace_back(name + ".weight", Shape{d});
  t->emplace_back(name + ".bias", Shape{d});
}

// Block i is a cross-attention block when it opens a round.
bool IsCross(const LearnedConfig& c, int i) { return i % (1 + c.self_blocks) == 0; }

class WeightReader {
 public:
  explicit WeightReader(const SafeTensors& st) : st_(st) {}

  Eigen::MatrixXf Matrix(const std::string& name) {
    const TensorInfo* t = st_.Find(name);
    const auto v = st_.Floats(name).value();  // present, F32 and shaped: checked before
    const int64_t rows = t->shape[0], cols = t->numel() / std::max<int64_t>(rows, 1);
    return Eigen::Map<const RowMatrixXf>(v.data(), rows, cols);  // [out, in] row-major -> Eigen
  }
  Eigen::VectorXf Vector(const std::string& name) {
    const auto v = st_.Floats(name).value();
    return Eigen::Map<const Eigen::VectorXf>(v.data(), static_cast<Eigen::Index>(v.size()));
  }
  LinearLayer Linear(const std::string& name) { return {Matrix(name + ".weight"), Vector(name + ".bias")}; }
  LayerNormLayer Norm(const std::string& name) { return {Vector(name + ".weight"), Vector(name + ".bias")}; }

 private:
  const SafeTensors& st_;
};

}  // namespace

Result<LearnedConfig> ParseLearnedConfig(const std::map<std::string, std::string>& metadata) {
  LearnedConfig c;
  MetaReader r(metadata);
  if (const std::string* f = r.Get("format")) {
    c.format = *f;
    if (*f != kFormat)
      return MakeError("metadata key \"format\" = \"" + *f + "\": expected \"" + kFormat +
                       "\" (not a Cairn learned model, or a newer one)");
  }
  if (auto it = metadata.find("encoder"); it != metadata.end()) {
    if (it->second != "pointnet" && it->second != "cell_stats")
      return MakeError("metadata key \"encoder\" = \"" + it->second + "\": expected \"pointnet\" or \"cell_stats\"");
    c.encoder = it->second;
  }
  r.PositiveReal("voxel_m", &c.voxel_m);
  r.Int("dc", 1, &c.code_bytes);
  r.Int("enc_h1", 1, &c.enc_h1);
  r.Int("enc_h2", 1, &c.enc_h2);
  r.Int("dec_hidden", 1, &c.dec_hidden);
  r.Int("fold", 1, &c.decoder_side);
  r.Int("ctx", 1, &c.context_width);
  r.IntList("tnet", 3, &c.tnet);
  r.IntList("token", 2, &c.token);
  r.Int("latents", 1, &c.latents);
  r.Int("width", 1, &c.width);
  r.Int("self_blocks", 0, &c.self_blocks);
  r.Int("rounds", 1, &c.cross_rounds);
  r.Int("out", 1, &c.out);
  r.Int("ff", 1, &c.ff_expansion);
  r.Int("max_tokens", 1, &c.max_tokens);
  r.PositiveReal("radius_scale", &c.radius_scale);
  r.PositiveReal("z_scale", &c.z_scale);
  if (metadata.count("pos_freqs")) r.Int("pos_freqs", 0, &c.pos_freqs);  // optional: newer key
  if (c.pos_freqs > 16)
    return MakeError("metadata key \"pos_freqs\" = " + std::to_string(c.pos_freqs) + ": expected at most 16");
  if (metadata.count("az_freqs")) r.Int("az_freqs", 0, &c.az_freqs);  // optional: newer keys
  if (metadata.count("yaw_hypotheses")) r.Int("yaw_hypotheses", 1, &c.yaw_hypotheses);
  if (metadata.count("anchor_sectors")) r.Int("anchor_sectors", 0, &c.anchor_sectors);
  if (c.anchor_sectors > 0 && c.latents % c.anchor_sectors != 0)
    return MakeError("metadata key \"anchor_sectors\" = " + std::to_string(c.anchor_sectors) +
                     ": expected a divisor of latents (" + std::to_string(c.latents) + ")");
  if (c.az_freqs > 16)
    return MakeError("metadata key \"az_freqs\" = " + std::to_string(c.az_freqs) + ": expected at most 16");
  if (c.yaw_hypotheses > 360)
    return MakeError("metadata key \"yaw_hypotheses\" = " + std::to_string(c.yaw_hypotheses) +
                     ": expected at most 360");
  if (metadata.count("whiten")) r.Int("whiten", 0, &c.whiten);  // optional: newer key
  if (c.whiten > 1) return MakeError("metadata key \"whiten\" = " + std::to_string(c.whiten) + ": expected 0 or 1");
  if (metadata.count("visible_bin_deg"))
    r.NonNegativeReal("visible_bin_deg", &c.visible_bin_deg);  // optional: newer key
  if (c.visible_bin_deg > 90)
    return MakeError("metadata key \"visible_bin_deg\" = " + std::to_string(c.visible_bin_deg) +
                     ": expected at most 90 degrees");
  if (!r.error().empty()) return MakeError(r.error());
  if (c.encoder == "cell_stats" && c.code_bytes < 7)
    return MakeError("metadata: encoder \"cell_stats\" needs dc >= 7 (centroid, spread, count), got " +
                     std::to_string(c.code_bytes));
  return c;
}

std::vector<std::pair<std::string, std::vector<int64_t>>> ExpectedLearnedTensors(const LearnedConfig& c) {
  std::vector<std::pair<std::string, Shape>> t;
  if (c.encoder == "pointnet") {
    AddLinear("encoder.l1", c.enc_h1, 3, &t);
    AddLinear("encoder.l2", c.enc_h2, c.enc_h1, &t);
    AddLinear("encoder.l3", c.enc_h2, c.enc_h2, &t);
    AddLinear("encoder.l4", c.code_bytes, c.enc_h2, &t);
    AddLinear("decoder.a1", c.dec_hidden, c.code_bytes + 2, &t);
    AddLinear("decoder.a2", c.dec_hidden, c.dec_hidden, &t);
    AddLinear("decoder.a3", 3, c.dec_hidden, &t);
    AddLinear("decoder.b1", c.dec_hidden, c.code_bytes + 3, &t);
    AddLinear("decoder.b2", 3, c.dec_hidden, &t);
  }
  const int64_t din = c.token_input_width(), d = c.width, dtok = c.token[1];
  AddLinear("retriever.c1", c.context_width, 3 + c.code_bytes, &t);
  AddLinear("retriever.t1", c.tnet[0], din, &t);
  AddLinear("retriever.t2", c.tnet[1], c.tnet[0], &t);
  AddLinear("retriever.t3", c.tnet[2], c.tnet[1], &t);
  AddLinear("retriever.t4", din * din, c.tnet[2], &t);
  AddLinear("retriever.m1", c.token[0], din, &t);
  AddLinear("retriever.m2", dtok, c.token[0], &t);
  AddNorm("retriever.m_ln", dtok, &t);
  t.emplace_back("retriever.latents", Shape{c.latents, d});
  if (c.anchor_sectors > 0) {
    t.emplace_back("retriever.anchors", Shape{c.latents, 2});
    t.emplace_back("retriever.anchor_inv2s2", Shape{c.latents});
    t.emplace_back("retriever.mass", Shape{d});
  }
  const int blocks = c.cross_rounds * (1 + c.self_blocks);
  for (int i = 0; i < blocks; ++i) {
    const std::string b = "retriever.blocks." + std::to_string(i) + ".";
    const bool cross = IsCross(c, i);
    AddNorm(b + "ln_x", d, &t);
    if (cross) AddNorm(b + "ln_ctx", dtok, &t);
    AddLinear(b + "attn.q", d, d, &t);
    AddLinear(b + "attn.k", d, cross ? dtok : d, &t);
    AddLinear(b + "attn.v", d, cross ? dtok : d, &t);
    AddLinear(b + "attn.o", d, d, &t);
    AddNorm(b + "ln_ff", d, &t);
    AddLinear(b + "ff1", int64_t{c.ff_expansion} * d, d, &t);
    AddLinear(b + "ff2", d, int64_t{c.ff_expansion} * d, &t);
  }
  AddLinear("retriever.head", c.out, int64_t{c.latents} * d, &t);
  if (c.whiten) AddLinear("retriever.whiten", c.out, c.out, &t);
  return t;
}

Eigen::MatrixXf FoldGrid(int side) {
  // torch.linspace(-0.4, 0.4, side) in float32, as its CPU kernel computes
  // it: start + step * i for the first half, end - step * (side - 1 - i) for
  // the second, each with one rounding (fused multiply-add).
  const int f = std::max(side, 1);
  std::vector<float> s(static_cast<size_t>(f), -0.4f);
  if (f > 1) {
    const float step = (0.4f - -0.4f) / static_cast<float>(f - 1);
    for (int i = 0; i < f; ++i)
      s[static_cast<size_t>(i)] = i < f / 2 ? std::fma(step, static_cast<float>(i), -0.4f)
                                            : std::fma(-step, static_cast<float>(f - 1 - i), 0.4f);
  }
  Eigen::MatrixXf grid(2, f * f);
  for (int gy = 0; gy < f; ++gy)
    for (int gx = 0; gx < f; ++gx) grid.col(gy * f + gx) << s[static_cast<size_t>(gx)], s[static_cast<size_t>(gy)];
  return grid;
}

Result<LearnedModel> LoadLearnedModel(const std::string& path) {
  auto st = ReadSafeTensors(path);
  if (!st.ok()) return MakeError(st.error());
  auto config = ParseLearnedConfig(st->metadata);
  if (!config.ok()) return MakeError(path + ": " + config.error());
  const LearnedConfig& c = *config;

  std::set<std::string> expected;
  for (const auto& [name, shape] : ExpectedLearnedTensors(c)) {
    expected.insert(name);
    const TensorInfo* t = st->Find(name);
    if (!t) return MakeError(path + ": tensor \"" + name + "\" is missing (expected shape " + ShapeString(shape) + ")");
    if (t->dtype != TensorDType::kF32)
      return MakeError(path + ": tensor \"" + name + "\" is " + DTypeName(t->dtype) + ", expected F32");
    if (t->shape != shape)
      return MakeError(path + ": tensor \"" + name + "\" has shape " + ShapeString(t->shape) + ", expected " +
                       ShapeString(shape) + " from the metadata");
  }
  // Anything else means the metadata describes another architecture.
  // decoder.grid is a fixed buffer, rebuilt below, and may be stored.
  for (const auto& [name, info] : st->tensors)
    if (!expected.count(name) && name != "decoder.grid")
      return MakeError(path + ": unexpected tensor \"" + name + "\" " + ShapeString(info.shape) +
                       " (the metadata does not describe this architecture)");

  LearnedModel m;
  m.config = c;
  uint32_t h = 2166136261u;
  for (const char ch : st->payload) h = (h ^ static_cast<uint8_t>(ch)) * 16777619u;
  m.fingerprint = h;
  WeightReader w(*st);
  auto& dec = m.decoder;
  if (c.encoder == "pointnet") {
    m.encoder = {w.Linear("encoder.l1"), w.Linear("encoder.l2"), w.Linear("encoder.l3"), w.Linear("encoder.l4")};
    dec.a1 = w.Linear("decoder.a1");
    dec.a2 = w.Linear("decoder.a2");
    dec.a3 = w.Linear("decoder.a3");
    dec.b1 = w.Linear("decoder.b1");
    dec.b2 = w.Linear("decoder.b2");
  }
  dec.grid = FoldGrid(c.decoder_side);

  auto& r = m.retriever;
  r.c1 = w.Linear("retriever.c1");
  r.t1 = w.Linear("retriever.t1");
  r.t2 = w.Linear("retriever.t2");
  r.t3 = w.Linear("retriever.t3");
  r.t4 = w.Linear("retriever.t4");
  r.m1 = w.Linear("retriever.m1");
  r.m2 = w.Linear("retriever.m2");
  r.m_ln = w.Norm("retriever.m_ln");
  r.latents = w.Matrix("retriever.latents").transpose();
  if (c.anchor_sectors > 0) {
    r.anchors = w.Matrix("retriever.anchors").transpose();
    r.anchor_inv2s2 = w.Vector("retriever.anchor_inv2s2");
    r.mass = w.Vector("retriever.mass");
  }
  const int blocks = c.cross_rounds * (1 + c.self_blocks);
  for (int i = 0; i < blocks; ++i) {
    const std::string b = "retriever.blocks." + std::to_string(i) + ".";
    LearnedModel::Block blk;
    blk.cross = IsCross(c, i);
    blk.ln_x = w.Norm(b + "ln_x");
    if (blk.cross) blk.ln_ctx = w.Norm(b + "ln_ctx");
    blk.q = w.Linear(b + "attn.q");
    blk.k = w.Linear(b + "attn.k");
    blk.v = w.Linear(b + "attn.v");
    blk.o = w.Linear(b + "attn.o");
    blk.ln_ff = w.Norm(b + "ln_ff");
    blk.ff1 = w.Linear(b + "ff1");
    blk.ff2 = w.Linear(b + "ff2");
    r.blocks.push_back(std::move(blk));
  }
  r.head = w.Linear("retriever.head");
  if (c.whiten) r.whiten = w.Linear("retriever.whiten");
  return m;
}

Status CheckLatentModel(const LatentCloud& latent, const LearnedModel& model) {
  char why[192];
  if (latent.model != 0 && latent.model != model.fingerprint) {
    std::snprintf(why, sizeof why, "encoded with other weights (fingerprint %08x; this model's is %08x)", latent.model,
                  model.fingerprint);
    return MakeError(why);
  }
  if (latent.code_bytes != model.config.code_bytes || std::abs(latent.voxel_m - model.config.voxel_m) > 1e-6) {
    std::snprintf(why, sizeof why, "encoded with another model (%d codes per %.3f m cell; this model: %d per %.3f m)",
                  latent.code_bytes, latent.voxel_m, model.config.code_bytes, model.config.voxel_m);
    return MakeError(why);
  }
  return Status::Ok();
}

}  // namespace cairn
