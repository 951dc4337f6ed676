#include "localize/camera_localizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <set>

namespace cairn {

namespace {

double Ms(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// A covariance of [x y z, rotation] in a submap frame, expressed in the map
// frame the submap's origin rotates into.
Eigen::Matrix<double, 6, 6> ToMapFrame(const Eigen::Matrix<double, 6, 6>& cov, const Pose& origin) {
  Eigen::Matrix<double, 6, 6> r = Eigen::Matrix<double, 6, 6>::Zero();
  r.topLeftCorner<3, 3>() = origin.linear();
  r.bottomRightCorner<3, 3>() = origin.linear();
  return r * cov * r.transpose();
}

// Features lifted by the frame's own depth image; errors name images[i].
Result<AnchoredFeatures> LiftByDepth(const CameraFrame& frame, const ImageFeatures& f, const LiftConfig& config,
                                     size_t i) {
  auto d = DecodeDepthPng16(frame.depth_png16_mm);
  if (!d) return MakeError("images[" + std::to_string(i) + "]." + d.error());
  if (d->width != frame.camera.width || d->height != frame.camera.height)
    return MakeError("images[" + std::to_string(i) + "].depth_png16_mm: its size differs from the image's");
  return LiftFeaturesWithDepth(f, frame.camera, *d, config);
}

// The frame's learned descriptor: none without an image model, or for an
// image smaller than its thumbnail (the bag of words finds those). Errors
// name images[i].
Result<std::optional<Eigen::VectorXf>> LearnedDescriptor(const CameraFrame& frame, const PlaceConfig& config,
                                                         size_t i) {
  if (!config.image_model || !CanDescribe(*config.image_model, frame.camera.width, frame.camera.height))
    return std::optional<Eigen::VectorXf>();
  auto g = DescribeImage(*config.image_model, frame.image);
  if (!g) return MakeError("images[" + std::to_string(i) + "].image: " + g.error());
  return std::optional<Eigen::VectorXf>(std::move(g).value());
}

// The labels, in `index` (the bags' or the learned descriptors'), of the
// keyframes of these submaps; `count` is how many each has there.
template <typename Index>
std::vector<uint32_t> KeyframesOf(const PlaceMap& map, const std::vector<uint32_t>& submaps, const Index& index,
                                  int MapSubmap::*count) {
  std::vector<uint32_t> labels;
  for (uint32_t l : submaps)
    for (int k = 0; k < map.submap(l).*count; ++k)
      if (int64_t il = index.label(ImageBagId(map.submap(l).meta.id, k)); il >= 0) labels.push_back(static_cast<uint32_t>(il));
  return labels;
}

// Keyframe hits of `index`, nearest first, as submaps: each once, at its nearest keyframe.
template <typename Index>
std::vector<std::pair<uint32_t, float>> SubmapsOf(const PlaceMap& map, const std::vector<Neighbor>& hits,
                                                  const Index& index) {
  std::vector<std::pair<uint32_t, float>> out;
  std::set<int64_t> seen;
  for (const Neighbor& h : hits) {
    const int64_t label = map.label(SubmapOfImageBag(index.id(h.label)));
    if (label >= 0 && seen.insert(label).second) out.push_back({static_cast<uint32_t>(label), h.distance});
  }
  return out;
}

}  // namespace

const char* ToString(ImageRetrieval r) {
  switch (r) {
    case ImageRetrieval::kBow: return "bow";
    case ImageRetrieval::kGlobal: return "global";
    case ImageRetrieval::kFused: return "fused";
  }
  return "?";
}

Result<ImageRetrieval> ParseImageRetrieval(const std::string& name) {
  for (ImageRetrieval r : {ImageRetrieval::kBow, ImageRetrieval::kGlobal, ImageRetrieval::kFused})
    if (name == ToString(r)) return r;
  return MakeError("image retrieval '" + name + "': use bow, global or fused");
}

Result<SubmapDescriptors> ComputeImageDescriptors(const PointCloud& cloud, const std::vector<CameraFrame>& frames,
                                                  const PlaceConfig& config) {
  SubmapDescriptors out;
  if (frames.empty()) return out;
  AnchoredFeatures anchored;
  std::vector<SparseVector> bags;
  std::string globals;
  for (size_t i = 0; i < frames.size(); ++i) {
    auto f = ExtractImageFeatures(frames[i].image, frames[i].camera, config.image_features);
    if (!f) return MakeError("images[" + std::to_string(i) + "]." + f.error());
    // A keyframe with its own depth image is lifted by it, else by the submap's points.
    Result<AnchoredFeatures> a = frames[i].depth_png16_mm.empty()
                                     ? Result<AnchoredFeatures>(LiftFeatures(*f, frames[i].camera, cloud, config.lift))
                                     : LiftByDepth(frames[i], *f, config.lift, i);
    if (!a) return MakeError(a.error());
    Append(anchored, *a);
    if (config.vocabulary) bags.push_back(BagOfWords(*config.vocabulary, f->descriptors));
    auto g = LearnedDescriptor(frames[i], config, i);
    if (!g) return MakeError(g.error());
    if (*g) globals += SerializeDescriptorVector({std::move(**g), config.image_model->fingerprint});
  }
  if (!globals.empty()) out.descriptors[kImageGlobalKind] = std::move(globals);
  out.local_features[kImageFeaturesKind] = SerializeAnchoredFeatures(anchored);
  if (config.vocabulary) {
    auto blob = SerializeSparseVectors(bags, config.vocabulary->fingerprint);
    if (!blob) return MakeError(blob.error());
    out.descriptors[kImageBowKind] = std::move(blob).value();
  }
  return out;
}

Result<ImageQueryFeatures> ComputeImageQueryFeatures(const std::vector<CameraFrame>& frames, const PlaceConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!config.vocabulary) return MakeError("this server has no visual vocabulary: camera queries need one (--vocabulary)");
  if (frames.empty()) return MakeError("images: a camera query needs at least one image");
  ImageQueryFeatures q;
  std::vector<OrbDescriptor> all;
  for (size_t i = 0; i < frames.size(); ++i) {
    auto f = ExtractImageFeatures(frames[i].image, frames[i].camera, config.image_features);
    if (!f) return MakeError("images[" + std::to_string(i) + "]." + f.error());
    all.insert(all.end(), f->descriptors.begin(), f->descriptors.end());
    AnchoredFeatures lifted;
    if (!frames[i].depth_png16_mm.empty()) {
      auto l = LiftByDepth(frames[i], *f, config.lift, i);
      if (!l) return MakeError(l.error());
      lifted = std::move(l).value();
    }
    q.lifted_from_depth.push_back(!frames[i].depth_png16_mm.empty());
    q.lifted.push_back(std::move(lifted));
    q.images.push_back(std::move(f).value());
    q.cameras.push_back(frames[i].camera);
    auto g = LearnedDescriptor(frames[i], config, i);
    if (!g) return MakeError(g.error());
    if (*g) q.global.push_back(std::move(**g));
  }
  q.bow = BagOfWords(*config.vocabulary, all);
  q.ms = Ms(t0);
  return q;
}

Result<LocalizationResult> LocalizeImages(const PlaceMap& map, const ImageQueryFeatures& query,
                                          const QueryOptions& options, const CameraLocalizerConfig& config) {
  if (map.image_index().size() == 0) return MakeError("no submap of this map has camera keyframes to match images against");
  if (!(config.fusion_k > 0)) return MakeError("camera localizer: fusion_k must be > 0");
  if (!query.bow.index.empty() && query.bow.index.back() >= static_cast<uint32_t>(map.image_index().dim()))
    return MakeError("the query's bag of words has another vocabulary");
  LocalizationResult result;
  auto t0 = std::chrono::steady_clock::now();
  const size_t top_k = options.top_k > 0 ? options.top_k : 25;
  const size_t k = std::max(config.shortlist, top_k);
  std::vector<uint32_t> near;  // with an approximate position: the submaps around it
  if (options.approx_position)
    near = map.Near(options.approx_position->x(), options.approx_position->y(), options.approx_radius_m);
  const size_t keyframes_k = 3 * k;  // a submap has one or two keyframes
  const bool use_global = config.retrieval != ImageRetrieval::kBow && !query.global.empty() &&
                          map.image_global_index().size() > 0 &&
                          query.global.front().size() == map.image_global_index().dim();
  // Submaps whose keyframes lack learned descriptors are found by their
  // bags only: the learned ranking alone would never return them.
  const bool use_bow = config.retrieval != ImageRetrieval::kGlobal || !use_global || map.stale_image_global() > 0;
  std::vector<std::pair<uint32_t, float>> by_bow, by_global;  // submap label, distance; nearest first
  if (use_bow) {
    const InvertedIndex& index = map.image_index();
    by_bow = SubmapsOf(map,
                       options.approx_position
                           ? index.SearchAmong(query.bow, keyframes_k, KeyframesOf(map, near, index, &MapSubmap::image_bags))
                           : index.Search(query.bow, keyframes_k),
                       index);
  }
  if (use_global) {
    const DescriptorIndex& index = map.image_global_index();
    const std::vector<uint32_t> among =
        options.approx_position ? KeyframesOf(map, near, index, &MapSubmap::image_globals) : std::vector<uint32_t>{};
    std::vector<Neighbor> hits;  // of every query image
    for (const Eigen::VectorXf& g : query.global) {
      auto h = options.approx_position ? index.SearchAmong(g, keyframes_k, among) : index.SearchExact(g, keyframes_k);
      hits.insert(hits.end(), h.begin(), h.end());
    }
    std::stable_sort(hits.begin(), hits.end(), [](const Neighbor& a, const Neighbor& b) { return a.distance < b.distance; });
    by_global = SubmapsOf(map, hits, index);
  }
  // One list of submaps: either ranking alone, or both fused by reciprocal rank.
  std::vector<std::pair<uint32_t, float>> order;  // label, descriptor distance shown
  if (!use_global) {
    order = std::move(by_bow);
  } else if (!use_bow) {
    order = std::move(by_global);
  } else {
    std::map<uint32_t, double> score;
    std::map<uint32_t, float> shown;  // the learned distance, else the bag's (both squared L2 of unit vectors)
    for (const auto* ranking : {&by_bow, &by_global})
      for (size_t r = 0; r < ranking->size(); ++r) {
        score[(*ranking)[r].first] += 1.0 / (config.fusion_k + static_cast<double>(r));
        shown[(*ranking)[r].first] = (*ranking)[r].second;
      }
    std::vector<std::pair<uint32_t, double>> fused(score.begin(), score.end());
    // Highest fused score first; ties by label, so the order is deterministic.
    std::stable_sort(fused.begin(), fused.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
    for (const auto& [label, sc] : fused) order.push_back({label, shown[label]});
  }
  result.times.retrieval_ms = Ms(t0);
  struct Scored {
    Candidate c;
    CameraPose pose;
    size_t image = 0;
    int depth_inliers = -1;  // -1: the query has no depth
  };
  std::vector<Scored> scored;
  for (const auto& [label, distance] : order) {
    if (scored.size() >= k) break;
    const MapSubmap& s = map.submap(label);
    Scored sc;
    sc.c.label = label;
    sc.c.submap_id = s.meta.id;
    sc.c.session_id = s.meta.session_id;
    sc.c.descriptor_distance = distance;
    sc.c.scan_context_distance = -1.f;
    scored.push_back(std::move(sc));
  }

  // PnP against the best few: inliers decide between them.
  t0 = std::chrono::steady_clock::now();
  const size_t verify = std::min(config.verify, scored.size());
  for (size_t i = 0; i < verify; ++i) {
    const MapSubmap& s = map.submap(scored[i].c.label);
    if (!s.image_features) continue;
    std::vector<std::pair<int, int>> matches;  // of the image kept, reused by the 3D check
    for (size_t im = 0; im < query.images.size(); ++im) {
      auto m = MatchFeatures(query.images[im].descriptors, s.image_features->descriptors, config.pose.match);
      CameraPose p = EstimateCameraPose(query.images[im], *s.image_features, query.cameras[im], m, config.pose);
      const bool better = p.found != scored[i].pose.found ? p.found : p.inliers > scored[i].pose.inliers;
      if (im == 0 || better) {
        scored[i].pose = std::move(p);
        scored[i].image = im;
        matches = std::move(m);
      }
    }
    scored[i].c.verification_score = static_cast<float>(scored[i].pose.found ? scored[i].pose.inliers : 0);
    // With depth, the matches must also keep their lengths in 3D: a
    // look-alike facade can fit a PnP pose, rarely the same distances.
    const AnchoredFeatures& lifted = query.lifted[scored[i].image];
    if (!query.lifted_from_depth[scored[i].image]) continue;
    scored[i].depth_inliers = 0;  // a depth image that anchors nothing confirms nothing
    if (lifted.size() >= 3) {
      std::vector<int> lifted_of(query.images[scored[i].image].size(), -1);
      for (size_t k = 0; k < lifted.size(); ++k) lifted_of[lifted.keypoint[k]] = static_cast<int>(k);
      std::vector<Correspondence> corr;
      for (auto [qi, mi] : matches)
        if (lifted_of[qi] >= 0) corr.push_back({lifted_of[qi], mi, 0.f});
      const Verification v =
          VerifyCorrespondences(lifted.points, s.image_features->points, std::move(corr), config.depth_verification);
      scored[i].depth_inliers = static_cast<int>(v.inliers.size());
    }
    scored[i].c.verification_score =
        std::min(scored[i].c.verification_score, static_cast<float>(scored[i].depth_inliers));
  }
  result.times.verification_ms = Ms(t0);
  result.trigger_fired = verify > 0;
  result.reranked = verify > 0;
  const float strong = static_cast<float>(config.rerank_min_inliers);
  std::stable_sort(scored.begin(), scored.begin() + static_cast<long>(verify), [&](const Scored& a, const Scored& b) {
    const bool sa = a.c.verification_score >= strong, sb = b.c.verification_score >= strong;
    if (sa != sb) return sa;
    return sa && a.c.verification_score > b.c.verification_score;  // the weak keep the retrieval order
  });
  for (size_t i = 0; i < scored.size() && i < top_k; ++i) {
    scored[i].c.rank = static_cast<int>(i);
    result.candidates.push_back(scored[i].c);
  }
  if (scored.empty()) return result;

  // The prior from the best verified candidate.
  t0 = std::chrono::steady_clock::now();
  const Scored& best = scored.front();
  PosePrior& prior = result.prior;
  prior.submap_id = best.c.submap_id;
  prior.inliers = best.pose.inliers;
  const Pose origin = map.submap(best.c.label).meta.origin;
  if (best.pose.found) {
    prior.valid = true;
    prior.pose = origin * best.pose.sensor_in_frame;
    prior.covariance = options.platform.covariance_scale * ToMapFrame(best.pose.covariance, origin);
    prior.covariance = 0.5 * (prior.covariance + prior.covariance.transpose());
    prior.fitness = best.pose.matches > 0 ? static_cast<double>(best.pose.inliers) / best.pose.matches : 0.0;
    prior.rmse_m = 0;  // image residuals are in pixels: see rmse_px of the pose
  }
  std::string reason = CameraPoseUnreliableReason(best.pose, config.reliability);
  if (reason.empty() && best.depth_inliers >= 0 && best.depth_inliers < config.min_depth_inliers)
    reason = "depth_disagrees";
  if (reason.empty() && (prior.pose.translation() - origin.translation()).head<2>().norm() > options.platform.max_prior_offset_m)
    reason = "prior_far_from_submap";
  if (reason.empty())
    for (size_t i = 1; i < verify; ++i) {
      const Scored& o = scored[i];
      if (!o.pose.found || o.pose.inliers < config.ambiguity_ratio * best.pose.inliers) continue;
      const Pose oo = map.submap(o.c.label).meta.origin;
      const Pose other = oo * o.pose.sensor_in_frame;
      if ((oo.translation() - origin.translation()).head<2>().norm() > config.place_radius_m &&
          (other.translation() - prior.pose.translation()).norm() > config.distinct_m) {
        reason = "ambiguous_place";
        break;
      }
    }
  if (reason.empty())
    for (size_t i = 1; i < verify; ++i) {
      const Scored& o = scored[i];
      if (!o.pose.found || o.pose.inliers < config.consistency_min_inliers) continue;
      const Pose oo = map.submap(o.c.label).meta.origin;
      if ((oo.translation() - origin.translation()).head<2>().norm() > config.place_radius_m) continue;
      const Pose other = oo * o.pose.sensor_in_frame;
      if ((other.translation() - prior.pose.translation()).norm() > config.consistent_m ||
          RotationAngle(other, prior.pose) * 180.0 / M_PI > config.consistent_deg) {
        reason = "inconsistent_keyframes";
        break;
      }
    }
  prior.reliable = reason.empty();
  prior.reason = reason;
  result.times.pose_ms = Ms(t0);
  result.times.descriptor_ms = query.ms;
  return result;
}

void FuseCamera(LocalizationResult& lidar, const LocalizationResult& camera, double distinct_m, double distinct_deg) {
  if (!camera.prior.reliable) return;
  if (lidar.prior.reliable) {
    const bool agree = (lidar.prior.pose.translation() - camera.prior.pose.translation()).norm() <= distinct_m &&
                       RotationAngle(lidar.prior.pose, camera.prior.pose) * 180.0 / M_PI <= distinct_deg;
    if (!agree) {
      lidar.prior.reliable = false;
      lidar.prior.reason = "camera_disagrees";
    }
    return;
  }
  lidar.prior = camera.prior;
  const std::string& id = camera.prior.submap_id;
  auto it = std::find_if(lidar.candidates.begin(), lidar.candidates.end(),
                         [&](const Candidate& c) { return c.submap_id == id; });
  Candidate top;
  if (it != lidar.candidates.end()) {
    top = *it;
    lidar.candidates.erase(it);
  } else {
    top = camera.candidates.front();
  }
  lidar.candidates.insert(lidar.candidates.begin(), top);
  for (size_t i = 0; i < lidar.candidates.size(); ++i) lidar.candidates[i].rank = static_cast<int>(i);
  lidar.reranked = true;
}

}  // namespace cairn
