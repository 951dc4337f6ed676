// Learned codec and descriptor: parity with PyTorch on golden tensors written
// by training/cairn_learned/export.py golden(), plus file-format and
// geometric unit tests.
//
// The weights and golden files come from CAIRN_LEARNED_MODEL /
// CAIRN_LEARNED_GOLDEN, else models/cairn-learned{,-golden}.safetensors in the
// source tree. A missing model is a failure, not a skip: the learned path
// ships with its weights.
#include <gtest/gtest.h>

#include <array>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>

#include "learned/learned_model.h"
#include "learned/nn.h"
#include "learned/safetensors.h"
#include "test_util.h"

namespace cairn {
namespace {

std::string EnvOr(const char* var, const std::string& fallback) {
  const char* v = std::getenv(var);
  return v && *v ? std::string(v) : fallback;
}
std::string ModelPath() { return EnvOr("CAIRN_LEARNED_MODEL", CAIRN_SOURCE_DIR "/models/cairn-learned.safetensors"); }
std::string GoldenPath() {
  return EnvOr("CAIRN_LEARNED_GOLDEN", CAIRN_SOURCE_DIR "/models/cairn-learned-golden.safetensors");
}

const Result<LearnedModel>& Model() {
  static const Result<LearnedModel> m = LoadLearnedModel(ModelPath());
  return m;
}

#define REQUIRE_MODEL(name)                                                                            \
  ASSERT_TRUE(Model().ok()) << "learned model unavailable: " << Model().error()                        \
                            << "\n(set CAIRN_LEARNED_MODEL, or place the trained weights at models/)"; \
  const LearnedModel& name = *Model()

// ---- safetensors writing, for test inputs ----

struct Tensor {
  std::string name, dtype;
  std::vector<int64_t> shape;
  std::string bytes;
};

std::string HeaderLength(uint64_t n) {
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[static_cast<size_t>(i)] = static_cast<char>((n >> (8 * i)) & 0xFF);
  return s;
}

std::string Serialize(const std::vector<Tensor>& tensors, const std::map<std::string, std::string>& metadata) {
  std::string h = "{", data;
  for (const Tensor& t : tensors) {
    std::string shape;
    for (size_t i = 0; i < t.shape.size(); ++i) shape += (i ? "," : "") + std::to_string(t.shape[i]);
    h += "\"" + t.name + "\":{\"dtype\":\"" + t.dtype + "\",\"shape\":[" + shape + "],\"data_offsets\":[" +
         std::to_string(data.size()) + "," + std::to_string(data.size() + t.bytes.size()) + "]},";
    data += t.bytes;
  }
  h += "\"__metadata__\":{";
  bool first = true;
  for (const auto& [k, v] : metadata) h += (first ? "\"" : ",\"") + k + "\":\"" + v + "\"", first = false;
  h += "}}";
  while (h.size() % 8) h += ' ';
  return HeaderLength(h.size()) + h + data;
}

std::string FloatBytes(const std::vector<float>& v) {
  std::string s(v.size() * 4, '\0');
  std::memcpy(s.data(), v.data(), s.size());  // the test hosts are little-endian
  return s;
}

void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::map<std::string, std::string> Metadata(const LearnedConfig& c) {
  return {{"format", "cairn-learned-1"},
          {"voxel_m", "1.0"},
          {"dc", std::to_string(c.code_bytes)},
          {"enc_h1", std::to_string(c.enc_h1)},
          {"enc_h2", std::to_string(c.enc_h2)},
          {"dec_hidden", std::to_string(c.dec_hidden)},
          {"fold", std::to_string(c.decoder_side)},
          {"ctx", std::to_string(c.context_width)},
          {"tnet", "64,128,64"},
          {"token", "64,128"},
          {"latents", std::to_string(c.latents)},
          {"width", std::to_string(c.width)},
          {"self_blocks", std::to_string(c.self_blocks)},
          {"rounds", std::to_string(c.cross_rounds)},
          {"out", std::to_string(c.out)},
          {"ff", std::to_string(c.ff_expansion)},
          {"max_tokens", std::to_string(c.max_tokens)},
          {"radius_scale", "40.0"},
          {"z_scale", "5.0"}};
}

// A complete random model file for the default config.
std::vector<Tensor> RandomModelTensors(const LearnedConfig& c) {
  std::mt19937 rng(1);
  std::normal_distribution<float> nd(0.f, 0.1f);
  std::vector<Tensor> out;
  for (const auto& [name, shape] : ExpectedLearnedTensors(c)) {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    for (float& x : v) x = nd(rng);
    out.push_back({name, "F32", shape, FloatBytes(v)});
  }
  return out;
}

float MaxAbsDiff(const float* a, const float* b, size_t n) {
  float m = 0;
  for (size_t i = 0; i < n; ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// ---- safetensors reader ----

const std::string kSmallHeader =
    R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"U8","shape":[1,3],"data_offsets":[8,11]},)"
    R"("__metadata__":{"k":"v\"\u00e9"}})";

