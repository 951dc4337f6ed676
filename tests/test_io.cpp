#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "io/kitti.h"
#include "io/ply.h"
#include "io/text.h"
#include "io/trajectory.h"
#include "test_util.h"

namespace cairn {
namespace {

using test::SharedData;
using test::TempDir;

void WriteText(const std::string& path, const std::string& text) { ASSERT_TRUE(WriteFileBytes(path, text).ok()); }

PointCloud SmallCloud() {
  PointCloud c;
  for (int i = 0; i < 100; ++i) c.push_back({0.5f * i, -0.25f * i, 0.01f * i}, 0.01f * i);
  return c;
}

void ExpectSame(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.xyz[i], b.xyz[i]) << i;
    EXPECT_EQ(a.intensity[i], b.intensity[i]) << i;
  }
}

TEST(Kitti, ReadsRealScans) {
  CAIRN_REQUIRE_SHARED("kitti08_loop_pair/000720.bin");
  auto a = ReadKittiBin(SharedData("kitti08_loop_pair/000720.bin"));
  auto b = ReadKittiBin(SharedData("kitti08_loop_pair/001500.bin"));
  ASSERT_TRUE(a.ok()) << a.error();
  ASSERT_TRUE(b.ok()) << b.error();
  EXPECT_EQ(a->size(), 126661u);
  EXPECT_EQ(b->size(), 126458u);
  float max_range = 0, max_i = 0, min_i = 1;
  for (size_t i = 0; i < a->size(); ++i) {
    max_range = std::max(max_range, a->xyz[i].head<2>().norm());
    max_i = std::max(max_i, a->intensity[i]);
    min_i = std::min(min_i, a->intensity[i]);
  }
  EXPECT_GT(max_range, 50.f);
  EXPECT_LT(max_range, 90.f);
  EXPECT_GE(min_i, 0.f);
  EXPECT_LE(max_i, 1.f);
}

TEST(Kitti, BinRoundTripAndBadInput) {
  TempDir dir;
  const PointCloud c = SmallCloud();
  ASSERT_TRUE(WriteKittiBin(dir.file("a.bin"), c).ok());
  auto back = ReadKittiBin(dir.file("a.bin"));
  ASSERT_TRUE(back.ok());
  ExpectSame(c, *back);

  WriteText(dir.file("trunc.bin"), std::string(16 * 3 + 5, '\0'));
  auto t = ReadKittiBin(dir.file("trunc.bin"));
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().find("trunc.bin"), std::string::npos);
  EXPECT_NE(t.error().find("multiple of 16"), std::string::npos);

  std::string bytes(32, '\0');
  const float nan = std::nanf("");
  std::memcpy(bytes.data() + 16 + 4, &nan, 4);
  WriteText(dir.file("nan.bin"), bytes);
  auto n = ReadKittiBin(dir.file("nan.bin"));
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.error().find("byte offset 16"), std::string::npos) << n.error();

  auto big = ReadKittiBin(dir.file("a.bin"), KittiReadConfig{10});
  ASSERT_FALSE(big.ok());
  EXPECT_NE(big.error().find("over the limit"), std::string::npos);
  EXPECT_FALSE(ReadKittiBin(dir.file("missing.bin")).ok());
}

TEST(Kitti, PosesRoundTripAndErrorsNameTheLine) {
  TempDir dir;
  std::vector<Pose> poses;
  for (int i = 0; i < 5; ++i)
    poses.push_back(PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitZ())),
                                       Eigen::Vector3d(i, 2 * i, 0.1 * i)));
  ASSERT_TRUE(WriteKittiPoses(dir.file("poses.txt"), poses).ok());
  auto back = ReadKittiPoses(dir.file("poses.txt"));
  ASSERT_TRUE(back.ok()) << back.error();
  ASSERT_EQ(back->size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_LT(((*back)[i].matrix() - poses[i].matrix()).cwiseAbs().maxCoeff(), 1e-8);

  WriteText(dir.file("cols.txt"), "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n");
  auto c = ReadKittiPoses(dir.file("cols.txt"));
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().find("cols.txt:2:"), std::string::npos) << c.error();
  EXPECT_NE(c.error().find("found 11"), std::string::npos);

  WriteText(dir.file("nan.txt"), "1 0 0 nan 0 1 0 0 0 0 1 0\n");
  auto n = ReadKittiPoses(dir.file("nan.txt"));
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.error().find("nan.txt:1:"), std::string::npos);
  EXPECT_NE(n.error().find("not a finite number"), std::string::npos);

  WriteText(dir.file("rot.txt"), "2 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_FALSE(ReadKittiPoses(dir.file("rot.txt")).ok());
}

