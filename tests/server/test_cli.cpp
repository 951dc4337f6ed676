// End-to-end test of the `cairn` CLI against the real cairn-server: ingest
// (with a resumed rerun), localize, fetch, and the exit codes a script sees.
// Built from the real KITTI 08 loop pair, one scan per folder.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "support/data.h"
#include "geometry/cloud_distance.h"
#include "io/kitti.h"
#include "io/ply.h"
#include "support/server_process.h"

namespace fs = std::filesystem;

namespace {

const std::string kData = CAIRN_SHARED_DATA;
const std::string kModel = CAIRN_LEARNED_MODEL;
const std::string kCli = CAIRN_CLI_BIN;

struct CliRun {
  int code = -1;
  std::string output;  // stdout and stderr together
};

CliRun Cairn(const std::string& args) {
  CliRun r;
  const std::string cmd = "'" + kCli + "' " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// A one-scan KITTI folder. The pose is the identity: the map scan defines
// the map frame, and for the query it is only a stand-in truth (the real
// offset of 001500 from 000720 is ~2.6 m), enough to exercise the evaluation.
void WriteKittiFolder(const fs::path& dir, const std::string& scan) {
  fs::create_directories(dir / "velodyne");
  fs::copy_file(kData + "/kitti08_loop_pair/" + scan, dir / "velodyne" / "000000.bin");
  std::ofstream(dir / "poses.txt") << "1 0 0 0 0 1 0 0 0 0 1 0\n";
}

int CsvLines(const fs::path& path) {
  std::ifstream f(path);
  std::string line;
  int n = 0;
  while (std::getline(f, line))
    if (!line.empty()) ++n;
  return n;
}

bool HasPly(const fs::path& dir) {
  if (!fs::is_directory(dir)) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".ply" && fs::file_size(e.path()) > 0) return true;
  return false;
}

TEST(CairnCli, IngestResumeLocalizeFetchAndExitCodes) {
  CAIRN_NEED_DATA(fs::exists(kData + "/kitti08_loop_pair/000720.bin"), "no ../shared/data/kitti08_loop_pair");
  cairn::testing::ServerProcess server;
  ASSERT_TRUE(server.started()) << server.error();
  const fs::path dir = server.dir();
  WriteKittiFolder(dir / "map", "000720.bin");
  WriteKittiFolder(dir / "query", "001500.bin");
  const std::string srv = "--server " + server.target() + " ";

  // An ingest left open stands in for an interrupted one; the rerun resumes
  // it, finds the submap already stored, and commits.
  CliRun first = Cairn(srv + "ingest '" + (dir / "map").string() + "' --session kitti --sensor HDL-64E --no-commit");
  ASSERT_EQ(first.code, 0) << first.output;
  EXPECT_NE(first.output.find("1 submaps stored, 0 already present"), std::string::npos) << first.output;
  CliRun again = Cairn(srv + "ingest '" + (dir / "map").string() + "' --session kitti --sensor HDL-64E");
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("resuming open session"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("0 submaps stored, 1 already present"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("committed: 1 submaps"), std::string::npos) << again.output;

  CliRun sessions = Cairn(srv + "sessions");
  EXPECT_EQ(sessions.code, 0) << sessions.output;
  EXPECT_NE(sessions.output.find("committed"), std::string::npos) << sessions.output;
  CliRun info = Cairn(srv + "info");
  EXPECT_EQ(info.code, 0) << info.output;
  EXPECT_NE(info.output.find("1 committed"), std::string::npos) << info.output;

  const fs::path csv = dir / "poses.csv";
  CliRun loc = Cairn(srv + "localize '" + (dir / "query").string() + "' --csv '" + csv.string() + "'");
  ASSERT_EQ(loc.code, 0) << loc.output;
  EXPECT_NE(loc.output.find("top kitti/000000"), std::string::npos) << loc.output;
  EXPECT_NE(loc.output.find("Recall@1 (25 m): 1.000 (1/1)"), std::string::npos) << loc.output;
  EXPECT_EQ(CsvLines(csv), 2) << "header and one result";
  std::printf("%s", loc.output.c_str());

  CliRun fetch = Cairn(srv + "fetch --around 0,0 --radius 50 --out '" + (dir / "region").string() + "'");
  ASSERT_EQ(fetch.code, 0) << fetch.output;
  EXPECT_TRUE(HasPly(dir / "region")) << fetch.output;

  CliRun bad = Cairn(srv + "fetch --around nowhere --out '" + (dir / "x").string() + "'");
  EXPECT_EQ(bad.code, 2) << bad.output;
  CliRun no_model = Cairn(srv + "fetch --around 0,0 --encoding learned --out '" + (dir / "x").string() + "'");
  EXPECT_EQ(no_model.code, 2) << no_model.output;
  EXPECT_NE(no_model.output.find("--model"), std::string::npos) << no_model.output;
  // This server stores no latent clouds: the light download is refused, not faked.
  CliRun no_latent = Cairn(srv + "fetch --around 0,0 --encoding learned --model '" + kModel + "' --out '" +
                           (dir / "x").string() + "'");
  EXPECT_EQ(no_latent.code, 1) << no_latent.output;
  EXPECT_NE(no_latent.output.find("no learned features"), std::string::npos) << no_latent.output;
  CliRun unknown = Cairn(srv + "frobnicate");
  EXPECT_EQ(unknown.code, 2) << unknown.output;

  CliRun down = Cairn("--server 127.0.0.1:1 info");
  EXPECT_EQ(down.code, 3) << down.output;
  EXPECT_NE(down.output.find("cannot reach cairn-server"), std::string::npos) << down.output;
  EXPECT_EQ(server.Stop(), 0);
}

// The count in "N submaps, B bytes of ENC geometry", the fetch summary line.
size_t FetchedBytes(const std::string& output, const std::string& encoding) {
  const auto end = output.find(" bytes of " + encoding + " geometry");
  if (end == std::string::npos) return 0;
  const auto start = output.rfind(' ', end - 1);
  return std::stoul(output.substr(start + 1, end - start - 1));
}

TEST(CairnCli, FetchDownloadsLatentCloudsAndDecodesThemHere) {
  using cairn::PointCloud;
  CAIRN_NEED_DATA(fs::exists(kData + "/kitti08_loop_pair/000720.bin"), "no ../shared/data/kitti08_loop_pair");
  cairn::testing::ServerProcess server({"--log-level", "warn", "--learned-model", kModel});
  ASSERT_TRUE(server.started()) << server.error();
  const fs::path dir = server.dir();
  WriteKittiFolder(dir / "map", "000720.bin");
  const std::string srv = "--server " + server.target() + " ";
  // --model: each submap's reference scan goes along encoded, and the server describes it.
  CliRun ing =
      Cairn(srv + "ingest '" + (dir / "map").string() + "' --session kitti --sensor HDL-64E --model '" + kModel + "'");
  ASSERT_EQ(ing.code, 0) << ing.output;
  CliRun info = Cairn(srv + "info");
  ASSERT_EQ(info.code, 0) << info.output;
  EXPECT_NE(info.output.find("retriever_scan"), std::string::npos) << info.output;
  CliRun draco = Cairn(srv + "fetch --around 0,0 --radius 50 --out '" + (dir / "draco").string() + "'");
  ASSERT_EQ(draco.code, 0) << draco.output;
  CliRun learned = Cairn(srv + "fetch --around 0,0 --radius 50 --encoding learned --model '" + kModel + "' --out '" +
                         (dir / "learned").string() + "'");
  ASSERT_EQ(learned.code, 0) << learned.output;
  std::printf("%s%s", draco.output.c_str(), learned.output.c_str());
  const size_t draco_bytes = FetchedBytes(draco.output, "draco"),
               latent_bytes = FetchedBytes(learned.output, "learned");
  ASSERT_GT(draco_bytes, 0u) << draco.output;
  ASSERT_GT(latent_bytes, 0u) << learned.output;
  EXPECT_LT(latent_bytes * 2, draco_bytes);
  auto exact = cairn::ReadPly((dir / "draco" / "kitti%2F000000.ply").string());
  auto decoded = cairn::ReadPly((dir / "learned" / "kitti%2F000000.ply").string());
  ASSERT_TRUE(exact.ok()) << exact.error();
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  EXPECT_GT(decoded->size(), exact->size() / 4);
  // Both in the map frame: the decoded points lie on the exact ones.
  EXPECT_LT(cairn::Summarize(cairn::NearestDistances(*decoded, *exact, 2.f)).mean, 0.12);
  // A denser decoding grid: the same bytes, a closer cover of the geometry.
  CliRun dense = Cairn(srv + "fetch --around 0,0 --radius 50 --encoding learned --decode-grid 12 --model '" + kModel +
                       "' --out '" + (dir / "dense").string() + "'");
  ASSERT_EQ(dense.code, 0) << dense.output;
  EXPECT_EQ(FetchedBytes(dense.output, "learned"), latent_bytes);
  auto denser = cairn::ReadPly((dir / "dense" / "kitti%2F000000.ply").string());
  ASSERT_TRUE(denser.ok()) << denser.error();
  EXPECT_EQ(denser->size() * 64, decoded->size() * 144);
  PointCloud inner;  // the latent covers the leveled 40 m disc
  for (size_t i = 0; i < exact->size(); ++i)
    if (exact->xyz[i].head<2>().norm() < 35.f) inner.push_back(exact->xyz[i], 0.f);
  const double cover8 = cairn::Summarize(cairn::NearestDistances(inner, *decoded, 2.f)).mean;
  const double cover12 = cairn::Summarize(cairn::NearestDistances(inner, *denser, 2.f)).mean;
  std::printf("geometry to decoded: %.3f m (8 x 8 per cell), %.3f m (12 x 12)\n", cover8, cover12);
  EXPECT_LT(cover12, cover8 - 0.005);
  EXPECT_EQ(server.Stop(), 0);
}

}  // namespace

// A folder of PCD clouds with a TUM trajectory (no KITTI layout): ingest,
// localize at the recorded rate, fetch as PCD.
TEST(CairnCli, PcdFolderWithTumTrajectoryRealtimeAndPcdFetch) {
  using cairn::PointCloud;
  using cairn::ReadKittiBin;
  using cairn::ReadPcd;
  using cairn::WritePcd;
  using cairn::WritePly;
  CAIRN_NEED_DATA(fs::exists(kData + "/kitti08_loop_pair/000720.bin"), "no ../shared/data/kitti08_loop_pair");
  cairn::testing::ServerProcess server({"--log-level", "warn", "--shutdown-grace-s", "2"});
  ASSERT_TRUE(server.started()) << server.error();
  const fs::path dir = server.dir() / "pcd";
  fs::create_directories(dir / "map");
  fs::create_directories(dir / "query");
  const PointCloud map_scan = ReadKittiBin(kData + "/kitti08_loop_pair/000720.bin").value();
  ASSERT_TRUE(WritePcd((dir / "map" / "scan_000.pcd").string(), map_scan).ok());
  std::ofstream(dir / "map" / "groundtruth.txt") << "# timestamp tx ty tz qx qy qz qw\n100.0 0 0 0 0 0 0 1\n";
  // Two query clouds 0.5 s apart in the recorded times: --realtime must
  // take at least that long.
  const PointCloud q = ReadKittiBin(kData + "/kitti08_loop_pair/001500.bin").value();
  ASSERT_TRUE(WritePly((dir / "query" / "a.ply").string(), q).ok());
  ASSERT_TRUE(WritePly((dir / "query" / "b.ply").string(), q).ok());
  std::ofstream(dir / "query" / "groundtruth.txt") << "200.0 0 0 0 0 0 0 1\n200.5 0 0 0 0 0 0 1\n";
  const std::string srv = "--server " + server.target() + " ";

  CliRun ing = Cairn(srv + "ingest '" + (dir / "map").string() + "' --session pcd --sensor HDL-64E");
  ASSERT_EQ(ing.code, 0) << ing.output;
  EXPECT_NE(ing.output.find("1 submaps stored"), std::string::npos) << ing.output;

  const auto t0 = std::chrono::steady_clock::now();
  CliRun loc = Cairn(srv + "localize '" + (dir / "query").string() + "' --realtime");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(loc.code, 0) << loc.output;
  EXPECT_NE(loc.output.find("top pcd/000000"), std::string::npos) << loc.output;
  EXPECT_GE(s, 0.5) << "the second scan is recorded 0.5 s after the first";

  CliRun fetch = Cairn(srv + "fetch --around 0,0 --radius 10 --format pcd --out '" + (dir / "region").string() + "'");
  ASSERT_EQ(fetch.code, 0) << fetch.output;
  auto back = ReadPcd((dir / "region" / "pcd%2F000000.pcd").string());
  ASSERT_TRUE(back.ok()) << back.error() << "\n" << fetch.output;
  EXPECT_GT(back->size(), 1000u);

  // A PCD folder without a trajectory cannot be ingested (poses are required).
  fs::remove(dir / "map" / "groundtruth.txt");
  CliRun nopose = Cairn(srv + "ingest '" + (dir / "map").string() + "' --session pcd2");
  EXPECT_EQ(nopose.code, 2) << nopose.output;
  EXPECT_NE(nopose.output.find("groundtruth.txt"), std::string::npos) << nopose.output;
  EXPECT_EQ(server.Stop(), 0);
}