std::string SmallFile() { return HeaderLength(kSmallHeader.size()) + kSmallHeader + FloatBytes({1.5f, -2.f}) + "xyz"; }

TEST(SafeTensors, ReadsTensorsAndMetadata) {
  test::TempDir dir;
  WriteFile(dir.file("ok.safetensors"), SmallFile());
  auto st = ReadSafeTensors(dir.file("ok.safetensors"));
  ASSERT_TRUE(st.ok()) << st.error();
  EXPECT_EQ(st->metadata.at("k"), "v\"\xc3\xa9");
  const auto a = st->Floats("a");
  ASSERT_TRUE(a.ok()) << a.error();
  EXPECT_EQ(*a, (std::vector<float>{1.5f, -2.f}));
  const auto b = st->Bytes("b");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(std::string(b->begin(), b->end()), "xyz");
  EXPECT_EQ(st->Find("b")->shape, (std::vector<int64_t>{1, 3}));
  EXPECT_FALSE(st->Ints("a").ok());  // wrong dtype
  EXPECT_FALSE(st->Floats("nope").ok());
}

TEST(SafeTensors, RejectsEveryTruncation) {
  test::TempDir dir;
  const std::string full = SmallFile();
  for (size_t n = 0; n < full.size(); ++n) {
    WriteFile(dir.file("cut.safetensors"), full.substr(0, n));
    const auto st = ReadSafeTensors(dir.file("cut.safetensors"));
    EXPECT_FALSE(st.ok()) << "prefix of " << n << " bytes parsed";
  }
  EXPECT_FALSE(ReadSafeTensors(dir.file("missing.safetensors")).ok());
}

TEST(SafeTensors, RejectsBadHeaders) {
  const std::string payload(16, '\0');
  const auto parse = [&](const std::string& header) {
    return ParseSafeTensors(HeaderLength(header.size()) + header + payload);
  };
  struct Case {
    std::string header, error_part;
  };
  const std::vector<Case> cases = {
      {"{", "expected a string key"},
      {"{\"a\":", "unexpected end"},
      {"[]", "not an object"},
      {"{\"a\":1}", "not an object"},
      {R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16]}})", "F64"},
      {R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", "needs 12"},
      {R"({"a":{"dtype":"F32","shape":[8],"data_offsets":[0,32]}})", "outside"},
      {R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", "non-negative"},
      {R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,0]}})", "outside"},
      {R"({"a":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", "integers"},
      {R"({"a":{"dtype":"F32","shape":[1]}})", "data_offsets"},
      {R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
       R"("a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})",
       "duplicate"},
      {R"({"__metadata__":{"k":3}})", "not a string"},
      {R"({"__metadata__":{"k":"unterminated}})", "unterminated"},
      {R"({} x)", "trailing"},
      {R"({"a":{"dtype":"F32","shape":[99999999999,99999999999],"data_offsets":[0,4]}})", "large"},
  };
  for (const Case& c : cases) {
    const auto st = parse(c.header);
    ASSERT_FALSE(st.ok()) << c.header;
    EXPECT_NE(st.error().find(c.error_part), std::string::npos) << c.header << " -> " << st.error();
  }
  // A header length past the end of the file.
  const auto st = ParseSafeTensors(HeaderLength(1000) + "{}");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().find("exceeds"), std::string::npos) << st.error();
}

// ---- model loading ----

