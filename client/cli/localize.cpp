// cairn localize: one scan in flight at a time on one Localize stream, so
// the printed round trip is the latency a vehicle would see for that scan.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <optional>
#include <map>
#include <set>
#include <thread>

#include "api/convert.h"
#include "commands.h"
#include "geometry/voxel.h"
#include "io/kitti.h"
#include "io/ply.h"

namespace cairn::cli {
namespace {

struct Outcome {
  size_t index = 0;  // scan index in the folder (also the sequence number sent)
  v1::LocalizationResult result;
  double rtt_ms = 0;
  std::optional<Pose> pose;  // the pose prior, when the server computed one
};

Result<v1::PointCloud> WireScan(const PointCloud& scan, const LocalizeOptions& o) {
  if (o.scan_form == "raw") return api::RawCloud(scan);
  const PointCloud cloud = o.voxel_m > 0 ? VoxelDownsample(scan, o.voxel_m) : scan;
  if (o.scan_form == "draco") {
    DracoEncodeConfig codec;
    codec.max_error_m = o.scan_max_error_m;
    return api::DracoCloud(cloud, codec);
  }
  PackedEncodeConfig codec;
  codec.max_error_m = o.scan_max_error_m;
  return api::PackedCloud(cloud, codec);
}

std::string TopSubmap(const v1::LocalizationResult& r) {
  return r.candidates_size() > 0 ? r.candidates(0).submap_id() : std::string("-");
}

void PrintLine(const Outcome& out) {
  const auto& r = out.result;
  if (r.error_code() != 0) {
    std::printf("seq %6llu  error %d: %s  rtt %.1f ms\n", static_cast<unsigned long long>(r.sequence()), r.error_code(),
                r.error_message().c_str(), out.rtt_ms);
    return;
  }
  const float score = r.candidates_size() > 0 ? r.candidates(0).verification_score() : 0.f;
  const auto& p = r.pose_prior();
  if (out.pose) {
    std::printf("seq %6llu  top %-20s score %.3f  reliable %-3s  x %9.2f y %9.2f yaw %7.1f deg  rtt %.1f ms\n",
                static_cast<unsigned long long>(r.sequence()), TopSubmap(r).c_str(), score, p.reliable() ? "yes" : "no",
                out.pose->translation().x(), out.pose->translation().y(), Yaw(*out.pose) * 180 / M_PI, out.rtt_ms);
  } else {
    std::printf("seq %6llu  top %-20s score %.3f  no pose%s%s  rtt %.1f ms\n",
                static_cast<unsigned long long>(r.sequence()), TopSubmap(r).c_str(), score,
                p.unreliable_reason().empty() ? "" : ": ", p.unreliable_reason().c_str(), out.rtt_ms);
  }
}

std::string CsvQuote(const std::string& s) {
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

void WriteCsvRow(std::ofstream& csv, const Outcome& out, double time_s) {
  const auto& r = out.result;
  const auto& p = r.pose_prior();
  const float score = r.candidates_size() > 0 ? r.candidates(0).verification_score() : 0.f;
  csv << r.sequence() << ',' << time_s << ',' << CsvQuote(TopSubmap(r)) << ',' << score << ',' << (out.pose ? 1 : 0)
      << ',' << (p.reliable() ? 1 : 0) << ',';
  if (out.pose)
    csv << out.pose->translation().x() << ',' << out.pose->translation().y() << ',' << out.pose->translation().z()
        << ',' << Yaw(*out.pose) << ',' << p.fitness();
  else
    csv << ",,,,";
  csv << ',' << out.rtt_ms << ',' << r.timing().server_total_ms() << ',' << r.error_code() << ','
      << CsvQuote(r.error_message()) << '\n';
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Recall@1 against ground truth: the top-1 submap's origin within the
// radius of the true position; the origins come from the server.
int PrintEvaluation(const GlobalOptions& g, client::Client& c, const std::vector<Outcome>& outcomes,
                    const std::vector<Pose>& truth, const LocalizeOptions& o) {
  std::set<std::string> ids;
  for (const auto& out : outcomes)
    if (out.result.candidates_size() > 0) ids.insert(out.result.candidates(0).submap_id());
  std::vector<v1::Submap> submaps;
  if (!ids.empty()) {
    if (auto st = c.GetSubmaps({ids.begin(), ids.end()}, &submaps); !st.ok())
      return ReportRpcError(g, "localize (submap origins)", st);
  }
  std::map<std::string, Eigen::Vector2d> origin;
  for (const auto& s : submaps) origin[s.id()] = {s.origin().translation_m().x(), s.origin().translation_m().y()};
  size_t hits = 0;
  std::vector<double> trans_err, yaw_err;
  for (const auto& out : outcomes) {
    const Pose& t = truth[out.index];
    auto it = origin.find(TopSubmap(out.result));
    if (it != origin.end() && (it->second - t.translation().head<2>()).norm() <= o.recall_radius_m) ++hits;
    if (!out.pose) continue;
    trans_err.push_back((out.pose->translation() - t.translation()).norm());
    yaw_err.push_back(std::abs(std::remainder(Yaw(*out.pose) - Yaw(t), 2 * M_PI)) * 180 / M_PI);
  }
  std::printf("Recall@1 (%.0f m): %.3f (%zu/%zu)\n", o.recall_radius_m,
              outcomes.empty() ? 0.0 : double(hits) / outcomes.size(), hits, outcomes.size());
  std::printf("median pose error: %.2f m, %.2f deg yaw (%zu poses)\n", Median(trans_err), Median(yaw_err),
              trans_err.size());
  return kExitOk;
}

}  // namespace

int RunLocalize(const GlobalOptions& g, const LocalizeOptions& o) {
  auto folder = OpenScanFolder(o.dir, /*require_poses=*/false);
  if (!folder) return ReportBadInput(folder.error());
  std::vector<size_t> indices;
  for (size_t i = 0; i < folder->scan_paths.size(); i += o.every) indices.push_back(i);

  // The stream's deadline covers the whole run, so it grows with the scans sent.
  client::ClientConfig cc = MakeClientConfig(g);
  cc.deadline += std::chrono::milliseconds(static_cast<int64_t>(o.per_scan_deadline_s * 1000 * indices.size()));
  client::Client c(cc);

  std::ofstream csv;
  if (!o.csv.empty()) {
    csv.open(o.csv);
    if (!csv) return ReportBadInput(o.csv + ": cannot open for writing");
    csv << "sequence,time_s,top_submap,score,pose_valid,reliable,x_m,y_m,z_m,yaw_rad,fitness,rtt_ms,server_ms,"
           "error_code,error_message\n";
  }

  std::optional<LearnedModel> model;
  if (!o.encode_model.empty()) {
    auto m = LoadLearnedModel(o.encode_model);
    if (!m) return ReportBadInput(m.error());
    model = std::move(m).value();
  }
  v1::DescriptorKind kind = v1::DESCRIPTOR_KIND_UNSPECIFIED;
  if (o.descriptor == "scan_context") kind = v1::DESCRIPTOR_KIND_SCAN_CONTEXT;
  if (o.descriptor == "retriever") kind = v1::DESCRIPTOR_KIND_RETRIEVER;
  if (o.descriptor == "fusion") kind = v1::DESCRIPTOR_KIND_FUSION;

  client::ResilientLocalize stream(c);  // reopens on the next server if this one goes away
  std::vector<Outcome> outcomes;
  double sent_bytes = 0, raw_bytes = 0;
  const auto replay_start = std::chrono::steady_clock::now();
  const double first_time_s = indices.empty() ? 0.0 : folder->times_s[indices.front()];
  for (size_t i : indices) {
    if (o.realtime)  // the scan's recorded offset from the first one sent
      std::this_thread::sleep_until(replay_start +
                                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                        std::chrono::duration<double>(folder->times_s[i] - first_time_s)));
    auto scan = ReadPointCloud(folder->scan_paths[i]);
    if (!scan) return ReportBadInput(scan.error());
    v1::Scan msg;
    msg.set_sequence(i);
    msg.set_time_ns(static_cast<int64_t>(folder->times_s[i] * 1e9));
    msg.set_top_k(o.top_k);
    msg.set_descriptor_kind(kind);
    msg.set_platform(o.platform);
    if (model) {
      auto latent = api::EncodeLatentQuery(*model, *scan);
      if (!latent) return ReportBadInput(folder->scan_paths[i] + ": " + latent.error());
      *msg.mutable_learned_features() = std::move(latent).value();
    } else {
      auto cloud = WireScan(*scan, o);
      if (!cloud) return ReportBadInput(folder->scan_paths[i] + ": " + cloud.error());
      *msg.mutable_cloud() = std::move(cloud).value();
    }
    sent_bytes += static_cast<double>(msg.ByteSizeLong());
    raw_bytes += static_cast<double>(api::kRawBytesPerPoint * scan->size());

    Outcome out;
    out.index = i;
    const auto t0 = std::chrono::steady_clock::now();
    if (auto st = stream.Localize(msg, &out.result); !st.ok()) return ReportRpcError(g, "localize", st);
    out.rtt_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (out.result.pose_prior().valid()) {
      auto pose = api::ToPose(out.result.pose_prior().pose(), "pose_prior.pose");
      if (pose) out.pose = *pose;
    }
    PrintLine(out);
    if (csv.is_open()) WriteCsvRow(csv, out, folder->times_s[i]);
    outcomes.push_back(std::move(out));
  }
  if (auto st = stream.Finish(); !st.ok()) return ReportRpcError(g, "localize", st);
  if (stream.reconnects() > 0)
    std::printf("the Localize stream was reopened %d times (a server went away)\n", stream.reconnects());
  if (!outcomes.empty())
    std::printf("sent %.1f kB per scan (%s); raw float32 xyz+intensity would be %.1f kB (%.0fx)\n",
                sent_bytes / outcomes.size() / 1e3,
                model ? "learned latent" : o.scan_form == "raw" ? "raw" : ("voxel + " + o.scan_form).c_str(),
                raw_bytes / outcomes.size() / 1e3, raw_bytes / std::max(1.0, sent_bytes));
  if (csv.is_open()) {
    csv.close();
    if (!csv) return ReportBadInput(o.csv + ": write failed");
  }
  if (folder->poses) return PrintEvaluation(g, c, outcomes, *folder->poses, o);
  return kExitOk;
}

}  // namespace cairn::cli