TEST(Tum, ReadsRealGroundTruth) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/groundtruth.txt");
  auto t = ReadTumTrajectory(SharedData("tum_fr2_5frames/groundtruth.txt"));
  ASSERT_TRUE(t.ok()) << t.error();
  ASSERT_EQ(t->size(), 5u);
  EXPECT_NEAR((*t)[0].pose.translation().x(), -2.3173, 1e-9);
  EXPECT_EQ((*t)[0].time_ns, 1311878194333300000);
  // Steps between frames are 0.13-0.94 m as documented.
  for (size_t i = 1; i < t->size(); ++i) {
    const double step = ((*t)[i].pose.translation() - (*t)[i - 1].pose.translation()).norm();
    EXPECT_GT(step, 0.1);
    EXPECT_LT(step, 1.0);
  }
  TempDir dir;
  ASSERT_TRUE(WriteTumTrajectory(dir.file("t.txt"), *t).ok());
  auto back = ReadTumTrajectory(dir.file("t.txt"));
  ASSERT_TRUE(back.ok());
  for (size_t i = 0; i < t->size(); ++i)
    EXPECT_LT(((*back)[i].pose.matrix() - (*t)[i].pose.matrix()).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Tum, BadLines) {
  TempDir dir;
  WriteText(dir.file("a.txt"), "# comment\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 0\n");
  auto a = ReadTumTrajectory(dir.file("a.txt"));
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.error().find("a.txt:3:"), std::string::npos) << a.error();
  WriteText(dir.file("b.txt"), "1.0 0 0 0 0 0 0 3\n");
  auto b = ReadTumTrajectory(dir.file("b.txt"));
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("unit quaternion"), std::string::npos);
}

// The Boreas convention check from ../shared/README.md: with the right
// rotation, the direction of travel seen from the LiDAR frame is fixed at
// about (0.68, 0.73, 0) whatever the heading.
TEST(Boreas, TravelDirectionIsFixedInLidarFrame) {
  for (const char* session : {"boreas-2021-08-05-13-34", "boreas-2021-09-02-11-42"}) {
    const std::string rel = std::string("boreas_2session_poses/") + session + "/applanix/lidar_poses.csv";
    CAIRN_REQUIRE_SHARED(rel);
    auto t = ReadBoreasCsv(SharedData(rel));
    ASSERT_TRUE(t.ok()) << t.error();
    EXPECT_GT(t->size(), 9000u);
    size_t checked = 0, aligned = 0;
    double min_heading = 10, max_heading = -10;
    for (size_t i = 0; i + 10 < t->size(); i += 20) {
      const Eigen::Vector3d d = (*t)[i + 10].pose.translation() - (*t)[i].pose.translation();
      if (d.norm() < 3.0) continue;  // standing still: direction undefined
      const Eigen::Vector3d in_lidar = ((*t)[i].pose.linear().transpose() * d).normalized();
      ++checked;
      if (in_lidar.dot(Eigen::Vector3d(0.68, 0.73, 0).normalized()) > std::cos(15 * M_PI / 180)) ++aligned;
      const double heading = std::atan2(d.y(), d.x());
      min_heading = std::min(min_heading, heading);
      max_heading = std::max(max_heading, heading);
    }
    EXPECT_GT(checked, 200u);
    EXPECT_GT(static_cast<double>(aligned) / checked, 0.97) << session;
    EXPECT_GT(max_heading - min_heading, 5.0) << "route should turn through most headings";
    // Times are microseconds -> nanoseconds; ~10 Hz.
    const double dt = ((*t)[100].time_ns - (*t)[0].time_ns) * 1e-9 / 100;
    EXPECT_NEAR(dt, 0.1, 0.02);
  }
}

