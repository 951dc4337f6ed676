#pragma once
// The server's map: the store and the query index built from it. Queries
// take a snapshot (shared_ptr) of the index, so a rebuild after a commit
// swaps in a new index without blocking or invalidating queries in flight.
#include <memory>
#include <mutex>

#include "localize/place_map.h"
#include "store/map_store.h"

namespace cairn::server {

class MapState {
 public:
  static Result<std::unique_ptr<MapState>> Open(const StoreConfig& store, const PlaceConfig& place);

  MapStore& store() { return *store_; }
  const PlaceConfig& place_config() const { return place_; }

  // Rebuilds the index from every committed submap and swaps it in. A full
  // rebuild costs O(map) per commit (descriptor blobs only, no geometry);
  // incremental extension is the next step once maps grow large.
  // Rebuilds are serialised; returns the number of indexed submaps.
  Result<size_t> Rebuild();
  // Null until the first Rebuild finished (the server is NOT_SERVING then).
  std::shared_ptr<const PlaceMap> place_map() const;

 private:
  MapState(std::unique_ptr<MapStore> store, const PlaceConfig& place) : store_(std::move(store)), place_(place) {}

  std::unique_ptr<MapStore> store_;
  PlaceConfig place_;
  std::mutex rebuild_mu_;
  mutable std::mutex snapshot_mu_;
  std::shared_ptr<const PlaceMap> map_;
};

}  // namespace cairn::server
