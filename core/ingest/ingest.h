#pragma once
// Turns built submaps into store records: Draco-encoded geometry plus the
// metadata the store indexes. Shared by the ingest tools and (later) the
// server's IngestScans, so both store byte-identical records for the same
// scans, which is what makes re-running an ingest idempotent.
#include <memory>
#include <string>

#include "codec/draco_codec.h"
#include "localize/camera_localizer.h"
#include "localize/place_map.h"
#include "map/submap_builder.h"
#include "store/map_store.h"

namespace cairn {

// "<session>/<sequence as 6 digits>": stable, sortable, client-reproducible.
std::string SubmapId(const std::string& session_id, uint64_t sequence);

// Encodes the geometry and, unless `place` is null, computes the place
// descriptors and local features stored with it, and those of the camera
// keyframes in `frames` (placed in the submap frame) when given.
Result<SubmapRecord> MakeSubmapRecord(const BuiltSubmap& built, const std::string& session_id,
                                      const DracoEncodeConfig& codec = {}, const PlaceConfig* place = nullptr,
                                      const std::vector<CameraFrame>* frames = nullptr);

// The registration target of a stored submap for `config`: the cloud stored
// at ingest (kRegistrationKind) when it was prepared as config.gicp asks,
// else the geometry decoded and prepared.
Result<GicpCloud> RegistrationTarget(const SubmapRecord& record, const PlaceConfig& config);

// The ListSubmapBlobs filter of an index build: every blob but the large
// ones a query reads per submap (kRegistrationKind).
SubmapFilter IndexBlobs();

// The query-side map of every committed submap in `store`, with geometry
// decoded from the store on demand.
Result<std::unique_ptr<PlaceMap>> LoadPlaceMap(MapStore& store, const PlaceConfig& config = {});

}  // namespace cairn