TEST(Boreas, MalformedCsv) {
  TempDir dir;
  WriteText(dir.file("p.csv"),
            "GPSTime,easting,northing,altitude,vel_east,vel_north,vel_up,roll,pitch,heading\n"
            "1,2,3,4,5,6,7,0.1,0.1,0.1\n1,2,3\n");
  auto a = ReadBoreasCsv(dir.file("p.csv"));
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.error().find("p.csv:3:"), std::string::npos) << a.error();
  WriteText(dir.file("q.csv"), "1,2,3,4,5,6,7,0.1,inf,0.1\n");
  auto b = ReadBoreasCsv(dir.file("q.csv"));
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("column 9"), std::string::npos) << b.error();
  WriteText(dir.file("r.csv"), "1,2,3,4,5,6,7,0.1,0.1,90\n");
  EXPECT_FALSE(ReadBoreasCsv(dir.file("r.csv")).ok());
}

TEST(Pcd, ReadsRealTumCloud) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/pcd/1311878194.329554.pcd");
  auto c = ReadPcd(SharedData("tum_fr2_5frames/pcd/1311878194.329554.pcd"));
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_EQ(c->size(), 247232u);
  for (size_t i = 0; i < c->size(); i += 997) {
    EXPECT_GT(c->xyz[i].z(), 0.5f);
    EXPECT_LT(c->xyz[i].z(), 10.f);
  }
}

TEST(Pcd, BinaryRoundTripAndAscii) {
  TempDir dir;
  PointCloud c = SmallCloud();
  c.ring.assign(c.size(), 7);
  c.time_s.assign(c.size(), 0.05f);
  ASSERT_TRUE(WritePcd(dir.file("a.pcd"), c).ok());
  auto back = ReadPcd(dir.file("a.pcd"));
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(c, *back);
  ASSERT_EQ(back->ring.size(), c.size());
  EXPECT_EQ(back->ring[3], 7);
  EXPECT_FLOAT_EQ(back->time_s[3], 0.05f);

  WriteText(
      dir.file("b.pcd"),
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
      "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n1 2 3 0.5\nnan nan nan nan\n4 5 6 0.25\n");
  auto b = ReadPcd(dir.file("b.pcd"));
  ASSERT_TRUE(b.ok()) << b.error();
  ASSERT_EQ(b->size(), 2u);  // the NaN (invalid) point of an organized cloud is dropped
  EXPECT_EQ(b->xyz[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_FLOAT_EQ(b->intensity[1], 0.25f);
}

// LZF: a literal run then a back-reference that repeats it (overlapping copy).
std::string LzfRepeat(const std::string& unit, size_t repeats) {
  std::string out;
  out += static_cast<char>(unit.size() - 1);
  out += unit;
  size_t remaining = unit.size() * (repeats - 1);
  const size_t back = unit.size() - 1;
  while (remaining > 0) {
    const size_t len = std::min<size_t>(remaining, 264);  // 7 + 255 + 2
    const size_t l = len - 2;
    if (len < 3) {  // too short for a reference: literal
      out += static_cast<char>(len - 1);
      out += unit.substr(0, len);  // unit is periodic, any offset works for whole units
    } else if (l < 7) {
      out += static_cast<char>((l << 5) | (back >> 8));
      out += static_cast<char>(back & 0xff);
    } else {
      out += static_cast<char>((7 << 5) | (back >> 8));
      out += static_cast<char>(l - 7);
      out += static_cast<char>(back & 0xff);
    }
    remaining -= len;
  }
  return out;
}

TEST(Pcd, BinaryCompressedLzf) {
  TempDir dir;
  // 64 identical points stored column-major: x block, y block, z block.
  const size_t n = 64;
  std::string raw;
  for (float v : {1.5f, -2.0f, 0.25f}) {
    std::string col;
    for (size_t i = 0; i < n; ++i) col.append(reinterpret_cast<const char*>(&v), 4);
    raw += col;
  }
  // Compress each 4-byte-periodic column: literal 4 bytes then references.
  std::string comp;
  for (int c = 0; c < 3; ++c) comp += LzfRepeat(raw.substr(c * n * 4, 4), n);
  std::string header =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 64\nHEIGHT 1\nPOINTS 64\nDATA "
      "binary_compressed\n";
  std::string file = header;
  const uint32_t cs = static_cast<uint32_t>(comp.size()), us = static_cast<uint32_t>(raw.size());
  file.append(reinterpret_cast<const char*>(&cs), 4).append(reinterpret_cast<const char*>(&us), 4).append(comp);
  WriteText(dir.file("c.pcd"), file);
  auto c = ReadPcd(dir.file("c.pcd"));
  ASSERT_TRUE(c.ok()) << c.error();
  ASSERT_EQ(c->size(), n);
  for (const auto& p : c->xyz) EXPECT_EQ(p, Eigen::Vector3f(1.5f, -2.0f, 0.25f));

  // Corrupt reference offset: points before the start of the output.
  std::string bad = file;
  bad[header.size() + 8 + 6] = static_cast<char>(0x20 | 0x1f);
  WriteText(dir.file("bad.pcd"), bad);
  auto b = ReadPcd(dir.file("bad.pcd"));
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("corrupt"), std::string::npos) << b.error();
}

TEST(Pcd, MalformedHeadersAndTruncation) {
  TempDir dir;
  const std::string h = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  WriteText(dir.file("trunc.pcd"), h + "WIDTH 10\nHEIGHT 1\nPOINTS 10\nDATA binary\n" + std::string(50, '\0'));
  auto t = ReadPcd(dir.file("trunc.pcd"));
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().find("truncated"), std::string::npos) << t.error();
  // The header's last line without a newline: no data follows (found by fuzz_cloud_files).
  for (const char* data : {"binary", "binary_compressed", "ascii"}) {
    WriteText(dir.file("eof.pcd"), h + "WIDTH 40\nHEIGHT 1\nPOINTS 40\nDATA " + data);
    auto e = ReadPcd(dir.file("eof.pcd"));
    ASSERT_FALSE(e.ok()) << data;
    EXPECT_NE(e.error().find("truncated"), std::string::npos) << e.error();
  }
  WriteText(dir.file("huge.pcd"), h + "WIDTH 4000000000\nHEIGHT 1000\nPOINTS 4000000000000\nDATA binary\n");
  auto g = ReadPcd(dir.file("huge.pcd"));
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.error().find("over the limit"), std::string::npos) << g.error();
  WriteText(dir.file("noxyz.pcd"), "FIELDS a b\nSIZE 4 4\nTYPE F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2\n");
  EXPECT_FALSE(ReadPcd(dir.file("noxyz.pcd")).ok());
  WriteText(dir.file("mismatch.pcd"), "FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n");
  EXPECT_FALSE(ReadPcd(dir.file("mismatch.pcd")).ok());
  WriteText(dir.file("garbage.pcd"), std::string("\x01\x02garbage\n", 10));
  EXPECT_FALSE(ReadPcd(dir.file("garbage.pcd")).ok());
}

