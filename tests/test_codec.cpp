#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <limits>
#include <random>

#include "codec/draco_codec.h"
#include "codec/latent_codec.h"
#include "codec/packed_codec.h"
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
  EXPECT_EQ(DracoQuantizationBits(1.0, 0.5), 2);       // 0.57 m steps: 3 levels span 1 m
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

// The CRC covers the payload only: recompute it after a change, as an
// attacker would, so the frame check passes and Draco's own parsing is hit.
void Reseal(std::string* blob, size_t header) {
  const uint32_t crc = Crc32(std::string_view(*blob).substr(header));
  std::memcpy(blob->data() + 16, &crc, 4);
}

// `blob` with the u32 at `offset` (from the frame's start) replaced by
// `value` and the CRC over the payload after `header` resealed.
std::string WithU32(std::string blob, size_t offset, uint32_t value, size_t header) {
  std::memcpy(blob.data() + offset, &value, 4);
  Reseal(&blob, header);
  return blob;
}

// The outside client's crash payload: a valid frame around a payload whose
// Draco header claims 1.2e9 points made Draco allocate 24 GB.
TEST(Draco, PayloadClaimingMorePointsThanItsFrameIsRefusedBeforeDecoding) {
  auto blob = EncodeDraco(RandomCloud(3000, 4));
  ASSERT_TRUE(blob.ok()) << blob.error();
  // "DRACO" + 6 header bytes, then i32 points.
  auto back = DecodeDraco(WithU32(*blob, kDracoHeaderBytes + 11, 1'200'000'000u, kDracoHeaderBytes));
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.error().find("claims 1200000000 points"), std::string::npos) << back.error();
  // An attribute table other than Cairn's (here: 200 components) is refused too.
  std::string c = *blob;
  c[kDracoHeaderBytes + 11 + 4 + 1 + 1 + 2] = char(200);
  Reseal(&c, kDracoHeaderBytes);
  auto other = DecodeDraco(c);
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.error().find("components"), std::string::npos) << other.error();
}

