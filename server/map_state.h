#pragma once
// The server's map: the store and the query index built from it.
//
// The index grows in place: a commit (here, or on another server sharing
// the store) adds only the new sessions' submaps, so making a commit
// queryable costs O(new submaps), not O(map). Queries hold a read lease on
// the index for their duration; an update waits for the queries in flight
// and goes before queries that arrive after it (a writer-preferring lock),
// so updates are never starved. Removing committed data (DeleteSession)
// rebuilds the index and swaps it in.
#include <pthread.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <thread>

#include "localize/place_map.h"
#include "store/map_store.h"

namespace cairn::server {

// pthread's rwlock with writers first: with glibc's default a steady stream
// of queries would hold an index update off forever.
class UpdateFirstLock {
 public:
  UpdateFirstLock();
  ~UpdateFirstLock();
  UpdateFirstLock(const UpdateFirstLock&) = delete;
  UpdateFirstLock& operator=(const UpdateFirstLock&) = delete;
  void lock_shared() { pthread_rwlock_rdlock(&rw_); }
  void unlock_shared() { pthread_rwlock_unlock(&rw_); }
  void lock() { pthread_rwlock_wrlock(&rw_); }
  void unlock() { pthread_rwlock_unlock(&rw_); }

 private:
  pthread_rwlock_t rw_;
};

// A query's view of the index: valid, and not updated, while it lives.
class MapLease {
 public:
  MapLease() = default;
  MapLease(std::shared_ptr<PlaceMap> map, UpdateFirstLock* lock) : map_(std::move(map)), lock_(lock) {
    if (lock_) lock_->lock_shared();
  }
  ~MapLease() {
    if (lock_) lock_->unlock_shared();
  }
  MapLease(MapLease&& o) noexcept : map_(std::move(o.map_)), lock_(o.lock_) { o.lock_ = nullptr; }
  MapLease& operator=(MapLease&&) = delete;
  explicit operator bool() const { return map_ != nullptr; }
  const PlaceMap* operator->() const { return map_.get(); }
  const PlaceMap& operator*() const { return *map_; }

 private:
  std::shared_ptr<PlaceMap> map_;
  UpdateFirstLock* lock_ = nullptr;
};

class MapState {
 public:
  static Result<std::unique_ptr<MapState>> Open(const StoreConfig& store, const PlaceConfig& place);
  ~MapState();

  MapStore& store() { return *store_; }
  const PlaceConfig& place_config() const { return place_; }

  // Builds the index from every committed submap and swaps it in; returns
  // the number of indexed submaps. At start-up and after removals.
  Result<size_t> Rebuild();
  // Brings the index up to the store: adds the submaps of sessions committed
  // since the last update (anywhere), or rebuilds when committed data was
  // removed. Returns the number of submaps added (all of them on a rebuild).
  Result<size_t> Refresh();
  // Calls Refresh every `period` on a background thread, so commits made
  // through other servers on a shared store become queryable here.
  void StartFollowing(std::chrono::milliseconds period);
  // Empty until the first Rebuild finished (the server is NOT_SERVING then).
  MapLease place_map() const;
  ChangeCursor cursor() const;
  // Seconds since the index was last found up to date with the store (by a
  // Rebuild or a Refresh); a follower keeps it near its period, and it grows
  // while the store cannot be read. -1 before the first.
  double index_age_s() const;
  // A read replica's lag behind the primary, as last measured by the
  // follower (ReplicationLagSeconds); -1 when unknown or not a replica.
  double replica_lag_s() const { return replica_lag_s_.load(); }

 private:
  MapState(std::unique_ptr<MapStore> store, const PlaceConfig& place) : store_(std::move(store)), place_(place) {}
  Result<size_t> RebuildLocked(const ChangeCursor& at);
  Result<size_t> RefreshLocked(const ChangeCursor& now);

  std::unique_ptr<MapStore> store_;
  PlaceConfig place_;
  std::mutex update_mu_;  // one update (Rebuild / Refresh) at a time
  mutable std::mutex snapshot_mu_;
  std::shared_ptr<PlaceMap> map_;
  mutable UpdateFirstLock index_lock_;  // queries share it; Add takes it alone
  ChangeCursor cursor_;                  // what map_ holds (under update_mu_; read under snapshot_mu_)
  std::atomic<int64_t> fresh_at_ns_{-1};  // steady clock of the last up-to-date check
  std::atomic<double> replica_lag_s_{-1};
  std::thread follower_;
  std::mutex follow_mu_;
  std::condition_variable follow_cv_;
  bool stopping_ = false;
};

}  // namespace cairn::server