TEST(LearnedModel, LoadsAConsistentFileAndNamesTheBadTensor) {
  test::TempDir dir;
  const LearnedConfig c;
  std::vector<Tensor> tensors = RandomModelTensors(c);
  WriteFile(dir.file("ok.safetensors"), Serialize(tensors, Metadata(c)));
  const auto ok = LoadLearnedModel(dir.file("ok.safetensors"));
  ASSERT_TRUE(ok.ok()) << ok.error();
  EXPECT_EQ(ok->retriever.blocks.size(), 6u);
  EXPECT_TRUE(ok->retriever.blocks[3].cross);
  EXPECT_EQ(ok->decoder.grid.cols(), 64);
  EXPECT_FLOAT_EQ(ok->decoder.grid(0, 1) - ok->decoder.grid(0, 0), 0.8f / 7);  // x fastest
  EXPECT_FLOAT_EQ(ok->decoder.grid(1, 8), ok->decoder.grid(1, 0) + 0.8f / 7);

  // A self block's key projection shaped like a cross block's.
  for (Tensor& t : tensors)
    if (t.name == "retriever.blocks.1.attn.k.weight") {
      t.shape = {64, 128};
      t.bytes = FloatBytes(std::vector<float>(64 * 128));
    }
  WriteFile(dir.file("bad.safetensors"), Serialize(tensors, Metadata(c)));
  const auto bad = LoadLearnedModel(dir.file("bad.safetensors"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("retriever.blocks.1.attn.k.weight"), std::string::npos) << bad.error();
  EXPECT_NE(bad.error().find("[64, 64]"), std::string::npos) << bad.error();
}

TEST(LearnedModel, RejectsBadMetadata) {
  test::TempDir dir;
  const LearnedConfig c;
  const std::vector<Tensor> tensors = RandomModelTensors(c);
  const auto load_with = [&](const std::string& key, const char* value) {
    auto meta = Metadata(c);
    if (value)
      meta[key] = value;
    else
      meta.erase(key);
    WriteFile(dir.file("m.safetensors"), Serialize(tensors, meta));
    return LoadLearnedModel(dir.file("m.safetensors"));
  };
  for (const auto& [key, value] : std::vector<std::pair<std::string, const char*>>{{"width", nullptr},
                                                                                   {"width", "64.5"},
                                                                                   {"format", "cairn-learned-2"},
                                                                                   {"tnet", "64,128"},
                                                                                   {"voxel_m", "-1"},
                                                                                   {"dc", "x"},
                                                                                   {"self_blocks", "-1"},
                                                                                   {"az_freqs", "17"},
                                                                                   {"yaw_hypotheses", "0"},
                                                                                   {"yaw_hypotheses", "361"},
                                                                                   {"whiten", "2"},
                                                                                   {"whiten", "-1"}}) {
    const auto m = load_with(key, value);
    ASSERT_FALSE(m.ok()) << key;
    EXPECT_NE(m.error().find("\"" + key + "\""), std::string::npos) << m.error();
  }
  // Metadata for another architecture: the first tensor whose shape differs is named.
  const auto m = load_with("ctx", "16");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().find("retriever.c1.weight"), std::string::npos) << m.error();
  // Whitening announced, its tensors absent.
  const auto w = load_with("whiten", "1");
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().find("retriever.whiten."), std::string::npos) << w.error();
}

// ---- parity with PyTorch ----

