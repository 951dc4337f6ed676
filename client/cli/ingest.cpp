// cairn ingest: submaps are built here, on the client, so only compressed
// submaps cross the link; the server stores them and computes descriptors.
#include <cinttypes>
#include <optional>

#include "api/convert.h"
#include "commands.h"
#include "common/progress.h"
#include "io/kitti.h"
#include "io/ply.h"

namespace cairn::cli {
namespace {

// Deterministic ids (the builder is deterministic), so a rerun re-sends the
// same submaps under the same ids and the server recognises them.
std::string SubmapId(const std::string& session, uint64_t sequence) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "/%06" PRIu64, sequence);
  return session + buf;
}

// model: also the submap's latent cloud, so the server stores it instead of
// encoding the submap itself, and the reference scan encoded as a query scan,
// so the server can describe it (retriever_scan) as it does for submaps it
// builds itself.
Result<v1::Submap> WireSubmap(const BuiltSubmap& b, const std::string& session, const DracoEncodeConfig& codec,
                              const LearnedModel* model) {
  v1::Submap s;
  s.set_id(SubmapId(session, b.sequence));
  s.set_session_id(session);
  *s.mutable_origin() = api::FromPose(b.origin);
  s.set_time_ns(b.time_ns);
  s.set_travel_yaw_rad(static_cast<float>(b.travel_yaw_rad));  // the builder saw the whole window
  auto geometry = api::DracoCloud(b.cloud, codec);
  if (!geometry) return MakeError("submap " + s.id() + ": " + geometry.error());
  *s.mutable_geometry() = std::move(geometry).value();
  if (model) {
    // From the geometry as the server will decode it: Draco moves points by
    // up to max_error_m, and the server checks the latent's cells against it.
    auto stored = DecodeDraco(s.geometry().draco().blob());
    if (!stored) return MakeError("submap " + s.id() + ": " + stored.error());
    auto latent = api::EncodeLatentSubmap(*model, *stored, static_cast<float>(b.travel_yaw_rad));
    if (!latent) return MakeError("submap " + s.id() + " latent cloud: " + latent.error());
    *s.add_learned_features() = std::move(latent).value();
  }
  if (model && b.reference_scan.size() > 0) {
    auto ref = api::EncodeLatentQuery(*model, b.reference_scan);
    if (!ref) return MakeError("submap " + s.id() + " reference scan: " + ref.error());
    *s.mutable_reference_scan_features() = std::move(ref).value();
  }
  return s;
}

// Sends built submaps in batches of `batch` submaps, one stream per batch,
// so an interruption loses at most one unacknowledged batch.
class BatchSender {
 public:
  BatchSender(client::Client& client, size_t batch) : client_(client), batch_(batch) {}
  grpc::Status Add(v1::Submap s) {
    pending_.push_back(std::move(s));
    return pending_.size() >= batch_ ? Flush() : grpc::Status::OK;
  }
  grpc::Status Flush() {
    if (pending_.empty()) return grpc::Status::OK;
    client::IngestReport report;
    auto st = client_.IngestSubmaps(pending_, &report);
    if (!st.ok()) return st;
    stored_ += report.stored_ids.size();
    present_ += report.already_present_ids.size();
    pending_.clear();
    return st;
  }
  size_t stored() const { return stored_; }
  size_t present() const { return present_; }

 private:
  client::Client& client_;
  size_t batch_;
  std::vector<v1::Submap> pending_;
  size_t stored_ = 0, present_ = 0;
};

int ReportIngestError(const GlobalOptions& g, const IngestOptions& o, const grpc::Status& st) {
  std::fprintf(stderr, "\n");
  const int code = ReportRpcError(g, "ingest", st);
  std::fprintf(stderr, "cairn ingest: acknowledged batches are stored; rerun the same command to resume session '%s'\n",
               o.session.c_str());
  return code;
}

}  // namespace

int RunIngest(const GlobalOptions& g, const IngestOptions& o) {
  auto folder = OpenScanFolder(o.dir, /*require_poses=*/true);
  if (!folder) return ReportBadInput(folder.error());
  std::optional<LearnedModel> model;
  if (!o.model.empty()) {
    auto m = LoadLearnedModel(o.model);
    if (!m) return ReportBadInput("--model: " + m.error());
    model = std::move(m).value();
  }
  client::ClientConfig cc = MakeClientConfig(g);
  cc.ingest_batch_submaps = o.batch_submaps;
  client::Client c(cc);

  v1::CreateSessionResponse created;
  const std::string name = o.name.empty() ? o.session : o.name;
  if (auto st = c.CreateSession(o.session, name, o.sensor, &created); !st.ok()) return ReportRpcError(g, "ingest", st);
  if (created.resumed())
    std::fprintf(stderr, "cairn ingest: resuming open session '%s'; submaps already stored are skipped\n",
                 o.session.c_str());

  auto platform = PlatformPreset(o.platform);
  if (!platform) return ReportBadInput("--platform: " + platform.error());
  SubmapBuilder builder(SubmapBuilderConfigFor(*platform, o.builder));
  BatchSender sender(c, o.batch_submaps);
  auto send_all = [&](const std::vector<BuiltSubmap>& built) -> Result<grpc::Status> {
    for (const auto& b : built) {
      auto s = WireSubmap(b, o.session, o.codec, model ? &*model : nullptr);
      if (!s) return MakeError(s.error());
      if (auto st = sender.Add(std::move(s).value()); !st.ok()) return st;
    }
    return grpc::Status::OK;
  };
  Progress progress("scans", folder->scan_paths.size());
  for (size_t i = 0; i < folder->scan_paths.size(); ++i) {
    auto scan = ReadPointCloud(folder->scan_paths[i]);
    if (!scan) return ReportBadInput(scan.error());
    auto sent = send_all(builder.Add(*scan, (*folder->poses)[i], static_cast<int64_t>(folder->times_s[i] * 1e9)));
    if (!sent) return ReportBadInput(sent.error());
    if (!sent->ok()) return ReportIngestError(g, o, *sent);
    progress.Update(i + 1);
  }
  // The last submaps wait for look-ahead scans that never come.
  auto sent = send_all(builder.Finish());
  if (!sent) return ReportBadInput(sent.error());
  if (!sent->ok()) return ReportIngestError(g, o, *sent);
  if (auto st = sender.Flush(); !st.ok()) return ReportIngestError(g, o, st);
  std::printf("session %s: %zu submaps stored, %zu already present\n", o.session.c_str(), sender.stored(),
              sender.present());
  if (o.leave_open) {
    std::printf("session %s left open (--no-commit); rerun without it to commit\n", o.session.c_str());
    return kExitOk;
  }
  v1::CommitSessionResponse commit;
  if (auto st = c.CommitSession(o.session, &commit); !st.ok()) return ReportRpcError(g, "ingest (commit)", st);
  std::printf("session %s committed: %llu submaps; %llu submaps queryable in the map\n", o.session.c_str(),
              static_cast<unsigned long long>(commit.submap_count()),
              static_cast<unsigned long long>(commit.indexed_submaps()));
  return kExitOk;
}

}  // namespace cairn::cli