// Draco 1.5 trusts the kd-tree's own point count and writes that many
// points past the cloud's buffers (fuzz_draco found it: 4e9 points in a
// 210-byte blob, corpus/fuzz_draco/regress_kdtree_points).
TEST(Draco, KdTreeClaimingMorePointsThanItsCloudIsRefusedBeforeDecoding) {
  auto blob = EncodeDraco(RandomCloud(3000, 4));
  ASSERT_TRUE(blob.ok()) << blob.error();
  // Header (11), point count (4), decoder count (1), attribute count (1),
  // two attributes (5 each), then the kd-tree: level (1), bit length (4), points (4).
  const size_t kd_points = kDracoHeaderBytes + 11 + 4 + 1 + 1 + 10 + 5;
  uint32_t points = 0;
  std::memcpy(&points, blob->data() + kd_points, 4);
  ASSERT_EQ(points, 3000u) << "the kd-tree header is not where this test expects it";
  auto back = DecodeDraco(WithU32(*blob, kd_points, 4'227'858'431u, kDracoHeaderBytes));
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.error().find("kd-tree of 4227858431 points"), std::string::npos) << back.error();
}

TEST(Latent, PayloadClaimingMoreCellsThanItsFrameIsRefusedBeforeDecoding) {
  LatentCloud l;
  l.voxel_m = 1.f;
  l.code_bytes = 4;
  for (int i = 0; i < 500; ++i) {
    l.keys.push_back(Eigen::Vector3i(i / 100, (i / 10) % 10, i % 10));  // sorted, as EncodeCloud makes them
    for (int k = 0; k < 4; ++k) l.codes.push_back(uint8_t(i * 7 + k));
  }
  auto blob = EncodeLatentBlob(l);
  ASSERT_TRUE(blob.ok()) << blob.error();
  auto back = DecodeLatentBlob(WithU32(*blob, kLatentHeaderBytes + 11, 1'200'000'000u, kLatentHeaderBytes));
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.error().find("claims 1200000000 cells"), std::string::npos) << back.error();
}

#if defined(__SANITIZE_ADDRESS__)
#define CAIRN_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CAIRN_ASAN 1
#endif
#endif

// Random corruption of valid blobs (CRC resealed) under a 1.5 GB address
// space limit in a child process: every decode returns, error or cloud,
// and none asks for more memory than the limit. Bounded: 1,500 blobs.
TEST(Draco, MutatedPayloadsNeverCrashTheDecoder) {
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) try {
#ifndef CAIRN_ASAN  // AddressSanitizer reserves terabytes of shadow: the limit is checked without it
      rlimit limit{1536ull << 20, 1536ull << 20};
      setrlimit(RLIMIT_AS, &limit);
#endif
      std::mt19937 rng(99);
      const PointCloud cloud = RandomCloud(2000, 5);
      DracoEncodeConfig ordered;
      ordered.keep_order = true;
      const std::string blobs[2] = {*EncodeDraco(cloud), *EncodeDraco(cloud, ordered)};
      LatentCloud l;
      l.voxel_m = 1.f;
      l.code_bytes = 8;
      for (int i = 0; i < 400; ++i) {
        l.keys.push_back(Eigen::Vector3i(i / 64, (i / 8) % 8, i % 8));
        for (int k = 0; k < 8; ++k) l.codes.push_back(uint8_t(i + k));
      }
      const std::string latent = *EncodeLatentBlob(l);
      int decoded = 0;
      for (int round = 0; round < 1500; ++round) {
        const bool is_latent = round % 3 == 2;
        std::string b = is_latent ? latent : blobs[round % 2];
        const size_t header = is_latent ? kLatentHeaderBytes : kDracoHeaderBytes;
        const int flips = 1 + int(rng() % 4);
        for (int f = 0; f < flips; ++f) {
          // Mostly the first bytes of the payload, where Draco reads its sizes.
          const size_t span = rng() % 2 ? std::min<size_t>(64, b.size() - header) : b.size() - header;
          const size_t at = header + rng() % span;
          b[at] = rng() % 2 ? char(rng()) : char(b[at] ^ (1 << (rng() % 8)));
        }
        Reseal(&b, header);
        if (is_latent)
          decoded += DecodeLatentBlob(b).ok();
        else
          decoded += DecodeDraco(b).ok();
      }
      std::printf("mutated blobs: %d of 1500 still decoded\n", decoded);
      std::fflush(stdout);
      _exit(0);
    } catch (const std::exception& e) {
      std::printf("the decoding child threw: %s\n", e.what());
      std::fflush(stdout);
      _exit(3);  // never return into gtest from the child
    }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "the decoding child died: " << (WIFSIGNALED(status) ? strsignal(WTERMSIG(status)) : "non-zero exit");
}

// The frame's bound must hold: a cloud the quantizer cannot cover at the
// requested error is refused, never written with a bound it breaks.
TEST(Draco, EncoderRefusesABoundItCannotKeep) {
  PointCloud far = RandomCloud(3000, 6);
  far.xyz[17].x() = 3e38f;
  auto e = EncodeDraco(far);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().find("spans too much"), std::string::npos) << e.error();
  // Far from the origin the bound is checked against the floats given (which
  // float32 already rounded there); within a few km and at UTM offsets the
  // decoded points keep it.
  PointCloud utm = RandomCloud(3000, 7);
  for (auto& p : utm.xyz) p += Eigen::Vector3f(500000.f, 5000000.f, 0.f);
  DracoEncodeConfig keep;
  keep.keep_order = true;
  auto u = EncodeDraco(utm, keep);
  ASSERT_TRUE(u.ok()) << u.error();
  auto ub = DecodeDraco(*u);
  ASSERT_TRUE(ub.ok()) << ub.error();
  for (size_t i = 0; i < utm.size(); ++i) ASSERT_LE((ub->xyz[i] - utm.xyz[i]).norm(), 0.01f) << i;
  PointCloud town = RandomCloud(3000, 8);
  for (auto& p : town.xyz) p += Eigen::Vector3f(1500.f, -800.f, 30.f);
  DracoEncodeConfig ordered;
  ordered.keep_order = true;
  auto ok = EncodeDraco(town, ordered);
  ASSERT_TRUE(ok.ok()) << ok.error();
  auto back = DecodeDraco(*ok);
  ASSERT_TRUE(back.ok()) << back.error();
  for (size_t i = 0; i < town.size(); ++i) ASSERT_LE((back->xyz[i] - town.xyz[i]).norm(), 0.01f) << i;
}

