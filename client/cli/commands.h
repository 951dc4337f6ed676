#pragma once
// The subcommands of `cairn`. Each takes its options as a struct with the
// defaults the --help text shows, and returns an ExitCode.
#include <string>

#include "cli_common.h"
#include "codec/draco_codec.h"
#include "map/submap_builder.h"

namespace cairn::cli {

int RunSessions(const GlobalOptions& g);
int RunInfo(const GlobalOptions& g);

struct IngestOptions {
  std::string dir;
  std::string session;  // session id (also its name unless --name)
  std::string name;
  std::string sensor = "unknown";
  bool leave_open = false;   // --no-commit: do not commit (ingest a session in parts)
  size_t batch_submaps = 8;  // submaps per ingest stream; each acknowledged batch is durable
  std::string model;         // learned weights: also send each submap's reference scan encoded
  std::string platform = "car";  // what carried the sensor: the builder drops its near returns
  SubmapBuilderConfig builder;
  DracoEncodeConfig codec;
};
int RunIngest(const GlobalOptions& g, const IngestOptions& o);

struct LocalizeOptions {
  std::string dir;
  size_t every = 1;      // send every N-th scan
  std::string csv;       // empty: no CSV
  // packed: voxel + EncodePacked (decodes fastest); draco: voxel + Draco
  // (smallest); raw: the full scan as float32.
  std::string scan_form = "packed";
  float voxel_m = 0.2f;  // client-side downsampling before packing (0: none)
  double scan_max_error_m = 0.01;
  uint32_t top_k = 0;  // 0: the server's default
  double recall_radius_m = 25.0;
  double per_scan_deadline_s = 5.0;  // added to --deadline-s per scan for the whole stream
  bool realtime = false;             // send each scan at its recorded time (times.txt) instead of as fast as possible
  std::string descriptor;            // scan_context, retriever, fusion; empty: the server's default
  std::string platform;              // scan.platform; empty: the server's default_platform
  std::string encode_model;          // client-side encoding: send the learned latent of each scan instead of points
};
int RunLocalize(const GlobalOptions& g, const LocalizeOptions& o);

struct LocalizeImagesOptions {
  std::string dir;   // KITTI image_2/ + calib.txt, or TUM rgb/
  size_t every = 1;
  uint32_t top_k = 0;
  double recall_radius_m = 25.0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // > 0: override the folder's calibration
};
int RunLocalizeImages(const GlobalOptions& g, const LocalizeImagesOptions& o);

struct FetchOptions {
  std::string around;  // "X,Y" in the map frame, metres
  double radius_m = 50.0;
  std::string out_dir;
  std::string frame = "map";       // "map": placed by the submap origin; "submap": as stored
  std::string format = "ply";      // "ply" or "pcd"
  std::string encoding = "draco";  // "draco" (exact) or "learned" (the latent cloud, decoded here)
  std::string model;               // the learned weights, for --encoding learned
  int decode_grid = 0;             // points per cell = decode_grid^2; 0: the trained fold
};
int RunFetch(const GlobalOptions& g, const FetchOptions& o);

}  // namespace cairn::cli
