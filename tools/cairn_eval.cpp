// cairn-eval: builds a map from database sessions, queries it with other
// sessions through the same Localize() the server runs, and reports place
// recognition and pose-prior metrics, clean and under the robustness
// protocol, as JSON: the report <benchmark>.json and the curve data
// <benchmark>-curves.json that tools/plot_eval.py turns into PNG figures.
//
//   cairn-eval --benchmark NAME --database DIR [--database DIR] --query DIR [--query DIR] --out OUTDIR
//   cairn-eval --benchmark NAME --map map.db --query DIR --out OUTDIR     (a saved map)
#include <CLI/CLI.hpp>
#include <cstdio>
#include <algorithm>
#include <filesystem>
#include <map>
#include <optional>
#include <set>

#include "common/allocator.h"
#include "common/progress.h"
#include "eval/metrics.h"
#include "eval/perturb.h"
#include "eval/report.h"
#include "camera/vocabulary.h"
#include "image_feature_options.h"
#include "io/kitti.h"
#include "io/text.h"
#include "learned/learned_model.h"
#include "localize/camera_localizer.h"
#include "localize/localizer.h"
#include "localize/stream_check.h"
#include "ingest/ingest.h"

namespace fs = std::filesystem;
using namespace cairn;

namespace {

struct Args {
  std::string benchmark = "custom", out = "eval-out", map;
  std::vector<std::string> databases, queries;
  std::vector<std::string> conditions = {"clean", "yaw30", "yaw180", "down50", "down80", "outliers256"};
  std::vector<std::string> variants = {"none", "always", "trigger"};
  std::vector<std::string> descriptors = {"scan_context"};
  std::string learned_model;
  std::string platform = "car";  // of the database and the queries
  PlatformProfile profile;
  double query_every_m = 10.0;
  size_t max_queries = 0;
  bool quick = false;
  SubmapBuilderConfig builder;
  LocalizerConfig localizer;
  double covariance_scale = 1.0;
  PlaceConfig place;
  std::string dump_candidates;
  std::string dump_descriptors;
  std::string dump_priors;
  // Camera rows: sessions' image_2/ keyframes go into the map, and queries
  // send their image (camera-only) or image and scan (LiDAR checked by the camera).
  bool camera = false;
  std::string vocabulary;
  std::string image_model;
  std::string camera_retrieval = "global";
  CameraLocalizerConfig camera_localizer;
};

struct QueryScan {
  std::string path;
  std::string image;  // image_2/ file of the scan ("" without a camera)
  Pose pose;
  int session = 0;
  int64_t time_ns = 0;  // the scan's time in its session (times.txt)
};

struct Outcome {  // one query, one condition, one variant
  std::vector<int> ranked;
  double similarity = 0;
  bool fired = false;
  PosePrior prior;
  Pose truth;
  StageTimes times;
  int session = 0;
  int64_t time_ns = 0;
};

int Fail(const std::string& msg) {
  std::fprintf(stderr, "cairn-eval: %s\n", msg.c_str());
  return 2;
}

Result<RerankMode> ParseVariant(const std::string& v) {
  if (v == "none") return RerankMode::kNever;
  if (v == "always") return RerankMode::kAlways;
  if (v == "trigger") return RerankMode::kTrigger;
  return MakeError("unknown variant '" + v + "' (none, always, trigger)");
}

// --dump-descriptors: raw little-endian float32 rows (numpy: fromfile, reshape).
//   PREFIX-submaps.f32: x, y, z, retriever[D], retriever_scan[D] (zeros when absent), one row per submap label;
//   PREFIX-queries.f32: condition, query, session, true x, true y, yaw hypothesis, retriever[D] (QueryDescriptorRows).
Status WriteSubmapDescriptors(const PlaceMap& map, size_t dim, const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return MakeError("cannot write --dump-descriptors file " + path);
  std::vector<float> row(3 + 2 * dim);
  for (uint32_t l = 0; l < map.size(); ++l) {
    const MapSubmap& s = map.submap(l);
    std::fill(row.begin(), row.end(), 0.f);
    for (int i = 0; i < 3; ++i) row[i] = static_cast<float>(s.meta.origin.translation()[i]);
    if (static_cast<size_t>(s.retriever.size()) == dim) std::copy_n(s.retriever.data(), dim, row.begin() + 3);
    if (static_cast<size_t>(s.retriever_scan.size()) == dim)
      std::copy_n(s.retriever_scan.data(), dim, row.begin() + 3 + dim);
    std::fwrite(row.data(), sizeof(float), row.size(), f);
  }
  return std::fclose(f) == 0 ? Status::Ok() : MakeError("writing --dump-descriptors file " + path + " failed");
}

void QueryDescriptorRows(FILE* f, size_t condition, size_t query, int session, const Pose& truth,
                         const std::vector<Eigen::VectorXf>& retriever) {
  for (size_t y = 0; y < retriever.size(); ++y) {
    std::vector<float> row = {static_cast<float>(condition),
                              static_cast<float>(query),
                              static_cast<float>(session),
                              static_cast<float>(truth.translation().x()),
                              static_cast<float>(truth.translation().y()),
                              static_cast<float>(y)};
    row.insert(row.end(), retriever[y].data(), retriever[y].data() + retriever[y].size());
    std::fwrite(row.data(), sizeof(float), row.size(), f);
  }
}

// The image file of scan i in a session folder's `sub` (image_2/), "" when there is none.
std::string ImageOf(const std::string& dir, size_t i, const std::string& sub = "image_2") {
  for (const char* ext : {".png", ".jpg"}) {
    char name[32];
    std::snprintf(name, sizeof name, "%06zu%s", i, ext);
    const fs::path p = fs::path(dir) / sub / name;
    if (fs::exists(p)) return p.string();
  }
  return "";
}

constexpr size_t kNone = static_cast<size_t>(-1);
// The scan nearest to i (within 4) that has an image: sessions may render
// their camera at every Nth scan only (cairn-sim --camera-every).
size_t NearestImage(const std::string& dir, size_t i, size_t n, const std::string& sub = "image_2") {
  for (size_t d = 0; d <= 4; ++d) {
    if (i + d < n && !ImageOf(dir, i + d, sub).empty()) return i + d;
    if (d <= i && !ImageOf(dir, i - d, sub).empty()) return i - d;
  }
  return kNone;
}

// The session's colour camera (calib.txt P2 and Tr) at the size of its images.
Result<PinholeCamera> SessionCamera(const std::string& dir, const std::string& image,
                                    const std::string& calib = "calib.txt") {
  auto k = ReadKittiCamera((fs::path(dir) / calib).string());
  if (!k) return MakeError(k.error());
  auto bytes = ReadFileBytes(image);
  if (!bytes) return MakeError(bytes.error());
  auto size = EncodedImageSize(*bytes);
  if (!size) return MakeError(image + ": " + size.error());
  PinholeCamera c;
  c.width = size->x();
  c.height = size->y();
  c.fx = k->fx;
  c.fy = k->fy;
  c.cx = k->cx;
  c.cy = k->cy;
  c.camera_in_sensor = k->camera_in_lidar;
  return c;
}

// Scans one every `every_m` metres of travel.
std::vector<QueryScan> SelectQueries(const KittiSequence& seq, double every_m, int session) {
  std::vector<QueryScan> out;
  double travel = 0, next = 0;
  for (size_t i = 0; i < seq.scan_paths.size(); ++i) {
    if (i > 0) travel += (seq.lidar_poses[i].translation() - seq.lidar_poses[i - 1].translation()).norm();
    if (travel + 1e-9 >= next) {
      out.push_back({seq.scan_paths[i], "", seq.lidar_poses[i], session,
                     i < seq.times_s.size() ? static_cast<int64_t>(seq.times_s[i] * 1e9) : 0});
      next = travel + every_m;
    }
  }
  return out;
}

Status BuildMap(const Args& a, MapStore& store, const PlaceConfig& place) {
  for (size_t d = 0; d < a.databases.size(); ++d) {
    auto seq = OpenKittiSequence(a.databases[d]);
    if (!seq) return MakeError(seq.error());
    const std::string session = "db" + std::to_string(d);
    if (auto s = store.CreateSession({session, a.databases[d], "eval"}); !s) return MakeError(s.error());
    SubmapBuilder builder(a.builder);
    std::vector<SubmapRecord> batch;
    // Keyframes: the image of each submap's reference scan (found by its time).
    std::map<int64_t, size_t> scan_of_time;
    // Keyframe cameras: image_2/ (calib.txt), and image_rear/ (calib_rear.txt) where a session has one.
    std::vector<std::pair<std::string, PinholeCamera>> cameras;
    if (a.camera) {
      for (size_t i = 0; i < seq->scan_paths.size(); ++i) scan_of_time[static_cast<int64_t>(seq->times_s[i] * 1e9)] = i;
      for (const auto& [sub, calib] : {std::pair<std::string, std::string>{"image_2", "calib.txt"}, {"image_rear", "calib_rear.txt"}}) {
        const std::string first = ImageOf(a.databases[d], 0, sub);
        if (first.empty()) continue;
        auto c = SessionCamera(a.databases[d], first, calib);
        if (!c) return MakeError(c.error());
        cameras.emplace_back(sub, *c);
      }
      if (cameras.empty()) return MakeError(a.databases[d] + ": --camera needs image_2/ (cairn-sim generate --camera)");
    }
    auto take = [&](std::vector<BuiltSubmap> built) -> Status {
      for (const auto& b : built) {
        std::vector<CameraFrame> frames;
        if (auto it = scan_of_time.find(b.time_ns); it != scan_of_time.end())
          for (const auto& [sub, camera] : cameras)
            if (const size_t j = NearestImage(a.databases[d], it->second, seq->scan_paths.size(), sub); j != kNone) {
              // The keyframe's camera placed in the submap frame (the image may be of a neighbouring scan).
              PinholeCamera cam = camera;
              cam.camera_in_sensor = b.origin.inverse() * seq->lidar_poses[j] * camera.camera_in_sensor;
              auto bytes = ReadFileBytes(ImageOf(a.databases[d], j, sub));
              if (!bytes) return MakeError(bytes.error());
              frames.push_back({std::move(bytes).value(), "", cam});
            }
        auto rec = MakeSubmapRecord(b, session, {}, &place, &frames);
        if (!rec) return MakeError(rec.error());
        batch.push_back(std::move(rec).value());
      }
      if (batch.size() >= 16) {
        if (auto put = store.PutSubmaps(batch); !put) return MakeError(put.error());
        batch.clear();
      }
      return Status::Ok();
    };
    Progress progress("map " + session + " scans", seq->scan_paths.size());
    for (size_t i = 0; i < seq->scan_paths.size(); ++i) {
      auto scan = ReadKittiBin(seq->scan_paths[i]);
      if (!scan) return MakeError(scan.error());
      if (auto st = take(builder.Add(*scan, seq->lidar_poses[i], static_cast<int64_t>(seq->times_s[i] * 1e9))); !st)
        return st;
      progress.Update(i + 1);
    }
    if (auto st = take(builder.Finish()); !st) return st;
    if (!batch.empty())
      if (auto put = store.PutSubmaps(batch); !put) return MakeError(put.error());
    if (auto st = store.CommitSession(session); !st) return st;
  }
  return Status::Ok();
}

// NEES of a prior in its covariance's parametrisation (eval::Nees).
double Nees(const PosePrior& p, const Pose& truth) { return eval::Nees(p.pose, p.covariance, truth); }
using eval::kNeesBound95;

// Plot data of one variant under one threshold and condition. A query
// without a reliable prior counts as rejected, whatever its top-1.
eval::CurveSet MakeCurveSet(const eval::RetrievalMetrics& m, const std::vector<eval::QueryOutcome>& classified,
                            const std::vector<Outcome>& outs) {
  eval::CurveSet set;
  set.pr_curve = m.pr_curve;
  set.recall_at_n = m.recall_at_n;
  for (size_t i = 0; i < outs.size(); ++i) {
    const auto outcome = !outs[i].prior.reliable        ? eval::RouteOutcome::kRejected
                         : classified[i].top1_correct() ? eval::RouteOutcome::kCorrect
                                                        : eval::RouteOutcome::kWrong;
    set.queries.push_back({outs[i].truth.translation().head<2>(), outcome});
  }
  return set;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app{"cairn-eval: place recognition and pose prior evaluation"};
  app.add_option("--benchmark", a.benchmark, "name written into the report")->capture_default_str();
  app.add_option("--database", a.databases, "KITTI-layout session folder(s) the map is built from");
  app.add_option("--map", a.map, "store file: reused when it exists, otherwise built from --database and kept");
  app.add_option("--query", a.queries, "KITTI-layout query session folder(s)")->required();
  app.add_option("--out", a.out, "output folder for <benchmark>.json and <benchmark>-curves.json")
      ->capture_default_str();
  app.add_option("--query-every-m", a.query_every_m, "one query per this many metres of travel")->capture_default_str();
  app.add_option("--max-queries", a.max_queries, "cap per query session (0: all)");
  app.add_option("--conditions", a.conditions, "robustness conditions")->delimiter(',')->capture_default_str();
  app.add_option("--variants", a.variants, "rerank variants: none, always, trigger")->delimiter(',');
  app.add_option("--covariance-scale", a.covariance_scale, "pose covariance inflation")->capture_default_str();
  app.add_option("--spectral-threshold", a.localizer.spectral.length_threshold_m, "d_thr of spectral verification, m")
      ->capture_default_str();
  app.add_option("--trigger-margin", a.localizer.trigger.margin,
                 "rerank score by which another place must beat the top-1's for the trigger to fire")
      ->capture_default_str();
  app.add_option("--trigger-separation", a.localizer.trigger.min_separation,
                 "the trigger fires only for a place whose spectral score is this many times the top-k's median")
      ->capture_default_str();
  app.add_option("--trigger-correspondences", a.localizer.trigger.correspondences, "correspondences the trigger scores")
      ->capture_default_str();
  app.add_option("--retriever-yaws", a.place.retriever_query.yaw_hypotheses,
                 "yaw hypotheses a query is described at (0: the model's)")
      ->capture_default_str();
  app.add_option("--retriever-tokens", a.place.retriever_query.max_tokens, "tokens of a query (0: the model's)")
      ->capture_default_str();
  app.add_option("--fpfh-radius", a.place.fpfh.feature_radius_m, "FPFH radius, m (map rebuild)")->capture_default_str();
  app.add_option("--keypoint-voxel", a.place.fpfh.keypoint_voxel_m, "keypoint voxel, m (map rebuild)")
      ->capture_default_str();
  app.add_option("--max-keypoints", a.place.fpfh.max_keypoints, "keypoints per cloud (map rebuild)")
      ->capture_default_str();
  app.add_option("--descriptor-weight", a.localizer.descriptor_weight, "rerank: weight of the descriptor distance")
      ->capture_default_str();
  app.add_option("--top-k", a.localizer.top_k, "candidates kept per query (and verified, with a rerank)")
      ->capture_default_str();
  app.add_option("--shortlist", a.localizer.shortlist, "ring-key neighbours ranked by the full distance")
      ->capture_default_str();
  app.add_option("--descriptors", a.descriptors, "retrieval descriptors: scan_context, retriever, fusion")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--learned-model", a.learned_model, "weights of the learned path (models/cairn-learned.safetensors)");
  app.add_option("--fusion-weight", a.localizer.fusion_weight, "fusion: weight of the Retriever distance")
      ->capture_default_str();
  app.add_option("--dump-candidates", a.dump_candidates, "CSV of every candidate (analysis of rerank scores)");
  app.add_option("--dump-descriptors", a.dump_descriptors,
                 "PREFIX: writes the Retriever descriptors of the map and of every query, raw float32 rows, to "
                 "PREFIX-submaps.f32 (x, y, z, submap's, reference scan's) and PREFIX-queries.f32 (condition, query, "
                 "session, true x, y, yaw hypothesis, descriptor): training/whitening_probe.py reads them");
  app.add_option("--platform", a.platform,
                 "platform profile of the sessions (car, robot, handheld): near-return radius at ingest, the "
                 "queries' profile checks and the stream check's limits")
      ->capture_default_str();
  app.add_option("--dump-priors", a.dump_priors,
                 "CSV of every pose prior: flags, errors against the truth, fitness, NEES (analysis of honesty)");
  app.add_flag("--camera", a.camera,
               "camera rows: database sessions' image_2/ keyframes go into the map; adds the variants image "
               "(camera-only queries) and <descriptor>+camera (the LiDAR answer checked by the camera); clean only");
  app.add_option("--vocabulary", a.vocabulary, "visual vocabulary for --camera (models/cairn-vocab.safetensors)");
  app.add_option("--image-model", a.image_model,
                 "learned image descriptor for --camera (models/cairn-image.safetensors; a map built without it "
                 "retrieves by the bag of words)");
  app.add_option("--camera-retrieval", a.camera_retrieval, "camera keyframe retrieval: bow, global or fused")
      ->capture_default_str();
  app.add_option("--camera-fusion-k", a.camera_localizer.fusion_k, "reciprocal rank fusion constant")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 1000.0));
  app.add_option("--camera-covariance-scale", a.camera_localizer.pose.covariance_scale,
                 "camera pose covariance inflation")
      ->capture_default_str();
  app.add_option("--camera-verify", a.camera_localizer.verify, "camera candidates verified by PnP")
      ->capture_default_str();
  app.add_option("--camera-reprojection-px", a.camera_localizer.pose.reprojection_px, "PnP inlier threshold, px")
      ->capture_default_str();
  app.add_option("--camera-ratio", a.camera_localizer.pose.match.ratio, "ORB match ratio test")->capture_default_str();
  app.add_option("--camera-rerank-min-inliers", a.camera_localizer.rerank_min_inliers,
                 "PnP inliers a candidate needs to move ahead of the bag-of-words order")
      ->capture_default_str();
  app.add_option("--camera-min-inliers", a.camera_localizer.reliability.min_inliers, "inliers a reliable prior needs")
      ->capture_default_str();
  tools::AddImageFeatureOptions(app, a.place.image_features, "camera-",
                                ", keyframes and queries (map rebuild; the vocabulary must match)");
  app.add_option("--camera-lift-window", a.place.lift.window_px,
                 "radius of the window a keyframe's keypoint takes its depth from, px (map rebuild)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--camera-consistency-min-inliers", a.camera_localizer.consistency_min_inliers,
                 "inliers another keyframe of the same place needs for its pose to be checked against the prior's "
                 "(a large number: no check)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app.add_option("--camera-consistent-m", a.camera_localizer.consistent_m,
                 "how far that pose may lie from the prior's, m")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 100.0));
  app.add_option("--camera-min-inlier-ratio", a.camera_localizer.reliability.min_inlier_ratio,
                 "share of the matches a reliable prior's inliers must be")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--quick", a.quick, "short run for tests: clean and yaw180 only, at most 20 queries per session");
  size_t keep_freed_mb = AllocatorConfig{}.keep_freed_mb;
  app.add_option("--keep-freed-mb", keep_freed_mb, "freed memory kept for reuse, as cairn-server (0: the C library's default)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (auto why = ConfigureAllocator({keep_freed_mb}); !why.empty()) std::fprintf(stderr, "keep-freed-mb: %s\n", why.c_str());
  if (auto pp = PlatformPreset(a.platform); pp) {
    a.profile = *pp;
    a.builder = SubmapBuilderConfigFor(a.profile, a.builder);
  } else {
    return Fail(pp.error());
  }
  if (a.quick) {
    a.conditions = {"clean", "yaw180"};
    if (a.max_queries == 0 || a.max_queries > 20) a.max_queries = 20;
  }
  if (a.camera) {
    if (a.vocabulary.empty()) return Fail("--camera needs --vocabulary models/cairn-vocab.safetensors");
    auto v = LoadVocabulary(a.vocabulary);
    if (!v) return Fail(v.error());
    a.place.vocabulary = std::make_shared<const Vocabulary>(std::move(v).value());
    if (!a.image_model.empty()) {
      auto m = LoadImageDescriptorModel(a.image_model);
      if (!m) return Fail(m.error());
      a.place.image_model = std::make_shared<const ImageDescriptorModel>(std::move(m).value());
    }
    auto r = ParseImageRetrieval(a.camera_retrieval);
    if (!r) return Fail("--camera-retrieval: " + r.error());
    a.camera_localizer.retrieval = *r;
    // LiDAR perturbations have no camera counterpart: camera rows are clean only.
    a.conditions = {"clean"};
  }
  std::vector<eval::Perturbation> conditions;
  for (const auto& c : a.conditions) {
    auto p = eval::PerturbationByName(c);
    if (!p) return Fail(p.error());
    conditions.push_back(*p);
  }
  // Variants: every descriptor with every rerank mode.
  enum class Camera { kNone, kOnly, kChecks };
  struct Variant {
    DescriptorKind descriptor;
    RerankMode rerank;
    std::string name;
    Camera camera = Camera::kNone;
  };
  std::vector<Variant> variants;
  for (const auto& d : a.descriptors) {
    auto k = ParseDescriptorKind(d);
    if (!k) return Fail(k.error());
    for (const auto& v : a.variants) {
      auto m = ParseVariant(v);
      if (!m) return Fail(m.error());
      variants.push_back({*k, *m, a.descriptors.size() == 1 && d == "scan_context" ? v : d + "/" + v});
    }
  }
  if (a.camera) {
    const size_t lidar = variants.size();
    for (size_t i = 0; i < lidar; ++i)
      variants.push_back({variants[i].descriptor, variants[i].rerank, variants[i].name + "+camera", Camera::kChecks});
    variants.push_back({DescriptorKind::kImage, RerankMode::kAlways, "image", Camera::kOnly});
  }
  bool need_retriever = false;
  for (const auto& v : variants)
    need_retriever |= v.descriptor != DescriptorKind::kScanContext && v.descriptor != DescriptorKind::kImage;
  if (!a.learned_model.empty()) {
    auto m = LoadLearnedModel(a.learned_model);
    if (!m) return Fail(m.error());
    a.place.learned = std::make_shared<const LearnedModel>(std::move(m).value());
  } else if (need_retriever) {
    return Fail("--descriptors retriever/fusion need --learned-model models/cairn-learned.safetensors");
  }
  fs::create_directories(a.out);
  a.localizer.pose.covariance_scale = a.covariance_scale;

  // Map: reuse a saved one or build it through the ingest path.
  const PlaceConfig place = a.place;
  std::string map_path = a.map.empty() ? (fs::path(a.out) / (a.benchmark + "-map.db")).string() : a.map;
  const bool reuse = !a.map.empty() && fs::exists(a.map);
  if (!reuse) {
    if (a.databases.empty()) return Fail("give --database folders, or --map with an existing store");
    for (const char* ext : {"", "-wal", "-shm"}) fs::remove(map_path + ext);
  }
  auto store = OpenSqliteStore({map_path, /*durable=*/false});
  if (!store) return Fail(store.error());
  if (!reuse)
    if (auto st = BuildMap(a, **store, place); !st) return Fail(st.error());
  auto map = LoadPlaceMap(**store, place);
  if (!map) return Fail(map.error());
  if ((*map)->size() == 0) return Fail("the map has no submaps");
  // A reused map built with other weights would be searched without its
  // Retriever entries: every learned row would measure the wrong thing.
  if ((*map)->stale_learned() > 0)
    return Fail(map_path + " was built with other learned weights (" + std::to_string((*map)->stale_learned()) +
                " submaps' descriptors are stale); remove it or give another --map");
  // Likewise a map whose keyframes were described by other image weights.
  if (a.place.image_model && (*map)->stale_image_global() > 0)
    return Fail(map_path + " has " + std::to_string((*map)->stale_image_global()) +
                " submaps with keyframes but no learned image descriptors of --image-model; remove it or give "
                "another --map");
  std::vector<Eigen::Vector3d> db_positions;
  for (uint32_t l = 0; l < (*map)->size(); ++l) db_positions.push_back((*map)->submap(l).meta.origin.translation());
  auto summary = (**store).Summary();
  FILE* dump_q = nullptr;
  if (!a.dump_descriptors.empty()) {
    if (!a.place.learned) return Fail("--dump-descriptors needs --learned-model");
    const size_t dim = static_cast<size_t>(a.place.learned->config.out);
    if (auto st = WriteSubmapDescriptors(**map, dim, a.dump_descriptors + "-submaps.f32"); !st) return Fail(st.error());
    dump_q = std::fopen((a.dump_descriptors + "-queries.f32").c_str(), "wb");
    if (!dump_q) return Fail("cannot write --dump-descriptors file " + a.dump_descriptors + "-queries.f32");
  }

  // Queries.
  std::vector<QueryScan> queries;
  std::vector<PinholeCamera> query_cameras;  // per query session, with --camera
  for (size_t q = 0; q < a.queries.size(); ++q) {
    auto seq = OpenKittiSequence(a.queries[q]);
    if (!seq) return Fail(seq.error());
    auto sel = SelectQueries(*seq, a.query_every_m, static_cast<int>(q));
    if (a.camera) {
      for (auto& qs : sel) {
        const size_t i = std::find(seq->scan_paths.begin(), seq->scan_paths.end(), qs.path) - seq->scan_paths.begin();
        const size_t j = NearestImage(a.queries[q], i, seq->scan_paths.size());
        if (j == kNone) return Fail(a.queries[q] + ": --camera needs image_2/ near every query scan");
        // The query moves to the scan with the image: scan, image and truth stay one moment.
        qs = {seq->scan_paths[j], ImageOf(a.queries[q], j), seq->lidar_poses[j], static_cast<int>(q),
              j < seq->times_s.size() ? static_cast<int64_t>(seq->times_s[j] * 1e9) : 0};
      }
      auto c = SessionCamera(a.queries[q], sel.front().image);
      if (!c) return Fail(c.error());
      query_cameras.push_back(*c);
    }
    if (a.max_queries && sel.size() > a.max_queries) {  // evenly spread
      std::vector<QueryScan> thin;
      for (size_t i = 0; i < a.max_queries; ++i) thin.push_back(sel[i * sel.size() / a.max_queries]);
      sel = std::move(thin);
    }
    queries.insert(queries.end(), sel.begin(), sel.end());
  }
  std::fprintf(stderr, "cairn-eval: %zu submaps, %zu queries, %zu conditions, %zu variants\n", (*map)->size(),
               queries.size(), conditions.size(), variants.size());

  // outcomes[condition][variant][query]
  std::vector<std::vector<std::vector<Outcome>>> outcomes(conditions.size(),
                                                          std::vector<std::vector<Outcome>>(variants.size()));
  std::vector<double> descriptor_ms;
  Progress progress("queries", conditions.size() * queries.size());
  size_t done = 0;
  FILE* dump = a.dump_candidates.empty() ? nullptr : std::fopen(a.dump_candidates.c_str(), "w");
  if (dump)
    std::fprintf(dump,
                 "condition,variant,query,rank,label,descriptor_distance,verification,distance_m,"
                 "scan_context_distance,retriever_distance,x,y,query_keypoints\n");
  FILE* dump_p = a.dump_priors.empty() ? nullptr : std::fopen(a.dump_priors.c_str(), "w");
  if (!a.dump_priors.empty() && !dump_p) return Fail("cannot write --dump-priors file " + a.dump_priors);
  if (dump_p)
    std::fprintf(dump_p,
                 "condition,variant,query,session,valid,reliable,error_m,error_deg,top1_distance_m,fitness,rmse_m,"
                 "inliers,sigma_m,sigma_deg,nees,reason\n");
  for (size_t c = 0; c < conditions.size(); ++c) {
    for (size_t qi = 0; qi < queries.size(); ++qi) {
      auto scan = ReadKittiBin(queries[qi].path);
      if (!scan) return Fail(scan.error());
      const auto pert = eval::Perturb(*scan, conditions[c], 0x5eed0000ull * (c + 1) + qi);
      const Pose truth = queries[qi].pose * pert.applied.inverse();
      const auto t0 = std::chrono::steady_clock::now();
      auto qf = ComputeQueryFeatures(pert.cloud, place, true, need_retriever, a.profile);
      if (!qf) return Fail(qf.error());
      const double dms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (c == 0) descriptor_ms.push_back(dms);
      if (dump_q) QueryDescriptorRows(dump_q, c, qi, queries[qi].session, truth, qf->retriever);
      std::optional<LocalizationResult> camera;
      QueryOptions qo;
      qo.platform = a.profile;
      if (a.camera) {
        auto bytes = ReadFileBytes(queries[qi].image);
        if (!bytes) return Fail(bytes.error());
        const std::vector<CameraFrame> frames = {{std::move(bytes).value(), "", query_cameras[queries[qi].session]}};
        auto iq = ComputeImageQueryFeatures(frames, place);
        if (!iq) return Fail(queries[qi].image + ": " + iq.error());
        auto cr = LocalizeImages(**map, *iq, qo, a.camera_localizer);
        if (!cr) return Fail(cr.error());
        camera = std::move(cr).value();
      }
      for (size_t v = 0; v < variants.size(); ++v) {
        LocalizerConfig lc = a.localizer;
        lc.rerank = variants[v].rerank;
        lc.descriptor = variants[v].descriptor;
        Result<LocalizationResult> r = MakeError("no result");
        if (variants[v].camera == Camera::kOnly) {
          r = *camera;
        } else {
          r = LocalizeFeatures(**map, *qf, qo, lc);
          if (r && variants[v].camera == Camera::kChecks) {
            FuseCamera(*r, *camera);
            r->times.verification_ms += camera->times.total_ms();
          }
        }
        if (!r) return Fail(r.error());
        Outcome o;
        for (const auto& cand : r->candidates) {
          o.ranked.push_back(static_cast<int>(cand.label));
          if (dump)
            std::fprintf(dump, "%s,%s,%zu,%d,%u,%.5f,%.5f,%.3f,%.5f,%.5f,%.2f,%.2f,%zu\n", conditions[c].name.c_str(),
                         variants[v].name.c_str(), qi, cand.rank, cand.label, cand.descriptor_distance,
                         cand.verification_score, (db_positions[cand.label] - truth.translation()).head<2>().norm(),
                         cand.scan_context_distance, cand.retriever_distance, db_positions[cand.label].x(),
                         db_positions[cand.label].y(), qf->features.size());
        }
        if (!r->candidates.empty())
          o.similarity = variants[v].rerank == RerankMode::kNever
                             ? 1.0 - r->candidates[0].descriptor_distance
                             : std::clamp<double>(r->candidates[0].verification_score, 0, 1);
        o.fired = r->trigger_fired;
        o.prior = r->prior;
        o.truth = truth;
        o.times = r->times;
        if (variants[v].camera != Camera::kOnly) o.times.descriptor_ms = dms;
        o.session = queries[qi].session;
        o.time_ns = queries[qi].time_ns;
        if (dump_p) {
          const auto e = eval::ComputePoseError(o.prior.pose, truth);
          const double top1 = o.ranked.empty() ? NAN : (db_positions[o.ranked[0]] - truth.translation()).head<2>().norm();
          std::string reason = o.prior.reason;
          std::replace(reason.begin(), reason.end(), ',', ';');
          std::fprintf(dump_p, "%s,%s,%zu,%d,%d,%d,%.3f,%.3f,%.2f,%.4f,%.4f,%d,%.4f,%.4f,%.2f,%s\n",
                       conditions[c].name.c_str(), variants[v].name.c_str(), qi, o.session, o.prior.valid,
                       o.prior.reliable, e.translation_m, e.rotation_deg, top1, o.prior.fitness, o.prior.rmse_m,
                       o.prior.inliers, std::sqrt(o.prior.covariance.topLeftCorner<3, 3>().trace()),
                       std::sqrt(o.prior.covariance.bottomRightCorner<3, 3>().trace()) * 180 / M_PI,
                       o.prior.valid ? Nees(o.prior, truth) : NAN, reason.c_str());
        }
        outcomes[c][v].push_back(std::move(o));
      }
      progress.Update(++done);
    }
  }

  if (dump) std::fclose(dump);
  if (dump_q) std::fclose(dump_q);
  if (dump_p) std::fclose(dump_p);
  // Metrics.
  std::vector<eval::VariantReport> reports;
  eval::EvalCurves curves;
  curves.benchmark = a.benchmark;
  for (const auto& p : db_positions) curves.database.push_back(p.head<2>());
  std::printf("\n%s: %zu submaps, %zu queries\n", a.benchmark.c_str(), (*map)->size(), queries.size());
  std::printf(
      "| variant | threshold | condition | R@1 | R@5 | R@10 | R@1%% | maxF1 | EP | AwC-FT | pose m (med/p95) | pose "
      "deg (med/p95) | trigger | reliable | reliable wrong | NEES in bound |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (size_t v = 0; v < variants.size(); ++v) {
    eval::VariantReport rep;
    rep.benchmark = a.benchmark;
    rep.descriptor = ToString(variants[v].descriptor);
    rep.rerank = ToString(variants[v].rerank);
    const std::string vname = variants[v].name;
    rep.database_size = static_cast<int64_t>((*map)->size());
    rep.queries = static_cast<int64_t>(queries.size());
    for (double thr : {25.0, 4.0}) {
      const std::string tname = thr == 25.0 ? "25m" : "4m";
      for (size_t c = 0; c < conditions.size(); ++c) {
        const auto& outs = outcomes[c][v];
        std::vector<eval::Query> qs;
        for (const auto& o : outs) qs.push_back({o.truth.translation(), o.ranked, o.similarity});
        auto classified = eval::ClassifyQueries(qs, db_positions, {thr});
        if (!classified) return Fail(classified.error());
        const auto m = eval::EvaluateRetrieval(*classified, db_positions.size());
        eval::ConditionMetrics cm;
        auto at = [&](int n) {
          return m.recall_at_n.recall.size() >= static_cast<size_t>(n) ? m.recall_at_n.recall[n - 1] : NAN;
        };
        cm.recall_at_1 = at(1);
        cm.recall_at_5 = at(5);
        cm.recall_at_10 = at(10);
        cm.recall_at_1pct = m.recall_at_1pct;
        cm.max_f1 = m.max_f1;
        cm.extended_precision = m.extended_precision;
        std::vector<std::vector<eval::QueryOutcome>> per_session(a.queries.size());
        for (size_t i = 0; i < outs.size(); ++i) per_session[outs[i].session].push_back((*classified)[i]);
        auto awc = eval::NormalizedAwcFt(per_session);
        cm.awc_ft = awc.ok() ? *awc : NAN;
        std::vector<eval::PoseError> errs;
        size_t fired = 0;
        for (size_t i = 0; i < outs.size(); ++i) {
          fired += outs[i].fired;
          if ((*classified)[i].top1_correct() && outs[i].prior.valid)
            errs.push_back(eval::ComputePoseError(outs[i].prior.pose, outs[i].truth));
        }
        auto pe = eval::SummarizePoseErrors(errs);
        cm.pose_error_m_median = pe.ok() ? pe->translation_median_m : NAN;
        cm.pose_error_deg_median = pe.ok() ? pe->rotation_median_deg : NAN;
        cm.pose_error_m_p95 = pe.ok() ? pe->translation_p95_m : NAN;
        cm.pose_error_deg_p95 = pe.ok() ? pe->rotation_p95_deg : NAN;
        cm.trigger_ratio = outs.empty() ? 0 : static_cast<double>(fired) / outs.size();
        // Honesty of the priors, whatever the retrieval threshold: a reliable
        // prior must be right to 1 m / 5 degrees, and its covariance must cover its error.
        size_t reliable = 0, reliable_wrong = 0, right = 0, within = 0;
        for (const auto& o : outs) {
          if (!o.prior.reliable) continue;
          ++reliable;
          const auto e = eval::ComputePoseError(o.prior.pose, o.truth);
          if (e.translation_m > 1.0 || e.rotation_deg > 5.0) {
            ++reliable_wrong;
          } else {
            ++right;
            within += Nees(o.prior, o.truth) <= kNeesBound95;
          }
        }
        cm.reliable_ratio = outs.empty() ? 0 : static_cast<double>(reliable) / outs.size();
        cm.reliable_wrong_ratio = reliable ? static_cast<double>(reliable_wrong) / reliable : NAN;
        cm.nees_within_bound = right ? static_cast<double>(within) / right : NAN;
        size_t fine = 0, medium = 0, coarse = 0, wrong5 = 0;
        std::vector<double> rel_m, rel_deg;
        for (const auto& o : outs) {
          if (!o.prior.valid) continue;
          const auto e = eval::ComputePoseError(o.prior.pose, o.truth);
          fine += e.translation_m <= 0.25 && e.rotation_deg <= 2;
          medium += e.translation_m <= 0.5 && e.rotation_deg <= 5;
          coarse += e.translation_m <= 5 && e.rotation_deg <= 10;
          if (!o.prior.reliable) continue;
          rel_m.push_back(e.translation_m);
          rel_deg.push_back(e.rotation_deg);
          wrong5 += e.translation_m > 5;
        }
        const double nq = outs.empty() ? NAN : static_cast<double>(outs.size());
        cm.pose_success_fine = fine / nq;
        cm.pose_success_medium = medium / nq;
        cm.pose_success_coarse = coarse / nq;
        auto rm = eval::Percentile(rel_m, 50), rd = eval::Percentile(rel_deg, 50);
        cm.reliable_error_m_median = rm.ok() ? *rm : NAN;
        cm.reliable_error_deg_median = rd.ok() ? *rd : NAN;
        cm.reliable_wrong_5m_ratio = reliable ? static_cast<double>(wrong5) / reliable : NAN;
        rep.results[tname][conditions[c].name] = cm;
        std::printf(
            "| %s | %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f / %.3f | %.2f / %.2f | %.2f | %.3f | "
            "%.3f | %.3f |\n",
            vname.c_str(), tname.c_str(), conditions[c].name.c_str(), cm.recall_at_1, cm.recall_at_5, cm.recall_at_10,
            cm.recall_at_1pct, cm.max_f1, cm.extended_precision, cm.awc_ft, cm.pose_error_m_median, cm.pose_error_m_p95,
            cm.pose_error_deg_median, cm.pose_error_deg_p95, cm.trigger_ratio, cm.reliable_ratio,
            cm.reliable_wrong_ratio, cm.nees_within_bound);
        eval::CurveSet set = MakeCurveSet(m, *classified, outs);
        set.variant = vname;
        set.descriptor = rep.descriptor;
        set.rerank = rep.rerank;
        set.match_threshold = tname;
        set.condition = conditions[c].name;
        curves.curves.push_back(std::move(set));
      }
    }
    // Latency over the clean condition.
    std::vector<double> total, ret, verif, pose;
    for (const auto& o : outcomes[0][v]) {
      total.push_back(o.times.total_ms());
      ret.push_back(o.times.retrieval_ms);
      verif.push_back(o.times.verification_ms);
      pose.push_back(o.times.pose_ms);
    }
    auto pct = [](const std::vector<double>& x) {
      auto s = eval::SummarizeLatency(x);
      return s.ok() ? eval::LatencyPercentiles{s->p50, s->p95, s->p99} : eval::LatencyPercentiles{};
    };
    rep.latency_ms = pct(total);
    rep.stage_latency_ms["descriptor"] = pct(descriptor_ms);
    rep.stage_latency_ms["retrieval"] = pct(ret);
    rep.stage_latency_ms["verification"] = pct(verif);
    rep.stage_latency_ms["pose"] = pct(pose);
    rep.index_memory_bytes =
        static_cast<int64_t>((*map)->ring_index().MemoryBytes() + (*map)->retriever_index().MemoryBytes() +
                             (*map)->retriever_scan_index().MemoryBytes());
    if (summary.ok() && summary->submaps)
      rep.bytes_per_submap =
          static_cast<double>(summary->geometry_bytes + summary->descriptor_bytes + summary->local_feature_bytes) /
          summary->submaps;
    for (const auto& [cname, cm] : rep.results["25m"])
      std::printf(
          "| %s | pose success | %s: (0.25 m, 2 deg) %.3f, (0.5 m, 5 deg) %.3f, (5 m, 10 deg) %.3f; reliable priors: "
          "median %.3f m / %.2f deg, %.3f off by more than 5 m |\n",
          vname.c_str(), cname.c_str(), cm.pose_success_fine, cm.pose_success_medium, cm.pose_success_coarse,
          cm.reliable_error_m_median, cm.reliable_error_deg_median, cm.reliable_wrong_5m_ratio);
    std::printf(
        "| %s | latency ms p50/p95/p99 | %.1f / %.1f / %.1f (descriptor %.1f, retrieval %.2f, verification %.1f, pose "
        "%.1f at p50) |\n",
        vname.c_str(), rep.latency_ms.p50, rep.latency_ms.p95, rep.latency_ms.p99,
        rep.stage_latency_ms["descriptor"].p50, rep.stage_latency_ms["retrieval"].p50,
        rep.stage_latency_ms["verification"].p50, rep.stage_latency_ms["pose"].p50);
    // Covariance consistency: mean NEES of reliable priors on correct
    // retrievals (6 for an honest 6-DoF covariance; chi2(6) 95% bound 12.59).
    {
      std::vector<eval::Query> qs;
      for (const auto& o : outcomes[0][v]) qs.push_back({o.truth.translation(), o.ranked, o.similarity});
      auto cl = eval::ClassifyQueries(qs, db_positions, {25.0});
      double sum = 0;
      size_t n = 0, within = 0, reliable = 0;
      std::vector<double> all;
      for (size_t i = 0; cl.ok() && i < qs.size(); ++i) {
        const auto& o = outcomes[0][v][i];
        reliable += o.prior.reliable;
        if (!(*cl)[i].top1_correct() || !o.prior.reliable) continue;
        const double e = Nees(o.prior, o.truth);
        sum += e;
        all.push_back(e);
        ++n;
        within += e <= kNeesBound95;
      }
      auto med = eval::Percentile(all, 50);
      std::printf(
          "| %s | pose prior | reliable %.2f of queries; over the reliable ones whose top-1 is within 25 m (wrong "
          "priors included; the table's NEES column counts right ones only): NEES median %.2f (ideal 5.35), mean "
          "%.1f (ideal 6), within chi2(6) 95%%: %.2f (ideal 0.95), n=%zu |\n",
          vname.c_str(), qs.empty() ? 0.0 : double(reliable) / qs.size(), med.ok() ? *med : NAN, n ? sum / n : NAN,
          n ? double(within) / n : NAN, n);
      // Stream mode: each query session replayed in order through the
      // stream check a Localize stream applies (the sessions' times).
      {
        size_t wrong_before = 0, wrong_after = 0, reliable_before = 0, reliable_after = 0, agreeing = 0;
        for (size_t sess = 0; sess < a.queries.size(); ++sess) {
          StreamTrack track;
          for (const auto& o : outcomes[0][v]) {
            if (static_cast<size_t>(o.session) != sess) continue;
            PosePrior p = o.prior;
            const auto e = eval::ComputePoseError(p.pose, o.truth);
            const bool wrong = e.translation_m > 1.0 || e.rotation_deg > 5.0;
            reliable_before += p.reliable;
            wrong_before += p.reliable && wrong;
            const StreamVerdict sv = CheckStream(&track, o.time_ns, a.profile, &p);
            reliable_after += p.reliable;
            wrong_after += p.reliable && wrong;
            agreeing += sv.consistent;
          }
        }
        std::printf(
            "| %s | stream check (clean, sessions in order) | reliable priors %zu -> %zu, wrong reliable %zu -> %zu; "
            "%zu answers agreed with their stream |\n",
            vname.c_str(), reliable_before, reliable_after, wrong_before, wrong_after, agreeing);
      }
      // Clean Recall@1 (25 m) per query session, and where the wrong top-1
      // answers lie: a neighbouring stretch, or another street that looks alike.
      std::vector<size_t> correct(a.queries.size()), judged(a.queries.size());
      size_t wrong_near = 0, wrong_far = 0;
      for (size_t i = 0; cl.ok() && i < qs.size(); ++i) {
        const auto& o = outcomes[0][v][i];
        if (!(*cl)[i].has_true_match) continue;  // Recall counts queries with a true match only
        ++judged[o.session];
        if ((*cl)[i].top1_correct()) {
          ++correct[o.session];
        } else if (!o.ranked.empty()) {
          const double d = (db_positions[o.ranked[0]] - o.truth.translation()).head<2>().norm();
          ++(d < 100.0 ? wrong_near : wrong_far);
        }
      }
      std::string per;
      for (size_t q = 0; q < a.queries.size(); ++q) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "%s%s %.3f (%zu/%zu)", per.empty() ? "" : ", ",
                      fs::path(a.queries[q]).filename().c_str(), judged[q] ? double(correct[q]) / judged[q] : NAN,
                      correct[q], judged[q]);
        per += buf;
      }
      std::printf("| %s | clean R@1 (25 m) per query session | %s; wrong top-1: %zu within 100 m, %zu beyond |\n",
                  vname.c_str(), per.c_str(), wrong_near, wrong_far);
    }
    reports.push_back(std::move(rep));
  }
  std::printf("index memory %lld bytes, %.0f bytes stored per submap\n",
              static_cast<long long>(reports.front().index_memory_bytes), reports.front().bytes_per_submap);
  const std::string json = (fs::path(a.out) / (a.benchmark + ".json")).string();
  if (auto st = eval::WriteReport(reports, json); !st) return Fail(st.error());
  std::printf("report: %s\n", json.c_str());
  const std::string curves_path = (fs::path(a.out) / (a.benchmark + "-curves.json")).string();
  if (auto st = eval::WriteCurves(curves, curves_path); !st) return Fail(st.error());
  std::printf("curves: %s (figures: tools/plot_eval.py %s)\n", curves_path.c_str(), a.out.c_str());
  return 0;
}