TEST(Draco, DecoderRefusesAFrameClaimingATighterBoundThanItsPayload) {
  DracoEncodeConfig coarse;
  coarse.max_error_m = 0.2;
  auto blob = EncodeDraco(RandomCloud(2000, 9), coarse);
  ASSERT_TRUE(blob.ok()) << blob.error();
  ASSERT_TRUE(DecodeDraco(*blob).ok());
  std::string lie = *blob;
  const float claimed = 0.01f;
  std::memcpy(lie.data() + 20, &claimed, 4);
  auto back = DecodeDraco(lie);
  ASSERT_FALSE(back.ok());
  EXPECT_NE(back.error().find("claims"), std::string::npos) << back.error();
}

TEST(Crc32, MatchesTheStandardCheckValueAndTheBytewiseLoop) {
  EXPECT_EQ(Crc32("123456789"), 0xCBF43926u);  // the CRC-32/IEEE check value
  EXPECT_EQ(Crc32(""), 0u);
  std::mt19937 rng(11);
  std::string bytes(100003, '\0');
  for (char& b : bytes) b = static_cast<char>(rng());
  for (size_t len : {size_t(0), size_t(1), size_t(7), size_t(8), size_t(9), size_t(1000), bytes.size()}) {
    for (size_t start : {size_t(0), size_t(3)}) {  // unaligned starts too
      const std::string_view v = std::string_view(bytes).substr(start, len);
      uint32_t c = 0xFFFFFFFFu;
      for (unsigned char b : v) {
        c ^= b;
        for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      }
      EXPECT_EQ(Crc32(v), c ^ 0xFFFFFFFFu) << "length " << len << " from " << start;
    }
  }
}

TEST(Packed, RoundTripBoundsEveryPointAndKeepsTheCount) {
  const PointCloud c = RandomCloud(20000, 21);
  for (double err : {0.005, 0.01, 0.05}) {
    PackedEncodeConfig cfg;
    cfg.max_error_m = err;
    auto blob = EncodePacked(c, cfg);
    ASSERT_TRUE(blob.ok()) << blob.error();
    auto back = DecodePacked(*blob);
    ASSERT_TRUE(back.ok()) << back.error();
    ASSERT_EQ(back->size(), c.size());
    // Points come back in another order: every original has a decoded point
    // within the bound, and every decoded one an original.
    const auto there = Summarize(NearestDistances(c, *back, 4 * float(err)));
    const auto back_again = Summarize(NearestDistances(*back, c, 4 * float(err)));
    EXPECT_EQ(there.beyond, 0u);
    EXPECT_EQ(back_again.beyond, 0u);
    EXPECT_LE(there.max, err);
    EXPECT_LE(back_again.max, err);
    EXPECT_GT(back_again.max, err * 0.3) << "the grid should use the error budget";
  }
}

TEST(Packed, IntensityKeepsEightBitsOfItsRange) {
  PointCloud c;
  for (int k = 0; k < 256; ++k) c.push_back({float(k), 0.f, 0.f}, 10.f + 0.5f * k);  // one point per metre
  auto back = DecodePacked(EncodePacked(c).value());
  ASSERT_TRUE(back.ok()) << back.error();
  ASSERT_EQ(back->size(), c.size());
  for (size_t k = 0; k < back->size(); ++k) {
    const float want = 10.f + 0.5f * std::round(back->xyz[k].x());  // the point's own intensity
    EXPECT_NEAR(back->intensity[k], want, 127.5f / 255 * 0.51f + 1e-4f) << k;
  }
  PackedEncodeConfig none;
  none.intensity = false;
  auto bare = EncodePacked(c, none);
  ASSERT_TRUE(bare.ok());
  EXPECT_LT(bare->size(), EncodePacked(c)->size());
  auto zero = DecodePacked(*bare);
  ASSERT_TRUE(zero.ok());
  for (float v : zero->intensity) EXPECT_EQ(v, 0.f);
}

TEST(Packed, RealKittiScanWithinBoundAndNearDracoSize) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  auto scan = ReadKittiBin(test::SharedData("kitti08_loop_pair/000720.bin"));
  ASSERT_TRUE(scan.ok());
  auto blob = EncodePacked(*scan);
  ASSERT_TRUE(blob.ok()) << blob.error();
  auto back = DecodePacked(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  ASSERT_EQ(back->size(), scan->size());
  const auto stats = Summarize(NearestDistances(*scan, *back, 0.05f));
  EXPECT_EQ(stats.beyond, 0u);
  EXPECT_LE(stats.max, 0.01);
  auto draco = EncodeDraco(*scan);
  ASSERT_TRUE(draco.ok());
  EXPECT_LT(double(blob->size()), 1.4 * double(draco->size())) << "packed " << blob->size() << " B, Draco "
                                                                 << draco->size() << " B";
}

