#include "server/map_state.h"

#include <spdlog/spdlog.h>

#include "codec/draco_codec.h"
#include "ingest/ingest.h"

namespace cairn::server {

UpdateFirstLock::UpdateFirstLock() {
  pthread_rwlockattr_t attr;
  pthread_rwlockattr_init(&attr);
  pthread_rwlockattr_setkind_np(&attr, PTHREAD_RWLOCK_PREFER_WRITER_NONRECURSIVE_NP);
  pthread_rwlock_init(&rw_, &attr);
  pthread_rwlockattr_destroy(&attr);
}

UpdateFirstLock::~UpdateFirstLock() { pthread_rwlock_destroy(&rw_); }

Result<std::unique_ptr<MapState>> MapState::Open(const StoreConfig& store, const PlaceConfig& place) {
  auto s = OpenStore(store);
  if (!s) return MakeError(s.error());
  return std::unique_ptr<MapState>(new MapState(std::move(s).value(), place));
}

MapState::~MapState() {
  {
    std::lock_guard lock(follow_mu_);
    stopping_ = true;
  }
  follow_cv_.notify_all();
  if (follower_.joinable()) follower_.join();
}

namespace {
int64_t SteadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

Result<size_t> MapState::Rebuild() {
  std::lock_guard update(update_mu_);
  const int64_t asked = SteadyNs();
  auto at = store_->Changes();
  if (!at) return at.failure();  // failure(): the store's retryable flag goes with it
  auto n = RebuildLocked(*at);
  if (n) fresh_at_ns_ = asked;
  return n;
}

double MapState::index_age_s() const {
  const int64_t at = fresh_at_ns_.load();
  return at < 0 ? -1.0 : double(SteadyNs() - at) / 1e9;
}

Result<size_t> MapState::RebuildLocked(const ChangeCursor& at) {
  // The cursor is read before the records: a commit in between is seen
  // again by the next Refresh (adding a submap twice replaces it).
  auto map = LoadPlaceMap(*store_, place_);
  if (!map) return map.failure();
  const size_t n = (*map)->size();
  if ((*map)->stale_learned() > 0)
    spdlog::warn(
        "{} submaps were ingested with other learned weights than --learned-model; they are not in the "
        "Retriever index (re-ingest them to search them with this model)",
        (*map)->stale_learned());
  if ((*map)->stale_image_global() > 0)
    spdlog::warn(
        "{} submaps with camera keyframes have no image descriptors of --image-model (ingested without it or "
        "with other weights); camera queries fuse it with the bag of words until they are re-ingested",
        (*map)->stale_image_global());
  std::shared_ptr<PlaceMap> next(std::move(map).value());
  std::lock_guard lock(snapshot_mu_);
  map_ = std::move(next);
  cursor_ = at;
  return n;
}

Result<size_t> MapState::Refresh() {
  std::lock_guard update(update_mu_);
  const int64_t asked = SteadyNs();
  auto now = store_->Changes();
  if (!now) return now.failure();
  auto result = RefreshLocked(*now);
  if (result) fresh_at_ns_ = asked;
  return result;
}

Result<size_t> MapState::RefreshLocked(const ChangeCursor& now) {
  ChangeCursor had;
  std::shared_ptr<PlaceMap> map;
  {
    std::lock_guard lock(snapshot_mu_);
    had = cursor_;
    map = map_;
  }
  if (!map || now.epoch != had.epoch) return RebuildLocked(now);
  if (now.commit_seq == had.commit_seq) return size_t{0};
  auto sessions = store_->SessionsCommittedAfter(had.commit_seq);
  if (!sessions) return sessions.failure();
  size_t added = 0;
  for (const std::string& id : *sessions) {
    SubmapFilter f = IndexBlobs();
    f.session_id = id;
    auto records = store_->ListSubmapBlobs(f);  // read before taking the index: queries go on meanwhile
    if (!records) return records.failure();
    std::lock_guard write(index_lock_);
    for (const auto& r : *records) {
      if (map->label(r.meta.id) >= 0) continue;  // a rebuild already read it
      if (auto st = map->Add(r.meta, r.descriptors, r.local_features); !st)
        return MakeError("indexing submap '" + r.meta.id + "': " + st.error());
      ++added;
    }
  }
  std::lock_guard lock(snapshot_mu_);
  cursor_.commit_seq = now.commit_seq;
  return added;
}

void MapState::StartFollowing(std::chrono::milliseconds period) {
  follower_ = std::thread([this, period] {
    std::unique_lock lock(follow_mu_);
    while (!follow_cv_.wait_for(lock, period, [this] { return stopping_; })) {
      lock.unlock();
      const auto t0 = std::chrono::steady_clock::now();
      auto added = Refresh();
      if (store_->read_only()) {
        auto lag = store_->ReplicationLagSeconds();
        replica_lag_s_ = lag ? *lag : -1.0;
      }
      if (!added) {
        spdlog::warn("following the store: {}", added.error());
      } else if (*added > 0) {
        spdlog::info("index updated from the store: {} submaps in {:.1f} ms", *added,
                     std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      lock.lock();
    }
  });
}

MapLease MapState::place_map() const {
  std::shared_ptr<PlaceMap> map;
  {
    std::lock_guard lock(snapshot_mu_);
    map = map_;
  }
  return MapLease(std::move(map), map ? &index_lock_ : nullptr);
}

ChangeCursor MapState::cursor() const {
  std::lock_guard lock(snapshot_mu_);
  return cursor_;
}

}  // namespace cairn::server