TEST(LearnedParity, MatchesPyTorchGolden) {
  REQUIRE_MODEL(model);
  const auto golden = ReadSafeTensors(GoldenPath());
  ASSERT_TRUE(golden.ok()) << "golden file unavailable: " << golden.error() << " (set CAIRN_LEARNED_GOLDEN)";
  const LearnedConfig& c = model.config;
  for (const char* key : {"voxel_m", "max_tokens"}) {
    const auto it = golden->metadata.find(key);
    if (it != golden->metadata.end()) {
      const double want = key[0] == 'v' ? c.voxel_m : c.max_tokens;
      EXPECT_DOUBLE_EQ(std::stod(it->second), want) << key << ": golden and model disagree";
    }
  }
  const auto get_f = [&](const char* n) { return golden->Floats(n).value(); };
  // The cell-statistics ablation has no decoder, and its golden no decoder.points.
  const bool has_decoder = c.encoder == "pointnet";
  const std::vector<float> in = get_f("input.points"), g_feat = get_f("encoder.features"),
                           g_dec = has_decoder ? get_f("decoder.points") : std::vector<float>{},
                           g_tok = get_f("retriever.tokens"), g_desc = get_f("retriever.descriptor");
  const std::vector<int32_t> g_keys = golden->Ints("encoder.keys").value();
  const std::vector<uint8_t> g_codes = golden->Bytes("encoder.codes").value();
  const size_t n = g_keys.size() / 3;

  std::vector<Eigen::Vector3f> points(in.size() / 3);
  for (size_t i = 0; i < points.size(); ++i) points[i] = Eigen::Vector3f(in[3 * i], in[3 * i + 1], in[3 * i + 2]);

  // Encoder.
  const EncodedCloud enc = EncodeCloud(model, points);
  ASSERT_EQ(enc.latent.size(), n);
  for (size_t i = 0; i < n; ++i)
    ASSERT_EQ(enc.latent.keys[i], Eigen::Vector3i(g_keys[3 * i], g_keys[3 * i + 1], g_keys[3 * i + 2])) << "cell " << i;
  ASSERT_EQ(enc.features.rows(), static_cast<Eigen::Index>(n));
  ASSERT_EQ(enc.features.cols(), c.code_bytes);
  const RowMatrixXf feat = enc.features;
  const float feat_diff = MaxAbsDiff(feat.data(), g_feat.data(), g_feat.size());
  EXPECT_LE(feat_diff, 1e-4f);
  int code_mismatch = 0, code_ties = 0;
  for (size_t i = 0; i < g_codes.size(); ++i) {
    if (enc.latent.codes[i] == g_codes[i]) continue;
    // Only a feature within float noise of a rounding boundary may round the other way.
    if (std::abs(g_feat[i] * 127.5f + 127.5f - (std::min(enc.latent.codes[i], g_codes[i]) + 0.5f)) < 1e-3f)
      ++code_ties;
    else
      ++code_mismatch;
  }
  EXPECT_EQ(code_mismatch, 0);

  // Decoder, from the golden codes.
  LatentCloud latent;
  latent.voxel_m = static_cast<float>(c.voxel_m);
  latent.code_bytes = c.code_bytes;
  latent.codes = g_codes;
  for (size_t i = 0; i < n; ++i) latent.keys.emplace_back(g_keys[3 * i], g_keys[3 * i + 1], g_keys[3 * i + 2]);
  const std::vector<Eigen::Vector3f> dec = DecodeLatent(model, latent);
  ASSERT_EQ(dec.size() * 3, g_dec.size());
  const float dec_diff = dec.empty() ? 0.f : MaxAbsDiff(dec.data()->data(), g_dec.data(), g_dec.size());
  EXPECT_LE(dec_diff, 1e-4f);
  // A denser decoding grid samples the same folding map: side 2 fold - 1
  // contains the trained lattice at its even nodes, where it gives the
  // trained points.
  {
    const int f = c.decoder_side, side = 2 * c.decoder_side - 1;
    const std::vector<Eigen::Vector3f> dense = DecodeLatent(model, latent, DecodeConfig{side});
    ASSERT_EQ(dense.size(), n * static_cast<size_t>(side * side));
    float worst = 0.f;
    for (size_t cell = 0; cell < n; ++cell)
      for (int gy = 0; gy < f; ++gy)
        for (int gx = 0; gx < f; ++gx) {
          const Eigen::Vector3f& a = dec[cell * f * f + static_cast<size_t>(gy * f + gx)];
          const Eigen::Vector3f& b = dense[cell * side * side + static_cast<size_t>(2 * gy * side + 2 * gx)];
          worst = std::max(worst, (a - b).cwiseAbs().maxCoeff());
        }
    EXPECT_LE(worst, 1e-5f);
    EXPECT_EQ(DecodeLatent(model, latent, DecodeConfig{f}), dec);
  }

  // Retriever: token inputs, then the descriptor from our tokens and from the golden ones.
  const RowMatrixXf tok = RetrieverTokens(model, latent);
  ASSERT_EQ(static_cast<size_t>(tok.size()), g_tok.size());
  ASSERT_EQ(tok.cols(), c.token_input_width());
  const float tok_diff = MaxAbsDiff(tok.data(), g_tok.data(), g_tok.size());
  EXPECT_LE(tok_diff, 1e-4f);
  const Eigen::VectorXf desc = RetrieverDescriptor(model, latent);
  ASSERT_EQ(static_cast<size_t>(desc.size()), g_desc.size());
  const float desc_diff = MaxAbsDiff(desc.data(), g_desc.data(), g_desc.size());
  EXPECT_LE(desc_diff, 1e-4f);
  const RowMatrixXf g_tok_m = Eigen::Map<const RowMatrixXf>(g_tok.data(), tok.rows(), tok.cols());
  const Eigen::VectorXf desc_g = RetrieverDescriptorFromTokens(model, g_tok_m, RetrieverTokenPositions(model, latent));
  const float desc_g_diff = MaxAbsDiff(desc_g.data(), g_desc.data(), g_desc.size());
  EXPECT_LE(desc_g_diff, 1e-4f);
  // A model with a rotation search: the query descriptor at the second yaw.
  if (golden->tensors.count("retriever.descriptor_yaw1")) {
    const std::vector<float> g_yaw1 = get_f("retriever.descriptor_yaw1");
    const std::vector<Eigen::VectorXf> q = RetrieverQueryDescriptors(model, latent);
    ASSERT_GE(q.size(), 2u);
    ASSERT_EQ(static_cast<size_t>(q[1].size()), g_yaw1.size());
    const float yaw_diff = MaxAbsDiff(q[1].data(), g_yaw1.data(), g_yaw1.size());
    EXPECT_LE(yaw_diff, 1e-4f);
    std::printf("parity: descriptor at yaw hypothesis 1 %.3g\n", yaw_diff);
  }

  std::printf(
      "parity: %zu points, %zu cells, %lld tokens\n  features %.3g, codes %d ties, decoder %.3g, tokens %.3g, "
      "descriptor %.3g (from golden tokens %.3g)\n",
      points.size(), n, static_cast<long long>(tok.rows()), feat_diff, code_ties, dec_diff, tok_diff, desc_diff,
      desc_g_diff);
  RecordProperty("features_max_abs", std::to_string(feat_diff));
  RecordProperty("decoder_max_abs", std::to_string(dec_diff));
  RecordProperty("tokens_max_abs", std::to_string(tok_diff));
  RecordProperty("descriptor_max_abs", std::to_string(desc_diff));
}

// ---- geometry ----

