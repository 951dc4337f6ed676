#include "server/map_state.h"

#include <spdlog/spdlog.h>

#include "ingest/ingest.h"

namespace cairn::server {

Result<std::unique_ptr<MapState>> MapState::Open(const StoreConfig& store, const PlaceConfig& place) {
  auto s = OpenStore(store);
  if (!s) return MakeError(s.error());
  return std::unique_ptr<MapState>(new MapState(std::move(s).value(), place));
}

Result<size_t> MapState::Rebuild() {
  std::lock_guard rebuild(rebuild_mu_);
  auto map = LoadPlaceMap(*store_, place_);
  if (!map) return MakeError(map.error());
  const size_t n = (*map)->size();
  if ((*map)->stale_learned() > 0)
    spdlog::warn(
        "{} submaps were ingested with other learned weights than --learned-model; they are not in the "
        "Retriever index (re-ingest them to search them with this model)",
        (*map)->stale_learned());
  std::shared_ptr<const PlaceMap> next(std::move(map).value());
  std::lock_guard lock(snapshot_mu_);
  map_ = std::move(next);
  return n;
}

std::shared_ptr<const PlaceMap> MapState::place_map() const {
  std::lock_guard lock(snapshot_mu_);
  return map_;
}

}  // namespace cairn::server
