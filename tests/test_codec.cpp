#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "codec/draco_codec.h"
#include "common/crc32.h"
#include "geometry/cloud_distance.h"
#include "io/kitti.h"
#include "test_util.h"

namespace cairn {
namespace {

PointCloud RandomCloud(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-40, 40), z(-2, 5), i(0, 1);
  PointCloud c;
  for (size_t k = 0; k < n; ++k) c.push_back({u(rng), u(rng), z(rng)}, i(rng));
  return c;
}

TEST(Draco, QuantizationBits) {
  EXPECT_EQ(DracoQuantizationBits(150.0, 0.005), 15);  // 150 m in 5.66 mm steps
  EXPECT_EQ(DracoQuantizationBits(1.0, 0.5), 2);  // 0.57 m steps: 3 levels span 1 m
  EXPECT_GE(DracoQuantizationBits(1e6, 1e-6), 30);
}

TEST(Draco, OrderedRoundTripBoundsEveryPoint) {
  const PointCloud c = RandomCloud(20000, 1);
  for (double err : {0.005, 0.01, 0.05}) {
    DracoEncodeConfig cfg;
    cfg.max_error_m = err;
    cfg.keep_order = true;
    auto blob = EncodeDraco(c, cfg);
    ASSERT_TRUE(blob.ok()) << blob.error();
    auto back = DecodeDraco(*blob);
    ASSERT_TRUE(back.ok()) << back.error();
    ASSERT_EQ(back->size(), c.size());
    float worst = 0, worst_i = 0;
    for (size_t k = 0; k < c.size(); ++k) {
      worst = std::max(worst, (back->xyz[k] - c.xyz[k]).norm());
      worst_i = std::max(worst_i, std::abs(back->intensity[k] - c.intensity[k]));
    }
    EXPECT_LE(worst, err) << "max error " << err;
    EXPECT_GT(worst, err * 0.3) << "quantization should use the error budget";
    EXPECT_LE(worst_i, 1.0f / 255 * 0.51f + 1e-6f);
  }
}

TEST(Draco, RealKittiScanKdTreeWithinBound) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  auto scan = ReadKittiBin(test::SharedData("kitti08_loop_pair/000720.bin"));
  ASSERT_TRUE(scan.ok());
  DracoEncodeConfig cfg;
  cfg.max_error_m = 0.01;
  auto blob = EncodeDraco(*scan, cfg);
  ASSERT_TRUE(blob.ok()) << blob.error();
  auto back = DecodeDraco(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  ASSERT_EQ(back->size(), scan->size());
  // kd-tree coding reorders points: every original has a decoded point
  // within the bound.
  const auto stats = Summarize(NearestDistances(*scan, *back, 0.05f));
  EXPECT_EQ(stats.beyond, 0u);
  EXPECT_LE(stats.max, 0.01);
  const double bits_per_point = 8.0 * blob->size() / scan->size();
  EXPECT_LT(bits_per_point, 20.0) << "xyz+intensity at 1 cm";
}

TEST(Draco, EmptyCloud) {
  auto blob = EncodeDraco(PointCloud{});
  ASSERT_TRUE(blob.ok());
  auto back = DecodeDraco(*blob);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->empty());
}

TEST(Draco, BadInputIsAnErrorNotACrash) {
  const PointCloud c = RandomCloud(3000, 2);
  auto blob = EncodeDraco(c);
  ASSERT_TRUE(blob.ok());
  const std::string good = *blob;

  auto expect_error = [](const std::string& bytes, const char* needle, DracoDecodeConfig cfg = {}) {
    auto r = DecodeDraco(bytes, cfg);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().find(needle), std::string::npos) << r.error();
  };
  expect_error("", "shorter than");
  expect_error(good.substr(0, 10), "shorter than");
  expect_error(good.substr(0, good.size() - 7), "truncated");
  std::string magic = good;
  magic[0] = 'X';
  expect_error(magic, "magic");
  std::string flipped = good;
  flipped[kDracoHeaderBytes + 40] ^= 0x5a;
  expect_error(flipped, "checksum");
  expect_error(good, "over the limit", DracoDecodeConfig{100});
  std::string version = good;
  version[4] = 9;
  expect_error(version, "version");

  // A header that is self-consistent (size and CRC fixed up) over garbage
  // or over a damaged Draco stream: Draco itself must reject it cleanly.
  std::mt19937 rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    std::string bytes = good;
    const size_t cut = kDracoHeaderBytes + 1 + rng() % (good.size() - kDracoHeaderBytes - 1);
    bytes.resize(cut);
    for (int k = 0; k < 4; ++k) bytes[kDracoHeaderBytes + rng() % (cut - kDracoHeaderBytes)] = static_cast<char>(rng());
    const uint32_t size = static_cast<uint32_t>(bytes.size() - kDracoHeaderBytes);
    const uint32_t crc = Crc32(std::string_view(bytes).substr(kDracoHeaderBytes));
    std::memcpy(bytes.data() + 12, &size, 4);
    std::memcpy(bytes.data() + 16, &crc, 4);
    auto r = DecodeDraco(bytes);
    if (r.ok()) {
      EXPECT_EQ(r->size(), c.size());  // a damaged but decodable stream keeps its count
    }
  }
}

TEST(Draco, RejectsBadEncodeInput) {
  PointCloud c = RandomCloud(10, 3);
  c.xyz[3].x() = std::nanf("");
  EXPECT_FALSE(EncodeDraco(c).ok());
  DracoEncodeConfig cfg;
  cfg.max_error_m = 0;
  EXPECT_FALSE(EncodeDraco(RandomCloud(10, 3), cfg).ok());
  PointCloud bad = RandomCloud(10, 3);
  bad.intensity.pop_back();
  EXPECT_FALSE(EncodeDraco(bad).ok());
}

}  // namespace
}  // namespace cairn