// 200 x 200 points at 0.1 m on z = 0.3, offset half a step so no point sits
// on a cell boundary (and a 90 degree yaw maps cells onto cells).
std::vector<Eigen::Vector3f> Plane() {
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j) p.emplace_back(-9.95f + 0.1f * i, -9.95f + 0.1f * j, 0.3f);
  return p;
}

TEST(LearnedGeometry, PlaneRoundTripStaysNearTheInput) {
  REQUIRE_MODEL(model);
  const float v = static_cast<float>(model.config.voxel_m);
  const EncodedCloud enc = EncodeCloud(model, Plane());
  ASSERT_GT(enc.latent.size(), 0u);
  const std::vector<Eigen::Vector3f> dec = DecodeLatent(model, enc.latent);
  ASSERT_EQ(dec.size(), enc.latent.size() * static_cast<size_t>(model.config.decoder_side * model.config.decoder_side));
  float worst = 0;
  for (const Eigen::Vector3f& p : dec) {
    // Nearest input point of the regular grid, in closed form.
    const auto nearest = [](float x) { return -9.95f + 0.1f * std::clamp(std::round((x + 9.95f) / 0.1f), 0.f, 199.f); };
    const Eigen::Vector3f q(nearest(p.x()), nearest(p.y()), 0.3f);
    worst = std::max(worst, (p - q).norm());
  }
  // Decoded offsets are bounded by the decoder's output range, which for any
  // weights near init keeps points within a cell of the surface they encode.
  EXPECT_LT(worst, v) << "a decoded point is " << worst << " m from every input point";
  std::printf("plane: %zu cells, farthest decoded point %.3f m from the input\n", enc.latent.size(), worst);
}

// The plane with a wall on one side (x = 5.05, 0 < y < 8, 0 < z < 3), so a
// 90 degree yaw gives another cloud; still on the half-step grid.
std::vector<Eigen::Vector3f> PlaneAndWall() {
  std::vector<Eigen::Vector3f> p = Plane();
  for (int i = 0; i < 80; ++i)
    for (int k = 0; k < 30; ++k) p.emplace_back(5.05f, 0.05f + 0.1f * i, 0.05f + 0.1f * k);
  return p;
}

