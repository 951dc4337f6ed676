#include "cli_common.h"

#include "api/convert.h"
#include "io/trajectory.h"

#include <algorithm>
#include <filesystem>

#include "io/kitti.h"

namespace cairn::cli {

client::ClientConfig MakeClientConfig(const GlobalOptions& g) {
  client::ClientConfig c;
  c.target = g.server;
  c.deadline = std::chrono::milliseconds(static_cast<int64_t>(g.deadline_s * 1000));
  c.tls = g.security.tls;
  c.tls_ca_pem = g.security.tls_ca_pem;
  c.tls_cert_pem = g.security.tls_cert_pem;
  c.tls_key_pem = g.security.tls_key_pem;
  c.tls_server_name = g.tls_server_name;
  c.token = g.security.token;
  return c;
}

bool LoadSecurity(GlobalOptions* g) {
  g->security.token = g->token;
  if (auto st = client::LoadClientSecurity(&g->security, g->tls_ca, g->cert, g->key, g->token_file); !st) {
    std::fprintf(stderr, "cairn: %s\n", st.error().c_str());
    return false;
  }
  if (!g->tls_server_name.empty()) g->security.tls = true;
  return true;
}

namespace {
bool Unreachable(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::DEADLINE_EXCEEDED;
}
}  // namespace

int ReportRpcError(const GlobalOptions& g, const std::string& what, const grpc::Status& st) {
  if (st.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
    std::fprintf(stderr,
                 "cairn %s: no answer from %s within %.0f s (DEADLINE_EXCEEDED: %s); "
                 "the server may be overloaded or the link slow; raise --deadline-s\n",
                 what.c_str(), g.server.c_str(), g.deadline_s, st.error_message().c_str());
  } else if (Unreachable(st.error_code())) {
    std::fprintf(stderr,
                 "cairn %s: cannot reach cairn-server at %s (UNAVAILABLE: %s); "
                 "is it running, and is --server right?\n",
                 what.c_str(), g.server.c_str(), st.error_message().c_str());
  } else {
    std::fprintf(stderr, "cairn %s: the server answered %s: %s\n", what.c_str(), api::StatusCodeName(st.error_code()),
                 st.error_message().c_str());
  }
  return Unreachable(st.error_code()) ? kExitUnreachable : kExitError;
}

int ReportBadInput(const std::string& message) {
  std::fprintf(stderr, "cairn: %s\n", message.c_str());
  return kExitBadArgs;
}

Result<ScanFolder> OpenScanFolder(const std::string& dir, bool require_poses) {
  namespace fs = std::filesystem;
  ScanFolder out;
  const bool kitti = fs::is_directory(fs::path(dir) / "velodyne");
  if (kitti && (require_poses || fs::exists(fs::path(dir) / "poses.txt"))) {
    auto seq = OpenKittiSequence(dir);
    if (!seq) return MakeError(seq.error());
    out.scan_paths = std::move(seq->scan_paths);
    out.times_s = std::move(seq->times_s);
    out.poses = std::move(seq->lidar_poses);
    return out;
  }
  // Not KITTI: a folder of PCD/PLY clouds in file-name order with a
  // trajectory, poses.txt (KITTI rows) or groundtruth.txt (TUM lines), one
  // pose per cloud.
  const fs::path velodyne = fs::path(dir) / "velodyne";
  if (!fs::is_directory(velodyne) && fs::is_directory(dir)) {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".pcd" || e.path().extension() == ".ply") out.scan_paths.push_back(e.path().string());
    std::sort(out.scan_paths.begin(), out.scan_paths.end());
    if (!out.scan_paths.empty()) {
      const fs::path kitti_poses = fs::path(dir) / "poses.txt";
      if (fs::exists(kitti_poses)) {
        auto poses = ReadKittiPoses(kitti_poses.string());
        if (!poses) return MakeError(poses.error());
        if (poses->size() != out.scan_paths.size())
          return MakeError(kitti_poses.string() + ": " + std::to_string(poses->size()) + " poses for " +
                           std::to_string(out.scan_paths.size()) + " clouds; expected one per cloud");
        out.poses = std::move(poses).value();
        for (size_t i = 0; i < out.scan_paths.size(); ++i) out.times_s.push_back(0.1 * i);
        return out;
      }
      const fs::path tum = fs::path(dir) / "groundtruth.txt";
      if (fs::exists(tum)) {
        auto t = ReadTumTrajectory(tum.string());
        if (!t) return MakeError(t.error());
        if (t->size() != out.scan_paths.size())
          return MakeError(tum.string() + ": " + std::to_string(t->size()) + " poses for " +
                           std::to_string(out.scan_paths.size()) + " clouds; expected one per cloud");
        out.poses.emplace();
        for (const auto& sp : *t) {
          out.poses->push_back(sp.pose);
          out.times_s.push_back(static_cast<double>(sp.time_ns - t->front().time_ns) * 1e-9);
        }
        return out;
      }
      if (require_poses)
        return MakeError(dir + ": " + std::to_string(out.scan_paths.size()) +
                         " PCD/PLY clouds but no poses.txt or groundtruth.txt with one pose per cloud");
      for (size_t i = 0; i < out.scan_paths.size(); ++i) out.times_s.push_back(0.1 * i);
      return out;
    }
  }
  // No ground truth: the scans alone, in file-name order, at KITTI's 10 Hz.
  if (!fs::is_directory(velodyne))
    return MakeError(dir +
                     ": neither a KITTI odometry layout (velodyne/NNNNNN.bin, poses.txt) nor a folder of "
                     ".pcd/.ply clouds with poses.txt or groundtruth.txt");
  for (const auto& e : fs::directory_iterator(velodyne))
    if (e.path().extension() == ".bin") out.scan_paths.push_back(e.path().string());
  std::sort(out.scan_paths.begin(), out.scan_paths.end());
  for (size_t i = 0; i < out.scan_paths.size(); ++i) out.times_s.push_back(0.1 * i);
  if (out.scan_paths.empty()) return MakeError(velodyne.string() + ": no .bin scans");
  return out;
}

}  // namespace cairn::cli
