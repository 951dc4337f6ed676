// GetSubmaps and GetRegion: stored submaps streamed one per message.
#include <cmath>
#include <optional>
#include <set>

#include "codec/latent_codec.h"
#include "ingest/ingest.h"
#include "server/reactors.h"
#include "server/service.h"

namespace cairn::server {
namespace {

using grpc::Status;
using grpc::StatusCode;

Status CheckEncoding(int encoding, const std::string& field) {
  if (!v1::SubmapEncoding_IsValid(encoding))
    return Invalid(field + " is " + std::to_string(encoding) + ", not a SubmapEncoding value");
  return Status::OK;
}

// The submap as `encoding` asks: the Draco bytes as stored (never
// recompressed), and/or the stored latent cloud with its leveling.
Status FillSubmap(const SubmapRecord& r, v1::SubmapEncoding encoding, const PlaceConfig& place, v1::Submap* out) {
  out->set_id(r.meta.id);
  out->set_session_id(r.meta.session_id);
  *out->mutable_origin() = api::FromPose(r.meta.origin);
  out->set_time_ns(r.meta.time_ns);
  if (encoding != v1::SUBMAP_ENCODING_LEARNED) out->mutable_geometry()->mutable_draco()->set_blob(r.geometry);
  *out->mutable_bounds_map() = api::FromAabb(r.meta.bounds_map);
  out->set_point_count(r.meta.point_count);
  if (encoding != v1::SUBMAP_ENCODING_LEARNED && encoding != v1::SUBMAP_ENCODING_BOTH) return Status::OK;
  const auto latent = r.local_features.find(kLatentKind);
  if (latent == r.local_features.end()) {
    if (encoding == v1::SUBMAP_ENCODING_BOTH) return Status::OK;
    return Precondition("submap '" + r.meta.id +
                        "' has no learned features (stored by a server without --learned-model); "
                        "ask for SUBMAP_ENCODING_DRACO");
  }
  Eigen::Matrix3f leveling;
  if (auto lb = r.local_features.find(kLatentLevelingKind); lb != r.local_features.end()) {
    auto l = DeserializeLeveling(lb->second);
    if (!l) return Internal("submap '" + r.meta.id + "': " + l.error());
    leveling = *l;
  } else {
    // Stored before the leveling was kept: recompute it as ingest did.
    auto cloud = DecodeDraco(r.geometry);
    if (!cloud) return Internal("submap '" + r.meta.id + "': " + cloud.error());
    leveling = PlaceLeveling(*cloud, place);
  }
  *out->add_learned_features() = api::LatentFeatures(latent->second, leveling.cast<double>());
  return Status::OK;
}

bool Finite(double v) { return std::isfinite(v); }

// Distance in x/y from a point to a box; 0 inside.
double DistanceXY(const Aabb& b, double x, double y) {
  const double dx = std::max({double{b.min.x()} - x, 0.0, x - double{b.max.x()}});
  const double dy = std::max({double{b.min.y()} - y, 0.0, y - double{b.max.y()}});
  return std::hypot(dx, dy);
}

// Streams committed submaps by id, one per message, reading each from the
// store just before it is written so memory stays at one submap per call.
// (Store reads run on gRPC's callback thread: a blob read is ~1 ms.)
template <class Resp>
class SubmapWriter final : public grpc::ServerWriteReactor<Resp> {
 public:
  // `first`: an extra message sent before the submaps (GetRegion's header).
  // `missing_is_error`: unknown ids end the call with NOT_FOUND (GetSubmaps);
  // otherwise they are skipped (a region's submap deleted meanwhile).
  SubmapWriter(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, const char* method, std::vector<std::string> ids,
               std::optional<Resp> first, bool missing_is_error, v1::SubmapEncoding encoding,
               std::optional<Status> fail = std::nullopt)
      : svc_(svc),
        ctx_(ctx),
        method_(method),
        ids_(std::move(ids)),
        missing_is_error_(missing_is_error),
        encoding_(encoding) {
    if (auto st = slot_.Acquire(svc_, ctx_, method_); !st.ok()) {
      Done(st);
      return;
    }
    if (fail) {
      Done(*fail);
      return;
    }
    if (first) {
      resp_ = std::move(*first);
      this->StartWrite(&resp_);
      return;
    }
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Done(Status(StatusCode::CANCELLED, "write failed: the client went away"));
      return;
    }
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    while (next_ < ids_.size()) {
      if (ctx_->IsCancelled()) return Done(Status(StatusCode::CANCELLED, "cancelled by the client"));
      const size_t i = next_++;
      auto r = svc_->state().store().GetSubmap(ids_[i]);
      if (!r) {
        // The store being away is never a missing submap.
        if (r.retryable()) return Done(svc_->StoreFailed(r, "ids[" + std::to_string(i) + "]: "));
        if (missing_is_error_) return Done(NotFound("ids[" + std::to_string(i) + "] '" + ids_[i] + "': " + r.error()));
        continue;
      }
      resp_.Clear();
      if (auto st = FillSubmap(*r, encoding_, svc_->state().place_config(), resp_.mutable_submap()); !st.ok())
        return Done(st);
      ++sent_;
      this->StartWrite(&resp_);
      return;
    }
    Done(Status::OK);
  }
  void Done(const Status& st) {
    svc_->LogCall(method_, ctx_, slot_.caller(), st, start_, "sent=" + std::to_string(sent_));
    slot_.Release();
    this->Finish(st);
  }

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  const char* method_;
  std::vector<std::string> ids_;
  bool missing_is_error_;
  v1::SubmapEncoding encoding_;
  StreamSlot slot_;  // released when the call finishes
  size_t next_ = 0, sent_ = 0;
  Resp resp_;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

}  // namespace

grpc::ServerWriteReactor<v1::GetSubmapsResponse>* MapServiceImpl::GetSubmaps(grpc::CallbackServerContext* ctx,
                                                                             const v1::GetSubmapsRequest* req) {
  std::optional<Status> fail;
  if (req->ids_size() == 0) fail = Invalid("ids is empty");
  if (req->ids_size() > config_.max_ids_per_request)
    fail = Invalid("ids has " + std::to_string(req->ids_size()) + " entries, over the limit of " +
                   std::to_string(config_.max_ids_per_request));
  for (int i = 0; !fail && i < req->ids_size(); ++i)
    if (auto st = CheckId(req->ids(i), "ids[" + std::to_string(i) + "]"); !st.ok()) fail = st;
  if (auto st = CheckEncoding(req->encoding(), "encoding"); !fail && !st.ok()) fail = st;
  return new SubmapWriter<v1::GetSubmapsResponse>(this, ctx, "GetSubmaps", {req->ids().begin(), req->ids().end()},
                                                  std::nullopt, /*missing_is_error=*/true, req->encoding(), fail);
}

grpc::ServerWriteReactor<v1::GetRegionResponse>* MapServiceImpl::GetRegion(grpc::CallbackServerContext* ctx,
                                                                           const v1::GetRegionRequest* req) {
  auto fail = [&](const Status& st) {
    return new SubmapWriter<v1::GetRegionResponse>(this, ctx, "GetRegion", {}, std::nullopt, false,
                                                   v1::SUBMAP_ENCODING_DRACO, st);
  };
  if (auto st = CheckEncoding(req->encoding(), "encoding"); !st.ok()) return fail(st);
  if (req->held_ids_size() > config_.max_ids_per_request)
    return fail(Invalid("held_ids has " + std::to_string(req->held_ids_size()) + " entries, over the limit of " +
                        std::to_string(config_.max_ids_per_request)));
  Aabb box;
  std::optional<Eigen::Vector3d> circle;  // x, y, radius
  if (req->has_circle()) {
    const auto& c = req->circle();
    if (!Finite(c.center_x_m()) || !Finite(c.center_y_m())) return fail(Invalid("circle has a NaN or infinite center"));
    if (!Finite(c.radius_m()) || c.radius_m() <= 0 || c.radius_m() > config_.max_region_radius_m)
      return fail(Invalid("circle.radius_m must be in (0, " + std::to_string(config_.max_region_radius_m) + "]"));
    circle = Eigen::Vector3d(c.center_x_m(), c.center_y_m(), c.radius_m());
    box.min = Eigen::Vector3f(c.center_x_m() - c.radius_m(), c.center_y_m() - c.radius_m(), 0.f);
    box.max = Eigen::Vector3f(c.center_x_m() + c.radius_m(), c.center_y_m() + c.radius_m(), 0.f);
  } else if (req->has_box()) {
    const auto& b = req->box();
    const double v[4] = {b.min_m().x(), b.min_m().y(), b.max_m().x(), b.max_m().y()};
    for (double x : v)
      if (!Finite(x)) return fail(Invalid("box has a NaN or infinite coordinate"));
    if (v[0] > v[2] || v[1] > v[3]) return fail(Invalid("box.min_m must not exceed box.max_m in x or y"));
    if (std::hypot(v[2] - v[0], v[3] - v[1]) > 2 * config_.max_region_radius_m)
      return fail(Invalid("box is larger than the region limit (diagonal " +
                          std::to_string(2 * config_.max_region_radius_m) + " m)"));
    box.min = Eigen::Vector3f(v[0], v[1], 0.f);
    box.max = Eigen::Vector3f(v[2], v[3], 0.f);
  } else {
    return fail(Invalid("area is missing (set circle or box)"));
  }
  SubmapFilter filter;
  filter.intersects = box;
  auto listed = state_.store().ListSubmaps(filter);
  if (!listed) return fail(StoreFailed(listed));
  std::set<std::string> region;
  for (const Submap& s : *listed)
    if (!circle || DistanceXY(s.bounds_map, circle->x(), circle->y()) <= circle->z()) region.insert(s.id);
  const std::set<std::string> held(req->held_ids().begin(), req->held_ids().end());
  v1::GetRegionResponse first;
  for (const auto& id : held)
    if (!region.count(id)) first.add_drop_ids(id);
  std::vector<std::string> fresh;
  for (const auto& id : region)
    if (!held.count(id)) fresh.push_back(id);
  first.set_new_count(static_cast<uint32_t>(fresh.size()));
  return new SubmapWriter<v1::GetRegionResponse>(this, ctx, "GetRegion", std::move(fresh), std::move(first), false,
                                                 req->encoding());
}

}  // namespace cairn::server