TEST(LearnedModel, WhiteningMapsTheUnitDescriptorAndNormalizesAgain) {
  // The same random networks without and with a whitening x -> W x + b (W a
  // permutation, b one offset): the whitened descriptor is normalize(W d + b).
  test::TempDir dir;
  LearnedConfig c;
  const std::vector<Tensor> plain = RandomModelTensors(c);
  WriteFile(dir.file("plain.safetensors"), Serialize(plain, Metadata(c)));
  const int n = c.out;
  std::vector<float> w(static_cast<size_t>(n) * n, 0.f), b(static_cast<size_t>(n), 0.f);
  for (int i = 0; i < n; ++i) w[static_cast<size_t>(i) * n + (i * 7 + 3) % n] = 1.f;  // row i picks (7i + 3) mod n
  b[5] = 0.25f;
  std::vector<Tensor> whitened = plain;
  whitened.push_back({"retriever.whiten.weight", "F32", {n, n}, FloatBytes(w)});
  whitened.push_back({"retriever.whiten.bias", "F32", {n}, FloatBytes(b)});
  auto meta = Metadata(c);
  meta["whiten"] = "1";
  WriteFile(dir.file("whitened.safetensors"), Serialize(whitened, meta));
  const auto mp = LoadLearnedModel(dir.file("plain.safetensors"));
  const auto mw = LoadLearnedModel(dir.file("whitened.safetensors"));
  ASSERT_TRUE(mp.ok()) << mp.error();
  ASSERT_TRUE(mw.ok()) << mw.error();
  EXPECT_NE(mp->fingerprint, mw->fingerprint) << "maps described without the whitening must not mix with it";
  const std::vector<Eigen::Vector3f> cloud = PlaneAndWall();
  const Eigen::VectorXf d = RetrieverDescriptor(*mp, EncodeCloud(*mp, cloud).latent);
  const Eigen::VectorXf dw = RetrieverDescriptor(*mw, EncodeCloud(*mw, cloud).latent);
  Eigen::VectorXf expected(n);
  for (int i = 0; i < n; ++i) expected[i] = d[(i * 7 + 3) % n] + b[static_cast<size_t>(i)];
  expected.normalize();
  ASSERT_EQ(dw.size(), n);
  EXPECT_LT((dw - expected).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_NEAR(dw.norm(), 1.f, 1e-6f);
}

TEST(LearnedGeometry, YawedCloudKeepsCellsAndGivesAUnitDescriptor) {
  REQUIRE_MODEL(model);
  const std::vector<Eigen::Vector3f> cloud = PlaneAndWall();
  std::vector<Eigen::Vector3f> yawed;
  for (const auto& p : cloud) yawed.emplace_back(-p.y(), p.x(), p.z());  // +90 degrees about z, exact
  const EncodedCloud a = EncodeCloud(model, cloud), b = EncodeCloud(model, yawed);
  EXPECT_EQ(a.latent.size(), b.latent.size());
  const Eigen::VectorXf da = RetrieverDescriptor(model, a.latent), db = RetrieverDescriptor(model, b.latent);
  ASSERT_EQ(da.size(), model.config.out);
  EXPECT_TRUE(da.allFinite() && db.allFinite());
  EXPECT_NEAR(da.norm(), 1.f, 1e-5f);
  EXPECT_NEAR(db.norm(), 1.f, 1e-5f);
  // A 90 degree yaw maps the cells onto each other and leaves radial-frame
  // inputs (offsets, r, z, context) unchanged; with every cell a token (under
  // max_tokens) the tokens are only permuted. (The visible shell turns with
  // the cloud too, up to cells on bin edges, which this grid avoids.)
  const std::vector<Eigen::VectorXf> qa = RetrieverQueryDescriptors(model, a.latent);
  const size_t tokens = static_cast<size_t>(RetrieverTokens(model, a.latent).rows());
  const size_t cells = model.config.visible_bin_deg > 0
                           ? VisibleCells(a.latent, model.config.voxel_m, model.config.visible_bin_deg).size()
                           : a.latent.size();
  if (tokens < cells)  // a small model (the training smoke test's): the stride keeps other cells
    GTEST_SKIP() << "yaw 90: " << tokens << " of " << cells
                 << " cells are tokens; the exact equivariance check needs every cell a token";
  if (!model.config.yaw_search()) {
    // Yaw-invariant tokens: the descriptors agree for any weights.
    ASSERT_EQ(qa.size(), 1u);
    EXPECT_LT((da - db).cwiseAbs().maxCoeff(), 1e-4f);
    std::printf("yaw 90: cosine %.3f\n", da.dot(db));
    RecordProperty("yaw90_cosine", std::to_string(da.dot(db)));
    return;
  }
  // Azimuth-aware tokens: the yawed cloud is another descriptor, and the
  // query's rotation search finds it at the +90 degree hypothesis, exactly.
  const int k = model.config.yaw_hypotheses;
  ASSERT_EQ(qa.size(), static_cast<size_t>(k));
  // 1e-5: the hypotheses run as one batch, whose products sum in another
  // order than one descriptor's (float rounding, nothing more).
  EXPECT_LT((qa[0] - da).cwiseAbs().maxCoeff(), 1e-5f) << "hypothesis 0 is the cloud as it lies";
  ASSERT_EQ(k % 4, 0) << "this check needs a hypothesis at +90 degrees";
  EXPECT_NEAR(YawHypothesis(model.config, k / 4), M_PI / 2, 1e-12);
  const float at90 = (qa[static_cast<size_t>(k / 4)] - db).cwiseAbs().maxCoeff();
  EXPECT_LT(at90, 1e-4f);
  EXPECT_GT((da - db).norm(), 10 * at90) << "the descriptor ignores the layout";
  std::printf("yaw 90: cosine %.3f as it lies, max abs %.3g at the +90 degree hypothesis\n", da.dot(db), at90);
  RecordProperty("yaw90_cosine", std::to_string(da.dot(db)));
  // A coarser search (the server's 16 yaws) describes the shared yaws as the
  // model's own grid does, and finds the turned cloud at +90 degrees too.
  const std::vector<Eigen::VectorXf> q16 = RetrieverQueryDescriptors(model, a.latent, {16, 0});
  ASSERT_EQ(q16.size(), 16u);
  for (int j = 0; j < 16; ++j) {
    const double yaw = 2 * M_PI * j / 16;
    const double at = yaw * k / (2 * M_PI);
    if (std::abs(at - std::round(at)) > 1e-9) continue;  // not on the model's grid
    EXPECT_LT((q16[static_cast<size_t>(j)] - qa[static_cast<size_t>(std::lround(at)) % k]).cwiseAbs().maxCoeff(), 1e-5f)
        << "yaw " << yaw;
  }
  EXPECT_LT((q16[4] - db).cwiseAbs().maxCoeff(), 1e-4f);
  // Fewer tokens: another, still unit, descriptor.
  const std::vector<Eigen::VectorXf> few = RetrieverQueryDescriptors(model, a.latent, {0, static_cast<int>(tokens / 2)});
  ASSERT_EQ(few.size(), static_cast<size_t>(k));
  EXPECT_NEAR(few[0].norm(), 1.f, 1e-5f);
  EXPECT_GT((few[0] - qa[0]).norm(), 1e-3f);
}

TEST(LearnedGeometry, VisibleShellKeepsTheNearestCellPerDirection) {
  // Cells on one ray from the origin share a bin: only the nearest is seen.
  LatentCloud l;
  l.code_bytes = 1;
  l.keys = {{-5, 3, 0}, {2, 2, 2}, {5, 5, 5}, {9, 9, 9}, {12, -30, 4}};  // sorted
  l.codes.assign(l.keys.size(), 128);
  EXPECT_EQ(VisibleCells(l, 1.0, 2.0), (std::vector<size_t>{0, 1, 4}));
  EXPECT_EQ(VisibleCells(l, 0.5, 2.0), (std::vector<size_t>{0, 1, 4}));  // scale-free
  EXPECT_TRUE(VisibleCells(l, 1.0, 0.0).empty());                        // off
  // Order-free: reversed keys give the same cells.
  LatentCloud rev = l;
  std::reverse(rev.keys.begin(), rev.keys.end());
  const std::vector<size_t> v = VisibleCells(rev, 1.0, 2.0);
  std::vector<Eigen::Vector3i> seen;
  for (size_t i : v) seen.push_back(rev.keys[i]);
  EXPECT_EQ(seen, (std::vector<Eigen::Vector3i>{{12, -30, 4}, {2, 2, 2}, {-5, 3, 0}}));

  // A shelled model's tokens are exactly the shell's cells.
  REQUIRE_MODEL(model);
  if (model.config.visible_bin_deg > 0) {
    const LatentCloud lat = EncodeCloud(model, Plane()).latent;
    const size_t shell = VisibleCells(lat, model.config.voxel_m, model.config.visible_bin_deg).size();
    EXPECT_LT(shell, lat.size());
    EXPECT_EQ(static_cast<size_t>(RetrieverTokens(model, lat).rows()),
              std::min(shell, static_cast<size_t>(model.config.max_tokens)));
  }
}

TEST(LearnedGeometry, EmptyAndUnsortedInputs) {
  REQUIRE_MODEL(model);
  const EncodedCloud e = EncodeCloud(model, {Eigen::Vector3f(NAN, 0, 0)});
  EXPECT_EQ(e.latent.size(), 0u);
  EXPECT_TRUE(DecodeLatent(model, e.latent).empty());
  EXPECT_EQ(RetrieverDescriptor(model, e.latent).norm(), 0.f);

  // Keys out of order give the same tokens, permuted: neighbour lookup sorts.
  // At most max_tokens cells, so no stride subsampling picks other cells.
  LatentCloud sorted = EncodeCloud(model, Plane()).latent;
  const size_t n = std::min(sorted.size(), static_cast<size_t>(model.config.max_tokens));
  const size_t dc = static_cast<size_t>(sorted.code_bytes);
  sorted.keys.resize(n);
  sorted.codes.resize(n * dc);
  LatentCloud rev = sorted;
  for (size_t i = 0; i < n; ++i) {
    rev.keys[i] = sorted.keys[n - 1 - i];
    std::copy_n(sorted.codes.begin() + static_cast<std::ptrdiff_t>((n - 1 - i) * dc), dc,
                rev.codes.begin() + static_cast<std::ptrdiff_t>(i * dc));
  }
  const RowMatrixXf t0 = RetrieverTokens(model, sorted), t1 = RetrieverTokens(model, rev);
  ASSERT_EQ(t0.rows(), t1.rows());
  EXPECT_LE((t0.colwise().reverse() - t1).cwiseAbs().maxCoeff(), 1e-6f);
}


// The AVX2 product against Eigen's on the shapes the Retriever uses (tokens
// x 64 by 64 x yaws*latents, and back) and on odd ones that exercise every
// block edge.
TEST(Gemm, Avx2KernelMatchesEigen) {
  if (!nn::GemmAvx2Available()) GTEST_SKIP() << "this CPU has no AVX2 + FMA: the Eigen product runs instead";
  std::srand(5);
  for (const auto& [m, n, k] : std::vector<std::array<int, 3>>{
           {801, 960, 64}, {64, 40, 801}, {16, 6, 1}, {17, 7, 3}, {1, 1, 1}, {5, 13, 100},
           {40, 40, 64}, {24, 11, 9}, {256, 16, 2560}, {33, 5, 4096}}) {  // 8-row tiles, 1-5 columns, panels
    const Eigen::MatrixXf x = Eigen::MatrixXf::Random(m, k), b = Eigen::MatrixXf::Random(k, n);
    const Eigen::MatrixXf want = x * b;
    Eigen::MatrixXf got = Eigen::MatrixXf::Constant(m, n, 1e9f);
    nn::GemmAvx2(m, n, k, x.data(), m, b.data(), k, got.data(), m);
    EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-5f * std::max(1, k)) << m << " x " << n << " x " << k;
    const Eigen::VectorXf bias = Eigen::VectorXf::Random(m);
    Eigen::MatrixXf relu(m, n);
    nn::GemmAvx2(m, n, k, x.data(), m, b.data(), k, relu.data(), m, nn::Epilogue{bias.data(), true});
    EXPECT_EQ(relu, ((got.colwise() + bias).array().max(0.f)).matrix()) << "epilogue: one rounding, as after";
    Eigen::MatrixXf via;
    nn::Product(x, b, &via);
    EXPECT_EQ(via, got) << "nn::Product takes the kernel on this CPU";
  }
}