TEST(Ply, BinaryAndAsciiAndBigEndian) {
  TempDir dir;
  const PointCloud c = SmallCloud();
  ASSERT_TRUE(WritePly(dir.file("a.ply"), c).ok());
  auto back = ReadPointCloud(dir.file("a.ply"));
  ASSERT_TRUE(back.ok()) << back.error();
  ExpectSame(c, *back);

  WriteText(
      dir.file("b.ply"),
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n1 2 3 255\n4 5 6 0\n");
  auto b = ReadPly(dir.file("b.ply"));
  ASSERT_TRUE(b.ok()) << b.error();
  ASSERT_EQ(b->size(), 2u);
  EXPECT_EQ(b->xyz[1], Eigen::Vector3f(4, 5, 6));

  std::string be =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
      "property double z\nend_header\n";
  for (double v : {1.25, -3.5, 8.0}) {
    unsigned char bytes[8];
    std::memcpy(bytes, &v, 8);
    for (int i = 7; i >= 0; --i) be += static_cast<char>(bytes[i]);
  }
  WriteText(dir.file("be.ply"), be);
  auto e = ReadPly(dir.file("be.ply"));
  ASSERT_TRUE(e.ok()) << e.error();
  EXPECT_EQ(e->xyz[0], Eigen::Vector3f(1.25f, -3.5f, 8.0f));

  WriteText(dir.file("t.ply"),
            "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n" +
                std::string(13, '\0'));
  auto t = ReadPly(dir.file("t.ply"));
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().find("truncated"), std::string::npos);
  WriteText(dir.file("n.ply"),
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n1 nan 3\n");
  auto n = ReadPly(dir.file("n.ply"));
  ASSERT_FALSE(n.ok());
  EXPECT_NE(n.error().find("n.ply:8:"), std::string::npos) << n.error();
  EXPECT_FALSE(ReadPointCloud(dir.file("x.xyz")).ok());
}

}  // namespace
}  // namespace cairn
