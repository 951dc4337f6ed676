// Latent codec: keys and codes round-trip bit-exact through the Draco blob;
// corrupt, truncated and foreign blobs are refused. The real round trip
// encodes a KITTI scan with the learned model (CAIRN_LEARNED_MODEL, else
// models/cairn-learned.safetensors; a missing model is a failure, as in
// test_learned).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <set>

#include "codec/latent_codec.h"
#include "geometry/ground.h"
#include "io/kitti.h"
#include "test_util.h"

namespace cairn {
namespace {

// n distinct cells in a +-60 cell box (negative keys included), sorted, with
// random codes.
LatentCloud RandomLatent(size_t n, int dc, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> k(-60, 60), c(0, 255);
  auto less = [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  };
  std::set<Eigen::Vector3i, decltype(less)> cells(less);
  while (cells.size() < n) cells.insert({k(rng), k(rng), k(rng) / 4});
  LatentCloud l;
  l.voxel_m = 0.75f;
  l.code_bytes = dc;
  l.keys.assign(cells.begin(), cells.end());
  for (size_t i = 0; i < n * static_cast<size_t>(dc); ++i) l.codes.push_back(static_cast<uint8_t>(c(rng)));
  return l;
}

void ExpectSame(const LatentCloud& a, const LatentCloud& b) {
  EXPECT_EQ(a.voxel_m, b.voxel_m);
  EXPECT_EQ(a.code_bytes, b.code_bytes);
  ASSERT_EQ(a.keys.size(), b.keys.size());
  for (size_t i = 0; i < a.keys.size(); ++i) ASSERT_EQ(a.keys[i], b.keys[i]) << "cell " << i;
  EXPECT_EQ(a.codes, b.codes);
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.travel_yaw_rad, b.travel_yaw_rad);
}

TEST(LatentCodec, RandomRoundTripIsExact) {
  for (const int dc : {8, 3}) {
    const LatentCloud l = RandomLatent(4000, dc, 11 + dc);
    auto blob = EncodeLatentBlob(l);
    ASSERT_TRUE(blob.ok()) << blob.error();
    auto back = DecodeLatentBlob(*blob);
    ASSERT_TRUE(back.ok()) << back.error();
    ExpectSame(l, *back);
    std::printf("random latent, dc %d: %zu cells, %zu bytes, %.2f bits/cell\n", dc, l.size(), blob->size(),
                8.0 * blob->size() / l.size());
  }
}

TEST(LatentCodec, SequentialAndFastSettingsRoundTripToo) {
  const LatentCloud l = RandomLatent(500, 8, 5);
  for (const LatentEncodeConfig cfg : {LatentEncodeConfig{0, false}, LatentEncodeConfig{10, true}}) {
    auto blob = EncodeLatentBlob(l, cfg);
    ASSERT_TRUE(blob.ok()) << blob.error();
    auto back = DecodeLatentBlob(*blob);
    ASSERT_TRUE(back.ok()) << back.error();
    ExpectSame(l, *back);
  }
}

TEST(LatentCodec, SingleCellAndFarKeys) {
  LatentCloud l;
  l.code_bytes = 8;
  l.keys = {{-4000000, 12, 8000000}};
  l.codes = {0, 1, 2, 3, 252, 253, 254, 255};
  auto back = DecodeLatentBlob(EncodeLatentBlob(l).value());
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(l, *back);
  l.keys.push_back({-4000000, 12, 8000001});  // extent 1 on z only
  l.codes.resize(16, 7);
  back = DecodeLatentBlob(EncodeLatentBlob(l).value());
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(l, *back);
}

TEST(LatentCodec, EmptyRoundTrips) {
  LatentCloud l;
  l.voxel_m = 2.f;
  l.code_bytes = 8;
  auto blob = EncodeLatentBlob(l);
  ASSERT_TRUE(blob.ok()) << blob.error();
  EXPECT_EQ(blob->size(), kLatentHeaderBytes);
  auto back = DecodeLatentBlob(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(l, *back);
  ExpectSame(LatentCloud{}, DecodeLatentBlob(EncodeLatentBlob(LatentCloud{}).value()).value());
}

TEST(LatentCodec, RefusesBadInput) {
  LatentCloud l = RandomLatent(10, 8, 3);
  std::swap(l.keys[2], l.keys[3]);
  auto r = EncodeLatentBlob(l);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("strictly increasing"), std::string::npos) << r.error();
  l = RandomLatent(10, 8, 3);
  l.codes.pop_back();
  EXPECT_FALSE(EncodeLatentBlob(l).ok());
  l = RandomLatent(10, 8, 3);
  l.keys[9].x() = 1 << 23;
  EXPECT_FALSE(EncodeLatentBlob(l).ok());
}

TEST(LatentCodec, ModelAndTravelYawTravelAndOlderVersionsStillDecode) {
  LatentCloud l = RandomLatent(500, 8, 5);
  l.model = 0x9e3779b9u;
  l.travel_yaw_rad = 0.8165f;
  const std::string blob = EncodeLatentBlob(l).value();
  ExpectSame(l, DecodeLatentBlob(blob).value());
  // A version-2 blob (written before the travel yaw): the yaw reads as 0.
  std::string v2 = blob.substr(0, 28) + blob.substr(kLatentHeaderBytes);
  v2[4] = 2;
  v2[5] = 0;
  auto back = DecodeLatentBlob(v2);
  ASSERT_TRUE(back.ok()) << back.error();
  l.travel_yaw_rad = 0.f;
  ExpectSame(l, *back);
  // A version-1 blob (written before the model field): same fields, no model.
  std::string v1 = blob.substr(0, 24) + blob.substr(kLatentHeaderBytes);
  v1[4] = 1;
  v1[5] = 0;
  back = DecodeLatentBlob(v1);
  ASSERT_TRUE(back.ok()) << back.error();
  l.model = 0;
  ExpectSame(l, *back);
  std::string v4 = blob;
  v4[4] = 4;
  auto r = DecodeLatentBlob(v4);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("version 4"), std::string::npos) << r.error();
}

