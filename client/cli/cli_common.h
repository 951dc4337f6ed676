#pragma once
// Shared pieces of the `cairn` CLI: exit codes, mapping gRPC failures to
// messages a person can act on, and reading a KITTI-layout folder.
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "client/cairn_client.h"
#include "common/result.h"
#include "geometry/pose.h"

namespace cairn::cli {

// Exit codes: scripts branch on these, so they are part of the interface.
enum ExitCode : int {
  kExitOk = 0,
  kExitError = 1,        // the server refused or failed the request
  kExitBadArgs = 2,      // bad flags or unreadable / malformed input files
  kExitUnreachable = 3,  // UNAVAILABLE or DEADLINE_EXCEEDED: no answer in time
};

struct GlobalOptions {
  std::string server = "127.0.0.1:50051";
  double deadline_s = 60.0;  // per unary call and per whole stream
  // TLS and credentials: paths from the flags; the token from --token-file,
  // else $CAIRN_TOKEN, else --token (a flag shows in `ps`: prefer the others).
  std::string tls_ca, cert, key, tls_server_name, token_file, token;
  client::ClientConfig security;  // filled by LoadSecurity
};

// Reads the TLS files and the token into g->security; false (after
// printing why) when one cannot be read.
bool LoadSecurity(GlobalOptions* g);

client::ClientConfig MakeClientConfig(const GlobalOptions& g);

// Prints "cairn <what>: <reason>" (with a hint for unreachable servers) and
// returns the exit code for the status.
int ReportRpcError(const GlobalOptions& g, const std::string& what, const grpc::Status& st);
int ReportBadInput(const std::string& message);

// A KITTI-layout folder for the client: the scans, and the LiDAR poses when
// poses.txt is there (localization works without ground truth).
struct ScanFolder {
  std::vector<std::string> scan_paths;
  std::vector<double> times_s;
  std::optional<std::vector<Pose>> poses;
};
Result<ScanFolder> OpenScanFolder(const std::string& dir, bool require_poses);

}  // namespace cairn::cli
