#include "localize/localizer.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "geometry/ground.h"
#include "geometry/voxel.h"
#include "learned/learned_model.h"
#include "registration/umeyama.h"

namespace cairn {
namespace {

double Ms(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

Pose YawPose(double yaw) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return p;
}

// Whether two poses differ by more than the distinct bounds.
bool Distinct(const Pose& a, const Pose& b, const PosePriorConfig& c) {
  return (a.translation() - b.translation()).norm() > c.distinct_m ||
         RotationAngle(a, b) * 180.0 / M_PI > c.distinct_deg;
}

std::string Fixed2(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

// The weakest constrained direction of a GICP Hessian against its strongest,
// rotations scaled by length_m so metres and radians compare.
double ConstraintRatio(const Eigen::Matrix<double, 6, 6>& h, double length_m) {
  Eigen::Matrix<double, 6, 1> s;
  s << length_m, length_m, length_m, 1, 1, 1;
  const Eigen::Matrix<double, 6, 6> hs = s.asDiagonal().inverse() * h * s.asDiagonal().inverse();
  const Eigen::Matrix<double, 6, 1> ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(hs).eigenvalues();
  return ev(5) > 0 ? std::max(0.0, ev(0)) / ev(5) : 0.0;
}

// The Scan Context yaw turned by `turn`, relating the leveled frames:
// sensor -> leveled -> submap.
Pose ScanContextStart(const QueryFeatures& q, const Candidate& cand, double turn = 0.0) {
  Pose s = YawPose(cand.yaw_rad + turn);
  s.linear() = s.linear() * q.leveling;
  return s;
}

// The starts of a registration against the top-1: the inlier
// correspondences (weighted Umeyama) and the Scan Context yaw with its turns.
std::vector<Pose> Starts(const QueryFeatures& q, const MapSubmap& sub, const Candidate& cand, const Verification& ver,
                         const PosePriorConfig& c) {
  std::vector<Pose> starts;
  if (static_cast<int>(ver.inliers.size()) >= c.min_inliers) {
    std::vector<Eigen::Vector3d> src, dst;
    std::vector<double> w;
    for (int i : ver.inliers) {
      const auto& corr = ver.correspondences[i];
      src.push_back(q.features.keypoints[corr.query].cast<double>());
      dst.push_back(sub.features.keypoints[corr.candidate].cast<double>());
      w.push_back(std::max(1e-6f, corr.weight));
    }
    if (auto t = WeightedUmeyama(src, dst, w); t.ok()) starts.push_back(*t);
  }
  const int turns = std::max(1, c.yaw_hypotheses);
  for (int k = 0; k < turns; ++k) starts.push_back(ScanContextStart(q, cand, 2.0 * M_PI * k / turns));
  return starts;
}

}  // namespace

PosePrior EstimatePosePrior(const PlaceMap& map, const QueryFeatures& q, const std::vector<Candidate>& cands,
                            const Verification& ver, const QueryOptions& options, const LocalizerConfig& config,
                            double* geometry_ms) {
  double unused_ms = 0;
  if (!geometry_ms) geometry_ms = &unused_ms;
  if (cands.empty()) {
    PosePrior none;
    none.reason = "no candidate";
    return none;
  }
  const PosePriorConfig& pc = config.pose;
  const Candidate& cand = cands[0];
  PosePrior prior;
  prior.submap_id = cand.submap_id;
  const MapSubmap& sub = map.submap(cand.label);
  auto geometry = [&](uint32_t label) {
    const auto t0 = std::chrono::steady_clock::now();
    auto g = map.Geometry(label);
    *geometry_ms += Ms(t0, std::chrono::steady_clock::now());
    return g;
  };
  auto target = geometry(cand.label);
  if (!target) {
    prior.reason = "candidate geometry unavailable: " + target.error();
    return prior;
  }
  prior.inliers = static_cast<int>(ver.inliers.size());
  const std::vector<Pose> starts = Starts(q, sub, cand, ver, pc);
  GicpResult best;
  GicpConfig final_stage = map.config().gicp;  // of the registration that gives the prior
  std::string ambiguity;
  if (!pc.coarse_to_fine) {
    bool have = false;
    for (const Pose& s : starts) {
      GicpResult r = AlignGicp(q.gicp, **target, s, final_stage);
      if (!have || r.fitness > best.fitness) best = r, have = true;
      if (best.fitness >= pc.min_fitness + 0.2) break;  // clearly good: skip the other start
    }
  } else {
    GicpConfig coarse = map.config().gicp;
    coarse.max_source_points = pc.coarse_source_points;
    coarse.max_iterations = pc.coarse_iterations;
    coarse.min_step_m *= 3, coarse.min_step_rad *= 3;
    coarse.measure_rmse = false;  // starts are compared by fitness; the prior's RMSE is the final stage's
    std::vector<GicpResult> tried;
    size_t b = 0;
    for (const Pose& s : starts) {
      tried.push_back(AlignGicp(q.gicp, **target, s, coarse));
      if (tried.back().fitness > tried[b].fitness) b = tried.size() - 1;
    }
    if (pc.probe_shift_m > 0 && tried[b].correspondences >= 6) {  // fewer: no Hessian to probe along
      const Eigen::Matrix3d ht = tried[b].hessian.bottomRightCorner<3, 3>();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(ht);
      Eigen::Vector3d weak = es.eigenvectors().col(0);
      weak.z() = 0;  // the ground holds height; slides are horizontal
      if (es.info() == Eigen::Success && weak.norm() > 0.1) {
        weak.normalize();
        const size_t from = b;
        for (double sign : {-1.0, 1.0}) {
          Pose s = tried[from].pose;
          s.translation() += sign * pc.probe_shift_m * weak;
          tried.push_back(AlignGicp(q.gicp, **target, s, coarse));
          if (tried.back().fitness > tried[b].fitness) b = tried.size() - 1;
        }
      }
    }
    for (size_t i = 0; i < tried.size() && ambiguity.empty(); ++i)
      if (i != b && tried[i].fitness >= tried[b].fitness - pc.ambiguity_margin &&
          Distinct(tried[i].pose, tried[b].pose, pc))
        ambiguity = "ambiguous: another start converges elsewhere with fitness " + Fixed2(tried[i].fitness) +
                    " against " + Fixed2(tried[b].fitness);
    // Another place that fits about as well: the prior cannot tell them apart.
    if (ambiguity.empty() && pc.check_other_place) {
      const Eigen::Vector2d here = sub.meta.origin.translation().head<2>();
      for (size_t i = 1; i < cands.size(); ++i) {
        const MapSubmap& other = map.submap(cands[i].label);
        if ((other.meta.origin.translation().head<2>() - here).norm() <= config.place_radius_m) continue;
        auto other_geometry = geometry(cands[i].label);
        if (!other_geometry) break;
        const GicpResult r = AlignGicp(q.gicp, **other_geometry, ScanContextStart(q, cands[i]), coarse);
        if (r.fitness >= tried[b].fitness - pc.ambiguity_margin)
          ambiguity = "ambiguous: submap '" + other.meta.id + "' at another place fits about as well (" +
                      Fixed2(r.fitness) + " against " + Fixed2(tried[b].fitness) + ")";
        break;  // the best-ranked other place only
      }
    }
    final_stage.max_iterations = pc.fine_iterations;
    best = AlignGicp(q.gicp, **target, tried[b].pose, final_stage);
  }
  prior.valid = true;
  prior.pose = sub.meta.origin * best.pose;
  prior.fitness = best.fitness;
  prior.rmse_m = best.rmse_m;
  // Covariance of the pose in the submap frame, rotated into the map frame.
  Eigen::Matrix<double, 6, 6> cov = CovarianceFromGicp(best, pc.covariance_scale * options.platform.covariance_scale);
  Eigen::Matrix<double, 6, 6> rot = Eigen::Matrix<double, 6, 6>::Zero();
  rot.topLeftCorner<3, 3>() = sub.meta.origin.linear();
  rot.bottomRightCorner<3, 3>() = sub.meta.origin.linear();
  cov = rot * cov * rot.transpose();
  cov.diagonal() += pc.covariance_floor;
  prior.covariance = 0.5 * (cov + cov.transpose());
  const double sigma_xy = std::sqrt(std::max(prior.covariance(0, 0), prior.covariance(1, 1)));
  const double offset = (prior.pose.translation() - sub.meta.origin.translation()).head<2>().norm();
  const double constraint = ConstraintRatio(best.hessian, pc.constraint_length_m);
  if (!q.profile_violation.empty()) {
    prior.reason = q.profile_violation;
  } else if (!best.converged && best.iterations >= final_stage.max_iterations) {
    prior.reason = "registration did not converge";
  } else if (best.fitness < std::max(pc.min_fitness, options.platform.min_fitness)) {
    const bool platform_limit = options.platform.min_fitness > pc.min_fitness;
    prior.reason = "low fitness " + Fixed2(best.fitness) + " < " +
                   Fixed2(std::max(pc.min_fitness, options.platform.min_fitness)) +
                   (platform_limit ? " (platform '" + options.platform.name + "')" : std::string());
  } else if (!prior.covariance.allFinite() || sigma_xy > pc.max_position_sigma_m) {
    prior.reason = "position uncertainty too large (degenerate geometry)";
  } else if (pc.min_constraint_ratio > 0 && constraint < pc.min_constraint_ratio) {
    prior.reason = "degenerate geometry: the weakest direction is constrained " + Fixed2(constraint * 1000) +
                   "e-3 of the strongest";
  } else if (!ambiguity.empty()) {
    prior.reason = ambiguity;
  } else if (pc.check_prior_offset && offset > options.platform.max_prior_offset_m) {
    prior.reason = "prior lies " + Fixed2(offset) + " m from its submap's origin (more than " +
                   Fixed2(options.platform.max_prior_offset_m) + ")";
  } else {
    prior.reliable = true;
  }
  return prior;
}

PosePriorConfig PreviousPosePrior() {
  PosePriorConfig c;
  c.coarse_to_fine = false;
  c.yaw_hypotheses = 1;
  c.check_other_place = false;
  c.min_constraint_ratio = 0;
  c.check_prior_offset = false;
  c.probe_shift_m = 0;
  return c;
}

const char* ToString(RerankMode m) {
  switch (m) {
    case RerankMode::kNever: return "none";
    case RerankMode::kTrigger: return "trigger";
    case RerankMode::kAlways: return "always";
  }
  return "unknown";
}

Result<QueryFeatures> ComputeQueryFeatures(const PointCloud& scan, const PlaceConfig& config, bool with_local_features,
                                           bool with_retriever, const PlatformProfile& platform) {
  using Clock = std::chrono::steady_clock;
  QueryFeatures q;
  auto t = Clock::now();
  auto lap = [&t](double& into) {
    const auto now = Clock::now();
    into = Ms(t, now);
    t = now;
  };
  QueryCloudConfig qc = QueryCloud(config);
  qc.min_range_m = platform.min_range_m;
  qc.max_tilt_deg = platform.max_tilt_deg;
  const PreparedQueryCloud prepared = PrepareQueryCloud(scan, qc);
  const PointCloud& thin = prepared.thin;
  q.leveling = prepared.leveling;
  const size_t points = prepared.disc.size();
  if (platform.ground_expected && !prepared.ground.found)
    q.profile_violation = "no ground plane for platform '" + platform.name + "': " + prepared.ground.why_not;
  else if (platform.ground_expected &&
           (prepared.ground.height_m < platform.min_mount_height_m ||
            prepared.ground.height_m > platform.max_mount_height_m))
    q.profile_violation = "ground found " + Fixed2(prepared.ground.height_m) + " m below the sensor; platform '" +
                          platform.name + "' mounts it " + Fixed2(platform.min_mount_height_m) + "-" +
                          Fixed2(platform.max_mount_height_m) + " m above the ground";
  else if (points < static_cast<size_t>(std::max(0, platform.min_points)))
    q.profile_violation = "too few points in range for platform '" + platform.name + "': " + std::to_string(points) +
                          " < " + std::to_string(platform.min_points);
  lap(q.times.prepare_ms);
  q.scan_context = ComputeScanContext(prepared.leveled, config.scan_context);
  lap(q.times.scan_context_ms);
  if (with_retriever && config.learned)
    q.retriever = RetrieverQueryDescriptors(*config.learned, EncodeCloud(*config.learned, prepared.disc).latent,
                                            config.retriever_query);
  lap(q.times.retriever_ms);
  PointCloud near;
  const float r2 = config.query_radius_m * config.query_radius_m;
  for (size_t i = 0; i < thin.size(); ++i)
    if (thin.xyz[i].head<2>().squaredNorm() <= r2) near.push_back(thin.xyz[i], thin.intensity[i]);
  if (with_local_features && FeaturesOnRegistrationCloud(config)) {
    // Both from one pass, timed as local features.
    auto both = ComputeRegistrationCloudAndFeatures(near, config);
    if (!both) return MakeError(both.error());
    q.gicp = std::move(both->surface);
    q.features = std::move(both->features);
    lap(q.times.local_features_ms);
  } else {
    q.gicp = PrepareGicpCloud(near, config.gicp);
    lap(q.times.registration_source_ms);
    if (with_local_features) {
      auto f = ComputeLocalFeatures(thin, config, &q.gicp);
      if (!f) return MakeError(f.error());
      q.features = std::move(f).value();
    }
    lap(q.times.local_features_ms);
  }
  return q;
}

PointCloud DecodeLatentQuery(const LearnedModel& model, const LatentQuery& q) {
  const Eigen::Matrix3f back = q.leveling.transpose().cast<float>();
  PointCloud out;
  for (const auto& p : DecodeLatent(model, q.latent)) out.push_back(back * p, 0.f);
  return out;
}

Result<LocalizationResult> Localize(const PlaceMap& map, const PlaceQuery& query, const LocalizerConfig& config) {
  const DescriptorKind kind = query.options.descriptor.value_or(config.descriptor);
  const auto t0 = std::chrono::steady_clock::now();
  const bool learned = kind != DescriptorKind::kScanContext;
  if ((learned || query.latent) && !map.config().learned)
    return MakeError(
        "this map has no learned model: the query needs the Retriever; start the server with learned_model set");
  PointCloud decoded;
  if (query.latent) {
    if (auto st = CheckLatentModel(query.latent->latent, *map.config().learned); !st)
      return MakeError("latent query was " + st.error() + "; encode with this map's model");
    decoded = DecodeLatentQuery(*map.config().learned, *query.latent);
  }
  const PointCloud& scan = query.latent ? decoded : query.scan;
  if (scan.size() < 100)
    return MakeError("query scan has " + std::to_string(scan.size()) + " points; at least 100 are needed");
  auto qf = ComputeQueryFeatures(scan, map.config(), config.rerank != RerankMode::kNever, learned && !query.latent,
                                 query.options.platform);
  if (!qf) return MakeError(qf.error());
  if (query.latent && learned) {
    // The vehicle's own encoding is searched as sent: no decode-re-encode loss.
    qf->retriever = RetrieverQueryDescriptors(*map.config().learned, query.latent->latent, map.config().retriever_query);
  }
  const double descriptor_ms = Ms(t0, std::chrono::steady_clock::now());
  auto res = LocalizeFeatures(map, *qf, query.options, config);
  if (res) res->times.descriptor_ms = descriptor_ms, res->feature_times = qf->times;
  return res;
}

Result<LocalizationResult> LocalizeFeatures(const PlaceMap& map, const QueryFeatures& qf, const QueryOptions& query,
                                            const LocalizerConfig& config) {
  using Clock = std::chrono::steady_clock;
  LocalizationResult res;
  if (map.size() == 0) return MakeError("the map has no committed submaps with descriptors");
  const auto t1 = Clock::now();

  // Retrieval. Scan Context: ring keys (yaw-invariant) to a shortlist, full
  // Scan Context distance to rank. Retriever: its own ANN index. Fusion: the
  // union of both shortlists ranked by the fused distance. Every candidate
  // gets the full Scan Context match: its yaw seeds registration.
  const DescriptorKind kind = query.descriptor.value_or(config.descriptor);
  const bool use_sc = kind != DescriptorKind::kRetriever, use_ret = kind != DescriptorKind::kScanContext;
  if (use_ret && (qf.retriever.empty() || map.retriever_index().size() == 0))
    return MakeError(std::string("descriptor '") + ToString(kind) + "' needs Retriever descriptors, but the " +
                     (qf.retriever.empty() ? "query" : "map") +
                     " has none; ingest the map with a learned model (learned_model)");
  std::vector<uint32_t> near;
  if (query.approx_position)
    near = map.Near(query.approx_position->x(), query.approx_position->y(), query.approx_radius_m);
  std::vector<uint32_t> labels;
  std::vector<char> seen(map.size(), 0);
  auto take = [&](uint32_t l) {
    if (!seen[l]) seen[l] = 1, labels.push_back(l);
  };
  if (use_sc) {
    std::vector<Neighbor> shortlist =
        query.approx_position ? map.ring_index().SearchAmong(qf.scan_context.ring_key, config.shortlist, near)
                              : map.ring_index().Search(qf.scan_context.ring_key, config.shortlist);
    for (const Neighbor& n : shortlist) take(n.label);
  }
  if (use_ret) {
    // Rotation search: every yaw hypothesis is searched, in the submaps'
    // descriptors and in their reference scans', and the shortlist is the
    // retriever_shortlist submaps nearest to any of them.
    std::vector<std::pair<float, std::string>> nn;  // distance, submap id
    for (const DescriptorIndex* ri : {&map.retriever_index(), &map.retriever_scan_index()}) {
      if (ri->size() == 0) continue;
      std::vector<uint32_t> rl;
      if (query.approx_position)
        for (uint32_t l : near)
          if (auto r = ri->label(map.submap(l).meta.id); r >= 0) rl.push_back(static_cast<uint32_t>(r));
      for (const Eigen::VectorXf& d : qf.retriever)
        for (const Neighbor& n : query.approx_position ? ri->SearchAmong(d, config.retriever_shortlist, rl)
                                                       : ri->Search(d, config.retriever_shortlist))
          nn.emplace_back(n.distance, ri->id(n.label));
    }
    std::stable_sort(nn.begin(), nn.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<int64_t> taken;
    for (const auto& [dist, id] : nn) {
      if (taken.size() >= config.retriever_shortlist) break;
      const int64_t l = map.label(id);
      if (l < 0 || std::find(taken.begin(), taken.end(), l) != taken.end()) continue;
      taken.push_back(l);
      take(static_cast<uint32_t>(l));
    }
  }
  for (uint32_t l : labels) {
    const MapSubmap& s = map.submap(l);
    const ScanContextMatch m = MatchScanContext(qf.scan_context, s.scan_context, map.config().scan_context);
    Candidate c{l, s.meta.id, s.meta.session_id, m.distance, 0.f, 0, m.yaw_rad};
    c.scan_context_distance = m.distance;
    if (use_ret)
      for (const Eigen::VectorXf& d : qf.retriever)  // the best yaw hypothesis, of the submap or its reference scan
        for (const Eigen::VectorXf* v : {&s.retriever, &s.retriever_scan})
          if (v->size() == d.size()) {
            const float dist = (*v - d).norm();
            if (c.retriever_distance < 0 || dist < c.retriever_distance) c.retriever_distance = dist;
          }
    if (kind == DescriptorKind::kRetriever) c.descriptor_distance = c.retriever_distance;
    if (kind == DescriptorKind::kFusion)
      c.descriptor_distance = c.scan_context_distance + config.fusion_weight * std::max(0.f, c.retriever_distance);
    res.candidates.push_back(c);
  }
  std::stable_sort(res.candidates.begin(), res.candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.descriptor_distance < b.descriptor_distance;
  });
  const size_t k = std::min(query.top_k ? query.top_k : config.top_k, res.candidates.size());
  res.candidates.resize(k);
  const auto t2 = Clock::now();

  // Verification. The trigger scores the top-k cheaply and reranks only when
  // the top-1 is not the most consistent (LPR-Mate's test).
  std::vector<Verification> ver(k);
  auto verify_all = [&](int max_corr) {
    SpectralConfig sc = config.spectral;
    sc.max_correspondences = max_corr;
    for (size_t i = 0; i < k; ++i) {
      ver[i] = VerifySpectral(qf.features, map.submap(res.candidates[i].label).features, sc);
      res.candidates[i].verification_score = ver[i].score;
    }
  };
  // Places: each candidate joins the first better-ranked seed within
  // place_radius_m; a place scores its best member.
  std::vector<int> place(k, -1);
  std::vector<size_t> seeds;
  for (size_t i = 0; i < k; ++i) {
    const Eigen::Vector3d p = map.submap(res.candidates[i].label).meta.origin.translation();
    for (size_t s = 0; s < seeds.size() && place[i] < 0; ++s)
      if ((map.submap(res.candidates[seeds[s]].label).meta.origin.translation() - p).head<2>().norm() <=
          config.place_radius_m)
        place[i] = static_cast<int>(s);
    if (place[i] < 0) {
      place[i] = static_cast<int>(seeds.size());
      seeds.push_back(i);
    }
  }
  std::vector<float> place_score;
  auto score_places = [&]() {
    place_score.assign(seeds.size(), -std::numeric_limits<float>::max());
    for (size_t i = 0; i < k; ++i)
      place_score[place[i]] =
          std::max(place_score[place[i]], res.candidates[i].verification_score -
                                              config.descriptor_weight * res.candidates[i].descriptor_distance);
  };
  const TriggerConfig trigger = PlatformTrigger(config.trigger, query.platform);
  auto top_is_best = [&]() { return TriggerChallenger(res.candidates, place, trigger, config.descriptor_weight) == 0; };
  bool full_strength = config.rerank == RerankMode::kAlways;  // ver[] holds full-strength verifications
  if (k > 0 && config.rerank == RerankMode::kTrigger) {
    verify_all(trigger.correspondences);
    res.trigger_fired = !top_is_best();
    if (res.trigger_fired) {
      verify_all(config.spectral.max_correspondences);
      full_strength = true;
      res.trigger_fired = !top_is_best();  // the challenger must still stand out at full strength
    }
  } else if (k > 0 && config.rerank == RerankMode::kAlways) {
    verify_all(config.spectral.max_correspondences);
  }
  if (res.trigger_fired || config.rerank == RerankMode::kAlways) {
    score_places();
    std::vector<size_t> order(k);
    for (size_t i = 0; i < k; ++i) order[i] = i;
    // Places by score (ties: descriptor order), members in descriptor order.
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      if (place[a] == place[b]) return a < b;
      if (place_score[place[a]] != place_score[place[b]]) return place_score[place[a]] > place_score[place[b]];
      return place[a] < place[b];
    });
    std::vector<Candidate> sorted;
    std::vector<Verification> sorted_ver;
    for (size_t i : order) sorted.push_back(res.candidates[i]), sorted_ver.push_back(std::move(ver[i]));
    res.candidates = std::move(sorted);
    ver = std::move(sorted_ver);
    res.reranked = true;
  }
  for (size_t i = 0; i < k; ++i) res.candidates[i].rank = static_cast<int>(i);
  const auto t3 = Clock::now();

