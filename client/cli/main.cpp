// cairn: command-line client of cairn-server.
//
//   cairn [--server HOST:PORT] [--deadline-s S] sessions | info | health [--wait-s S]
//   cairn ingest DIR --session NAME [--sensor S] [--no-commit] [--model W]
//   cairn localize DIR [--every N] [--csv out.csv] [--scan-form packed|draco|raw]
//   cairn localize-images DIR [--every N] [--fx F --fy F --cx C --cy C]
//   cairn fetch --around X,Y --radius R --out DIR [--frame map|submap] [--encoding learned --model W]
//
// Exit codes: 0 ok, 1 the server refused or failed, 2 bad arguments or
// input files, 3 server unreachable (UNAVAILABLE or DEADLINE_EXCEEDED).
#include <chrono>
#include <thread>

#include <CLI/CLI.hpp>

#include "commands.h"

namespace cairn::cli {

const char* StateName(v1::SessionState s) {
  switch (s) {
    case v1::SESSION_STATE_OPEN: return "open";
    case v1::SESSION_STATE_COMMITTED: return "committed";
    default: return "unknown";
  }
}

int RunSessions(const GlobalOptions& g) {
  client::Client c(MakeClientConfig(g));
  std::vector<v1::Session> sessions;
  if (auto st = c.ListSessions(&sessions); !st.ok()) return ReportRpcError(g, "sessions", st);
  std::printf("%-24s %-10s %-16s %s\n", "id", "state", "sensor", "name");
  for (const auto& s : sessions)
    std::printf("%-24s %-10s %-16s %s\n", s.id().c_str(), StateName(s.state()), s.sensor().c_str(), s.name().c_str());
  return kExitOk;
}

int RunInfo(const GlobalOptions& g) {
  client::Client c(MakeClientConfig(g));
  v1::GetMapInfoResponse info;
  if (auto st = c.GetMapInfo(&info); !st.ok()) return ReportRpcError(g, "info", st);
  const auto& e = info.extent();
  std::printf("server          %s\n", g.server.c_str());
  std::printf("sessions        %d\n", info.sessions_size());
  std::printf("submaps         %llu committed, %llu indexed\n", static_cast<unsigned long long>(info.submap_count()),
              static_cast<unsigned long long>(info.indexed_submaps()));
  std::printf("points          %llu\n", static_cast<unsigned long long>(info.point_count()));
  std::printf("extent (map)    x [%.1f, %.1f] y [%.1f, %.1f] z [%.1f, %.1f] m\n", e.min_m().x(), e.max_m().x(),
              e.min_m().y(), e.max_m().y(), e.min_m().z(), e.max_m().z());
  std::string kinds;
  for (const auto& k : info.descriptor_kinds()) kinds += (kinds.empty() ? "" : ", ") + k;
  std::printf("descriptors     %s\n", kinds.c_str());
  std::printf("store           %.1f MiB (geometry %.1f MiB)\n", info.store_bytes() / 1048576.0,
              info.geometry_bytes() / 1048576.0);
  return kExitOk;
}

// grpc.health.v1 of the whole server: 0 when SERVING, 1 when it answers
// NOT_SERVING (index still building, shutting down), 3 when unreachable.
// With wait_s > 0 it polls until SERVING or the time is up (container
// health checks and scripts waiting for a server to come up).
int RunHealth(const GlobalOptions& g, double wait_s) {
  client::Client c(MakeClientConfig(g));
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  for (;;) {
    int status = 0;
    grpc::Status st = c.HealthCheck("", &status);
    const bool serving = st.ok() && status == 1;  // HealthCheckResponse::SERVING
    if (serving || std::chrono::steady_clock::now() >= until) {
      if (serving) {
        std::printf("%s SERVING\n", g.server.c_str());
        return kExitOk;
      }
      if (!st.ok()) return ReportRpcError(g, "health", st);
      std::printf("%s NOT_SERVING\n", g.server.c_str());
      return kExitError;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

namespace {

void AddIngest(CLI::App& app, IngestOptions& o) {
  auto* cmd = app.add_subcommand("ingest",
                                 "Build submaps from a KITTI-layout folder and ingest them into a session. "
                                 "Rerunning an interrupted ingest resumes it: submaps the server already "
                                 "holds are reported as already present and not stored again.");
  cmd->add_option("DIR", o.dir,
                  "KITTI-layout folder (velodyne/NNNNNN.bin, poses.txt, optional calib.txt, times.txt) "
                  "or a folder of PCD/PLY clouds with poses.txt (KITTI rows) or groundtruth.txt (TUM)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--session", o.session, "Session id (also its name unless --name); submap ids are SESSION/NNNNNN")
      ->required();
  cmd->add_option("--name", o.name, "Human-readable session name (default: the session id)");
  cmd->add_option("--sensor", o.sensor, "Sensor model, free-form (e.g. HDL-64E)")->capture_default_str();
  cmd->add_option("--platform", o.platform,
                  "What carried the sensor: car, robot or handheld (its near-return radius is dropped)")
      ->capture_default_str()
      ->check(CLI::IsMember(PlatformPresetNames()));
  cmd->add_flag("--no-commit", o.leave_open, "Leave the session open after ingesting (ingest it in parts)");
  cmd->add_option("--batch", o.batch_submaps, "Submaps per ingest stream; each acknowledged batch is durable")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_option("--spacing-m", o.builder.spacing_m, "Travel between submap origins")->capture_default_str();
  cmd->add_option("--window-m", o.builder.window_m, "Travel span of scans merged into a submap")->capture_default_str();
  cmd->add_option("--crop-radius-m", o.builder.crop_radius_m, "Horizontal crop radius")->capture_default_str();
  cmd->add_option("--voxel-m", o.builder.voxel_m, "Submap voxel size")->capture_default_str();
  cmd->add_option("--max-error-m", o.codec.max_error_m, "Draco bound on the 3D error per point")->capture_default_str();
  cmd->add_option("--model", o.model,
                  "The server's learned weights (models/cairn-learned.safetensors): also send each submap's "
                  "latent cloud, which the server stores instead of encoding the submap itself, and its "
                  "reference scan encoded, which the server describes for single-scan queries (about 20 kB each)");
}

void AddLocalizeImages(CLI::App& app, LocalizeImagesOptions& o) {
  auto* cmd = app.add_subcommand("localize-images",
                                 "Camera queries: send the images of a folder one by one over the Localize "
                                 "stream (no point clouds) and print one line per result; with ground truth, "
                                 "Recall@1 and the reliable priors' errors at the end.");
  cmd->add_option("DIR", o.dir,
                  "KITTI layout (image_2/NNNNNN.png + calib.txt with P2 and Tr, optional poses.txt) or a TUM "
                  "RGB-D folder (rgb/*.png, optional groundtruth.txt; give the intrinsics)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--every", o.every, "Send every N-th image")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--top-k", o.top_k, "Candidates per result (0: the server's default)")->capture_default_str();
  cmd->add_option("--recall-radius-m", o.recall_radius_m, "A top-1 submap this close to the true position is a hit")
      ->capture_default_str();
  cmd->add_option("--fx", o.fx, "Focal length x, pixels (overrides calib.txt)");
  cmd->add_option("--fy", o.fy, "Focal length y, pixels");
  cmd->add_option("--cx", o.cx, "Principal point x, pixels");
  cmd->add_option("--cy", o.cy, "Principal point y, pixels");
}

void AddLocalize(CLI::App& app, LocalizeOptions& o) {
  auto* cmd = app.add_subcommand("localize",
                                 "Stream the scans of a folder over the Localize stream, as fast as the "
                                 "server answers (or at the recorded rate with --realtime), and print one "
                                 "line per result. With ground truth in DIR, print Recall@1 and the median "
                                 "pose error at the end.");
  cmd->add_option("DIR", o.dir,
                  "KITTI-layout folder (velodyne/NNNNNN.bin, optional poses.txt) or a folder of "
                  "PCD/PLY clouds with optional poses.txt / groundtruth.txt")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--every", o.every, "Send every N-th scan")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_flag("--realtime", o.realtime,
                "Send scans at their recorded rate (times.txt) instead of as fast as possible");
  cmd->add_option("--csv", o.csv, "Write one CSV row per result (sequence, submap, pose, timing) to this file");
  cmd->add_option("--scan-form", o.scan_form,
                  "How scans go on the wire: packed (voxel-downsampled, zstd-packed grid: the fastest for the "
                  "server to decode), draco (voxel-downsampled, Draco: about 10% smaller) or raw (full scans, "
                  "float32)")
      ->capture_default_str()
      ->check(CLI::IsMember({"packed", "draco", "raw"}));
  cmd->add_flag_callback("--raw", [&o] { o.scan_form = "raw"; }, "The same as --scan-form raw");
  cmd->add_option("--voxel-m", o.voxel_m, "Client-side downsampling voxel before packing (0: none)")
      ->capture_default_str();
  cmd->add_option("--top-k", o.top_k, "Candidates per result (0: the server's default)")->capture_default_str();
  cmd->add_option("--descriptor", o.descriptor,
                  "Retrieval descriptor: scan_context, retriever or fusion "
                  "(default: the server's)")
      ->check(CLI::IsMember({"scan_context", "retriever", "fusion"}));
  cmd->add_option("--platform", o.platform,
                  "Platform profile of the scans: car, robot or handheld (default: the server's); a scan that "
                  "breaks it is answered unreliable with the reason")
      ->check(CLI::IsMember(PlatformPresetNames()));
  cmd->add_option("--client-encode", o.encode_model,
                  "Encode each scan here with these learned weights "
                  "(models/cairn-learned.safetensors) and send only the latent "
                  "cloud, a few kB per scan")
      ->check(CLI::ExistingFile);
  cmd->add_option("--recall-radius-m", o.recall_radius_m, "A top-1 submap this close to the true position is a hit")
      ->capture_default_str();
}

void AddFetch(CLI::App& app, FetchOptions& o) {
  auto* cmd = app.add_subcommand("fetch",
                                 "Write the committed submaps intersecting a circle as PLY or PCD files "
                                 "(binary; map frame: double x y z, submap frame: float), one per submap, named by the "
                                 "submap id percent-encoded (every byte but [A-Za-z0-9_-] and a non-leading "
                                 "'.' as %XX: 's/a/b' -> s%2Fa%2Fb.ply).");
  cmd->add_option("--around", o.around, "Circle centre X,Y in the map frame, metres")->required();
  cmd->add_option("--radius", o.radius_m, "Circle radius, metres")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--out", o.out_dir, "Output folder (created if missing)")->required();
  cmd->add_option("--frame", o.frame,
                  "Frame of the written points: 'map' (default; points placed by the submap's origin, so the "
                  "files overlay each other) or 'submap' (as stored, in the submap's own frame)")
      ->capture_default_str()
      ->check(CLI::IsMember({"map", "submap"}));
  cmd->add_option("--format", o.format, "File format: ply (binary) or pcd (binary)")
      ->capture_default_str()
      ->check(CLI::IsMember({"ply", "pcd"}));
  cmd->add_option("--encoding", o.encoding,
                  "What to download: 'draco' (default; the exact stored geometry) or 'learned' (the latent "
                  "cloud, a fraction of the bytes, decoded here with --model; cropped to the server's "
                  "query radius, intensity 0)")
      ->capture_default_str()
      ->check(CLI::IsMember({"draco", "learned"}));
  cmd->add_option("--model", o.model,
                  "Learned weights for --encoding learned (the server's, e.g. "
                  "models/cairn-learned.safetensors)");
  cmd->add_option("--decode-grid", o.decode_grid,
                  "For --encoding learned: draw each 1 m cell with N x N points (default: the trained 8; 12 gives "
                  "a closer surface, README 'Compression')")
      ->check(CLI::Range(1, 32));
}

}  // namespace
}  // namespace cairn::cli

int main(int argc, char** argv) {
  using namespace cairn::cli;
  CLI::App app{
      "cairn: command-line client of cairn-server.\n"
      "Exit codes: 0 ok, 1 the server refused or failed the request, 2 bad arguments or input, "
      "3 server unreachable (UNAVAILABLE or DEADLINE_EXCEEDED)."};
  app.require_subcommand(1);
  GlobalOptions g;
  app.add_option("--server", g.server,
                 "cairn-server address HOST:PORT, or several servers of one map A:P,B:P (the next is used when "
                 "one goes away)")
      ->capture_default_str();
  app.add_option("--deadline-s", g.deadline_s, "Deadline per call (localize: plus 5 s per scan for the stream)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--tls-ca", g.tls_ca, "Talk TLS, trusting this PEM CA bundle");
  app.add_option("--cert", g.cert, "PEM client certificate (mutual TLS; with --key)");
  app.add_option("--key", g.key, "PEM private key of --cert");
  app.add_option("--tls-server-name", g.tls_server_name, "Name to verify in the server's certificate (TLS)");
  app.add_option("--token-file", g.token_file, "File holding the bearer token (else $CAIRN_TOKEN, else --token)");
  app.add_option("--token", g.token,
                 "Bearer token (visible to other local users: prefer --token-file or $CAIRN_TOKEN)");
  app.add_subcommand("sessions", "List the map's sessions");
  app.add_subcommand("info", "Show the map: sessions, submaps, extent, descriptor kinds, store size");
  double health_wait_s = 0;
  app.add_subcommand("health",
                     "Check the server's grpc.health.v1 status: exit 0 SERVING, 1 NOT_SERVING (index building or "
                     "shutting down), 3 unreachable")
      ->add_option("--wait-s", health_wait_s, "poll until SERVING for up to this long")
      ->check(CLI::NonNegativeNumber);
  IngestOptions ingest;
  LocalizeOptions localize;
  FetchOptions fetch;
  AddIngest(app, ingest);
  LocalizeImagesOptions localize_images;
  AddLocalize(app, localize);
  AddLocalizeImages(app, localize_images);
  AddFetch(app, fetch);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // prints help or the parse error
    return code == 0 ? kExitOk : kExitBadArgs;
  }
  if (!LoadSecurity(&g)) return kExitBadArgs;
  if (app.got_subcommand("sessions")) return RunSessions(g);
  if (app.got_subcommand("info")) return RunInfo(g);
  if (app.got_subcommand("health")) return RunHealth(g, health_wait_s);
  if (app.got_subcommand("ingest")) return RunIngest(g, ingest);
  if (app.got_subcommand("localize")) return RunLocalize(g, localize);
  if (app.got_subcommand("localize-images")) return RunLocalizeImages(g, localize_images);
  return RunFetch(g, fetch);
}
