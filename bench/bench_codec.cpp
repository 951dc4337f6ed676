// Draco codec benchmark: Cairn's codec against Debian's draco_encoder tool on
// the same clouds, at equal maximum position error, and the packed scan
// codec (EncodePacked) beside both.
//
//   bench_codec [--tool draco_encoder] [--reps 5] [--voxel-m 0.2] CLOUD...   (.bin/.pcd/.ply)
//
// For each requested error bound (5 mm, 1 cm, 2 cm, 5 cm) it prints bits per
// point (xyz only, comparable with the tool; and xyz + 8-bit intensity), the
// ratio against raw float32 xyz + intensity (128 bits/point), measured max
// and mean position error (nearest decoded point, since kd-tree coding
// reorders points), and median encode/decode times. The tool gets the
// smallest -qp whose quantization step keeps its error within the same
// bound, and its output is decoded with draco_decoder and measured the same way.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "codec/draco_codec.h"
#include "codec/packed_codec.h"
#include "geometry/voxel.h"
#include "geometry/cloud_distance.h"
#include "io/ply.h"

namespace fs = std::filesystem;
using namespace cairn;

namespace {

double NowMs() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Row {
  double bpp = 0, bpp_with_intensity = 0, max_err = 0, mean_err = 0, enc_ms = 0, dec_ms = 0;
  int qp = 0;
};

// One codec's row: `encode(with_intensity)` and `decode` of its blob; the
// xyz figure counts the payload only (the header is framing, not
// compression), the full figure the whole blob.
template <class Encode, class Decode>
Row RunCodec(const PointCloud& cloud, double err, int reps, size_t header_bytes, Encode encode, Decode decode) {
  Row row;
  std::vector<double> enc, dec;
  std::string blob;
  PointCloud decoded;
  for (int r = 0; r < reps; ++r) {
    const double t0 = NowMs();
    blob = encode(true).value();
    const double t1 = NowMs();
    decoded = decode(blob).value();
    const double t2 = NowMs();
    enc.push_back(t1 - t0);
    dec.push_back(t2 - t1);
  }
  row.bpp = 8.0 * (encode(false).value().size() - header_bytes) / cloud.size();
  row.bpp_with_intensity = 8.0 * blob.size() / cloud.size();
  const auto stats = Summarize(NearestDistances(cloud, decoded, static_cast<float>(4 * err)));
  row.max_err = stats.beyond ? INFINITY : stats.max;
  row.mean_err = stats.mean;
  row.enc_ms = Median(enc);
  row.dec_ms = Median(dec);
  return row;
}

Row RunCairn(const PointCloud& cloud, double err, int reps, int speed) {
  auto encode = [&](bool intensity) {
    DracoEncodeConfig c;
    c.max_error_m = err;
    c.speed = speed;
    c.intensity_bits = intensity ? 8 : 0;
    return EncodeDraco(cloud, c);
  };
  Row row = RunCodec(cloud, err, reps, kDracoHeaderBytes, encode, [](const std::string& b) { return DecodeDraco(b); });
  Eigen::Vector3f lo = cloud.xyz[0], hi = cloud.xyz[0];
  for (const auto& p : cloud.xyz) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  row.qp = DracoQuantizationBits((hi - lo).maxCoeff(), err);
  return row;
}

Row RunPacked(const PointCloud& cloud, double err, int reps) {
  auto encode = [&](bool intensity) {
    PackedEncodeConfig c;
    c.max_error_m = err;
    c.intensity = intensity;
    return EncodePacked(cloud, c);
  };
  return RunCodec(cloud, err, reps, kPackedHeaderBytes, encode, [](const std::string& b) { return DecodePacked(b); });
}

bool RunTool(const std::string& tool, const PointCloud& cloud, double err, int reps, const fs::path& tmp, Row* row) {
  Eigen::Vector3f lo = cloud.xyz[0], hi = cloud.xyz[0];
  for (const auto& p : cloud.xyz) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const double extent = (hi - lo).maxCoeff();
  int qp = 1;  // smallest bits whose worst case (sqrt(3)/2 steps) stays within the bound
  while (qp < 30 && std::sqrt(3.0) * extent / ((1 << qp) - 1) / 2 > err) ++qp;
  PointCloud xyz;
  xyz.xyz = cloud.xyz;
  xyz.intensity.assign(cloud.size(), 0.f);
  const std::string in = (tmp / "in.ply").string(), out = (tmp / "out.drc").string(),
                    back = (tmp / "back.ply").string();
  // The tool reads only x y z from our PLY? Write a plain float xyz PLY.
  if (!WritePly(in, xyz).ok()) return false;
  std::vector<double> enc, dec;
  for (int r = 0; r < reps; ++r) {
    const std::string cmd = tool + " -point_cloud -i " + in + " -o " + out + " -qp " + std::to_string(qp) +
                            " -qg 8 -cl 7 --skip GENERIC > /dev/null 2>&1";
    const double t0 = NowMs();
    if (std::system(cmd.c_str()) != 0) return false;
    const double t1 = NowMs();
    const std::string dcmd = "draco_decoder -i " + out + " -o " + back + " > /dev/null 2>&1";
    if (std::system(dcmd.c_str()) != 0) return false;
    const double t2 = NowMs();
    enc.push_back(t1 - t0);
    dec.push_back(t2 - t1);
  }
  auto decoded = ReadPly(back);
  if (!decoded.ok() || decoded->size() != cloud.size()) return false;
  row->bpp = 8.0 * fs::file_size(out) / cloud.size();
  row->bpp_with_intensity = NAN;
  const auto stats = Summarize(NearestDistances(cloud, *decoded, static_cast<float>(4 * err)));
  row->max_err = stats.beyond ? INFINITY : stats.max;
  row->mean_err = stats.mean;
  row->enc_ms = Median(enc);  // includes process start and PLY parsing
  row->dec_ms = Median(dec);
  row->qp = qp;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Cairn Draco codec benchmark against draco_encoder"};
  std::vector<std::string> files;
  std::string tool = "draco_encoder";
  int reps = 3;
  app.add_option("clouds", files, "point clouds (.bin, .pcd, .ply)")->required();
  app.add_option("--tool", tool, "draco_encoder executable (empty to skip the comparison)");
  app.add_option("--reps", reps, "repetitions for timing")->check(CLI::Range(1, 100));
  std::vector<int> speeds = {0};
  app.add_option("--speeds", speeds, "Draco encoder speeds of the cairn rows (0 best compression .. 10 fastest)")
      ->delimiter(',')
      ->check(CLI::Range(0, 10));
  float voxel_m = 0;
  app.add_option("--voxel-m", voxel_m, "voxel-downsample each cloud first, as a client does a query scan (0: no)");
  CLI11_PARSE(app, argc, argv);

  const fs::path tmp = fs::temp_directory_path() / ("cairn-bench-codec-" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  std::printf(
      "| cloud | points | max err bound | codec | qp | bits/pt xyz | bits/pt xyz+i | ratio vs raw xyz+i | "
      "max err mm | mean err mm | encode ms | decode ms |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  int worse = 0;
  for (const auto& file : files) {
    auto cloud = ReadPointCloud(file);
    if (!cloud.ok()) {
      std::fprintf(stderr, "bench_codec: %s\n", cloud.error().c_str());
      return 1;
    }
    if (voxel_m > 0) *cloud = VoxelDownsample(*cloud, voxel_m);
    const std::string name = fs::path(file).filename().string();
    for (double err : {0.005, 0.01, 0.02, 0.05}) {
      Row c, first;
      for (size_t si = 0; si < speeds.size(); ++si) {
        const int speed = speeds[si];
        c = RunCairn(*cloud, err, reps, speed);
        if (si == 0) first = c;
        std::printf("| %s | %zu | %.0f mm | cairn%s | %d | %.2f | %.2f | %.1fx | %.2f | %.2f | %.1f | %.2f |\n",
                    name.c_str(), cloud->size(), err * 1e3,
                    speeds.size() > 1 ? (" speed " + std::to_string(speed)).c_str() : "", c.qp, c.bpp,
                    c.bpp_with_intensity, 128.0 / c.bpp_with_intensity, c.max_err * 1e3, c.mean_err * 1e3, c.enc_ms,
                    c.dec_ms);
      }
      const Row p = RunPacked(*cloud, err, reps);
      std::printf("| %s | %zu | %.0f mm | packed (zstd 1) | - | %.2f | %.2f | %.1fx | %.2f | %.2f | %.1f | %.2f |\n",
                  name.c_str(), cloud->size(), err * 1e3, p.bpp, p.bpp_with_intensity, 128.0 / p.bpp_with_intensity,
                  p.max_err * 1e3, p.mean_err * 1e3, p.enc_ms, p.dec_ms);
      Row t;
      if (!tool.empty() && RunTool(tool, *cloud, err, reps, tmp, &t)) {
        std::printf("| %s | %zu | %.0f mm | draco_encoder -cl 7 | %d | %.2f | - | - | %.2f | %.2f | %.1f* | %.1f* |\n",
                    name.c_str(), cloud->size(), err * 1e3, t.qp, t.bpp, t.max_err * 1e3, t.mean_err * 1e3, t.enc_ms,
                    t.dec_ms);
        if (first.bpp > t.bpp) ++worse;  // the first --speeds row (0 by default)
      } else if (!tool.empty()) {
        std::fprintf(stderr, "bench_codec: %s failed on %s; is the 'draco' package installed?\n", tool.c_str(),
                     name.c_str());
      }
    }
  }
  std::printf("\n* tool times include process start-up and PLY file parsing.\n");
  std::printf("cairn xyz bits/pt above the tool's at equal bound: %d case(s)\n", worse);
  std::printf("(max err: 3D distance from each original point to the nearest decoded point)\n");
  fs::remove_all(tmp);
  return 0;
}