TEST(LatentCodec, RefusesANonFiniteTravelYaw) {
  LatentCloud l = RandomLatent(50, 8, 6);
  l.travel_yaw_rad = std::numeric_limits<float>::quiet_NaN();
  auto r = EncodeLatentBlob(l);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("travel_yaw_rad"), std::string::npos) << r.error();
  // A stored blob whose yaw is not a number is corrupt, not an angle.
  l.travel_yaw_rad = 0.f;
  std::string blob = EncodeLatentBlob(l).value();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(blob.data() + 28, &nan, 4);
  EXPECT_FALSE(DecodeLatentBlob(blob).ok());
}

TEST(LatentCodec, CorruptTruncatedForeignBlobsFail) {
  const std::string blob = EncodeLatentBlob(RandomLatent(1000, 8, 9)).value();
  std::string bad = blob;
  bad[kLatentHeaderBytes + bad.size() / 3] ^= 0x10;
  auto r = DecodeLatentBlob(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("checksum"), std::string::npos) << r.error();

  r = DecodeLatentBlob(blob.substr(0, blob.size() - 5));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("truncated"), std::string::npos) << r.error();
  r = DecodeLatentBlob(blob.substr(0, 10));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("header"), std::string::npos) << r.error();

  bad = blob;
  bad[3] = 'D';  // a Draco geometry blob's magic
  r = DecodeLatentBlob(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("magic"), std::string::npos) << r.error();

  bad = blob;
  bad[8] ^= 1;  // cell count
  r = DecodeLatentBlob(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("cells"), std::string::npos) << r.error();
}

std::string ModelPath() {
  const char* v = std::getenv("CAIRN_LEARNED_MODEL");
  return v && *v ? std::string(v) : std::string(CAIRN_SOURCE_DIR "/models/cairn-learned.safetensors");
}

TEST(LatentCodec, RealScanRoundTripDecodesIdentically) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  const auto model = LoadLearnedModel(ModelPath());
  ASSERT_TRUE(model.ok()) << "learned model unavailable: " << model.error()
                          << "\n(set CAIRN_LEARNED_MODEL, or place the trained weights at models/)";
  const PointCloud scan = ReadKittiBin(test::SharedData("kitti08_loop_pair/000720.bin")).value();
  // Leveled and cropped to 40 m, as the learned path sees scans.
  const Eigen::Matrix3f level = EstimateLeveling(scan).cast<float>();
  std::vector<Eigen::Vector3f> pts;
  for (const auto& p : scan.xyz) {
    const Eigen::Vector3f q = level * p;
    if (q.head<2>().squaredNorm() <= 40.f * 40.f) pts.push_back(q);
  }
  const LatentCloud latent = EncodeCloud(*model, pts).latent;
  ASSERT_GT(latent.size(), 100u);
  auto blob = EncodeLatentBlob(latent);
  ASSERT_TRUE(blob.ok()) << blob.error();
  auto back = DecodeLatentBlob(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(latent, *back);
  const auto a = DecodeLatent(*model, latent), b = DecodeLatent(*model, *back);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 0u);
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "point " << i;
  const double raw = static_cast<double>(latent.codes.size() + 3 * sizeof(int) * latent.size());
  std::printf(
      "KITTI 000720: %zu points -> %zu cells (voxel %.2f m, dc %d): %zu bytes, %.2f bits/cell, "
      "%.4f bits/point; %.1fx smaller than raw int keys + codes\n",
      pts.size(), latent.size(), latent.voxel_m, latent.code_bytes, blob->size(), 8.0 * blob->size() / latent.size(),
      8.0 * blob->size() / pts.size(), raw / blob->size());
}

}  // namespace
}  // namespace cairn