// The AVX2 exponentials against libm's: softmax columns of every length
// class (multiples of 8 and tails), with spreads that underflow, and the
// anchored bias with its exp sum.
TEST(Gemm, Avx2SoftmaxAndAnchorBiasMatchLibm) {
  if (!nn::GemmAvx2Available()) GTEST_SKIP() << "this CPU has no AVX2 + FMA: Eigen's exp runs instead";
  std::srand(6);
  for (int rows : {1, 7, 8, 9, 801, 1024}) {
    Eigen::MatrixXf s = Eigen::MatrixXf::Random(rows, 5) * 40.f;  // exp(-80) and below: underflow
    s(0, 1) = -1e30f;
    Eigen::MatrixXf want = s;
    for (Eigen::Index j = 0; j < want.cols(); ++j) {
      double mx = -1e300, sum = 0;
      for (Eigen::Index i = 0; i < rows; ++i) mx = std::max(mx, double{want(i, j)});
      for (Eigen::Index i = 0; i < rows; ++i) sum += std::exp(double{want(i, j)} - mx);
      for (Eigen::Index i = 0; i < rows; ++i) want(i, j) = static_cast<float>(std::exp(double{want(i, j)} - mx) / sum);
    }
    // The same logits as a sum of three terms, added inside the softmax.
    const Eigen::VectorXf col_add = Eigen::VectorXf::Random(5) * 3.f;
    const Eigen::MatrixXf add = Eigen::MatrixXf::Random(rows, 5) * 3.f;
    Eigen::MatrixXf parts = s;
    parts.rowwise() -= col_add.transpose();
    parts -= add;
    Eigen::MatrixXf summed = parts;
    summed.rowwise() += col_add.transpose();
    summed += add;
    nn::SoftmaxColsAvx2(summed.data(), rows, 5);
    nn::SoftmaxColsAvx2(parts.data(), rows, 5, col_add.data(), add.data());
    EXPECT_EQ(parts, summed) << rows << " rows: the fused terms, in the same order";
    nn::SoftmaxColsAvx2(s.data(), rows, 5);
    EXPECT_LT((s - want).cwiseAbs().maxCoeff(), 2e-6f) << rows << " rows";
    for (Eigen::Index j = 0; j < s.cols(); ++j) EXPECT_NEAR(s.col(j).sum(), 1.f, 1e-5f) << rows << " rows";
  }
  for (int n : {1, 8, 13, 1024}) {
    const Eigen::VectorXf px = Eigen::VectorXf::Random(n) * 30.f, py = Eigen::VectorXf::Random(n) * 30.f;
    Eigen::VectorXf got(n);
    const float mass = nn::AnchorBiasAvx2(px.data(), py.data(), n, 3.f, -4.f, 0.02f, got.data());
    double want_mass = 0;
    for (int t = 0; t < n; ++t) {
      const double b = -((px(t) - 3.0) * (px(t) - 3.0) + (py(t) + 4.0) * (py(t) + 4.0)) * double{0.02f};
      EXPECT_NEAR(got(t), b, 1e-5 * std::max(1.0, std::abs(b))) << t;
      want_mass += std::exp(b);
    }
    EXPECT_NEAR(mass, want_mass, 1e-5 * std::max(1.0, want_mass)) << n << " tokens";
  }
}

// GELU on AVX2 against x Phi(x) in double, over the range the Retriever's
// feed-forward layers produce and beyond (and every tail length).
TEST(Gemm, Avx2GeluMatchesTheExactForm) {
  if (!nn::GemmAvx2Available()) GTEST_SKIP() << "this CPU has no AVX2 + FMA: libm's erf runs instead";
  std::vector<float> x;
  for (float v = -12.f; v <= 12.f; v += 1.f / 1024) x.push_back(v);
  for (float v : {0.f, -0.f, 1e-30f, -1e-30f, 40.f, -40.f, 3e38f, -3e38f}) x.push_back(v);
  for (long n : {1L, 7L, 8L, 9L, static_cast<long>(x.size())}) {
    std::vector<float> y(x.begin(), x.begin() + n);
    nn::GeluAvx2(y.data(), n);
    for (long i = 0; i < n; ++i) {
      const double v = x[static_cast<size_t>(i)];
      const double want = 0.5 * v * (1.0 + std::erf(v / std::sqrt(2.0)));
      ASSERT_NEAR(y[static_cast<size_t>(i)], want, 2e-7 * std::max(1.0, std::abs(v))) << "x = " << v;
    }
  }
}

}  // namespace
}  // namespace cairn