  Verification top_verification;
  if (config.compute_pose && k > 0) {
    // The top-1 needs full-strength correspondences for its initial guess.
    top_verification = full_strength ? ver[0]
                           : VerifySpectral(qf.features, map.submap(res.candidates[0].label).features, config.spectral);
    res.candidates[0].verification_score = top_verification.score;  // the top-1 always carries its full-strength score
  }
  double geometry_ms = 0;
  if (config.compute_pose && k > 0)
    res.prior = EstimatePosePrior(map, qf, res.candidates, top_verification, query, config, &geometry_ms);
  const auto t4 = Clock::now();
  res.times = {0.0, Ms(t1, t2), Ms(t2, t3), Ms(t3, t4), geometry_ms};
  return res;
}

TriggerConfig PlatformTrigger(const TriggerConfig& trigger, const PlatformProfile& platform) {
  TriggerConfig t = trigger;
  if (platform.trigger_margin) t.margin = *platform.trigger_margin;
  if (platform.trigger_separation) t.min_separation = *platform.trigger_separation;
  return t;
}

int TriggerChallenger(const std::vector<Candidate>& candidates, const std::vector<int>& place,
                      const TriggerConfig& trigger, float descriptor_weight) {
  const size_t k = std::min(candidates.size(), place.size());
  if (k < 2) return 0;
  const int places = *std::max_element(place.begin(), place.begin() + k) + 1;
  std::vector<float> score(places, -std::numeric_limits<float>::max()), raw(places, 0.f);
  for (size_t i = 0; i < k; ++i) {
    const float r = candidates[i].verification_score - descriptor_weight * candidates[i].descriptor_distance;
    if (r > score[place[i]]) score[place[i]] = r, raw[place[i]] = candidates[i].verification_score;
  }
  int best = 0;
  for (int s = 1; s < places; ++s)
    if (score[s] > score[0] + trigger.margin && (best == 0 || score[s] > score[best])) best = s;
  if (best == 0 || trigger.min_separation <= 0.f) return best;
  std::vector<float> all(k);
  for (size_t i = 0; i < k; ++i) all[i] = candidates[i].verification_score;
  std::nth_element(all.begin(), all.begin() + k / 2, all.end());
  return raw[best] >= trigger.min_separation * all[k / 2] ? best : 0;
}

}  // namespace cairn