TEST(Packed, EmptyCloud) {
  auto blob = EncodePacked(PointCloud{});
  ASSERT_TRUE(blob.ok());
  EXPECT_EQ(blob->size(), kPackedHeaderBytes);
  auto back = DecodePacked(*blob);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_TRUE(back->empty());
}

TEST(Packed, BadInputIsAnErrorNotACrash) {
  const PointCloud c = RandomCloud(3000, 22);
  const std::string good = EncodePacked(c).value();
  auto expect_error = [](const std::string& bytes, const char* needle, PackedDecodeConfig cfg = {}) {
    auto r = DecodePacked(bytes, cfg);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().find(needle), std::string::npos) << r.error();
  };
  auto resealed = [](std::string bytes) {
    const uint32_t size = static_cast<uint32_t>(bytes.size() - kPackedHeaderBytes);
    const uint32_t crc = Crc32(std::string_view(bytes).substr(kPackedHeaderBytes));
    std::memcpy(bytes.data() + 12, &size, 4);
    std::memcpy(bytes.data() + 16, &crc, 4);
    return bytes;
  };
  expect_error("", "shorter than");
  expect_error(good.substr(0, 30), "shorter than");
  expect_error(good.substr(0, good.size() - 7), "truncated");
  std::string magic = good;
  magic[1] = 'X';
  expect_error(magic, "magic");
  std::string flipped = good;
  flipped[kPackedHeaderBytes + 40] ^= 0x5a;
  expect_error(flipped, "checksum");
  expect_error(good, "over the limit", PackedDecodeConfig{100});
  std::string version = good;
  version[4] = 9;
  expect_error(version, "version");
  std::string flags = good;
  flags[6] = 4;
  expect_error(flags, "flags");
  // A count that disagrees with the zstd frame is refused before allocating.
  std::string count = good;
  const uint32_t more = 2'000'000;
  std::memcpy(count.data() + 8, &more, 4);
  expect_error(count, "points need");
  std::string no_intensity = good;
  no_intensity[6] = 0;
  expect_error(no_intensity, "points need");
  // A step too coarse for the claimed bound, and a non-finite origin.
  std::string lie = good;
  const float claimed = 0.001f;
  std::memcpy(lie.data() + 20, &claimed, 4);
  expect_error(lie, "cannot hold");
  std::string inf = good;
  const float huge = std::numeric_limits<float>::infinity();
  std::memcpy(inf.data() + 28, &huge, 4);
  expect_error(inf, "not finite");

  // Damaged payloads with a resealed frame: zstd must reject them cleanly,
  // or they decode to the frame's count.
  std::mt19937 rng(23);
  for (int trial = 0; trial < 300; ++trial) {
    std::string bytes = good;
    const size_t cut = kPackedHeaderBytes + 1 + rng() % (good.size() - kPackedHeaderBytes - 1);
    if (trial % 2) bytes.resize(cut);
    for (int k = 0; k < 4; ++k)
      bytes[kPackedHeaderBytes + rng() % (bytes.size() - kPackedHeaderBytes)] = static_cast<char>(rng());
    auto r = DecodePacked(resealed(bytes));
    if (r.ok()) {
      EXPECT_EQ(r->size(), c.size());
    }
  }
}

TEST(Packed, RejectsBadEncodeInput) {
  PointCloud c = RandomCloud(10, 24);
  c.xyz[3].y() = std::nanf("");
  EXPECT_FALSE(EncodePacked(c).ok());
  PointCloud ragged = RandomCloud(10, 25);
  ragged.intensity.pop_back();
  EXPECT_FALSE(EncodePacked(ragged).ok());
  PackedEncodeConfig bad;
  bad.max_error_m = 0;
  EXPECT_FALSE(EncodePacked(RandomCloud(10, 26), bad).ok());
  // Coordinates where float32 cannot keep a 1 mm bound.
  PointCloud far;
  far.push_back({0.f, 0.f, 0.f}, 0.f);
  for (int k = 1; k < 50; ++k) far.push_back({123456.789f + 17.31f * k, 0.f, 0.f}, 0.f);
  PackedEncodeConfig fine;
  fine.max_error_m = 0.001;
  auto r = EncodePacked(far, fine);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("bound"), std::string::npos) << r.error();
}

}  // namespace
}  // namespace cairn
