#pragma once
// Synthetic maps for the store and fleet benchmarks: a few template submaps
// (real Draco geometry and descriptors of synthetic streets, computed once
// each) stamped out as many records, on a grid for region queries.
#include <cstdio>
#include <string>
#include <vector>

#include "codec/draco_codec.h"
#include "localize/place_map.h"
#include "store/map_store.h"
#include "support/synthetic.h"

namespace cairn::bench {

struct SubmapTemplate {
  PointCloud cloud;
  std::string geometry;
  SubmapDescriptors blobs;
};

inline Result<std::vector<SubmapTemplate>> MakeTemplates(size_t points, int count, uint32_t first_seed) {
  std::vector<SubmapTemplate> out;
  for (int k = 0; k < count; ++k) {
    SubmapTemplate t;
    t.cloud = testing::Street(points, first_seed + k);
    auto geometry = EncodeDraco(t.cloud);
    if (!geometry) return MakeError(geometry.error());
    t.geometry = std::move(geometry).value();
    auto d = ComputeSubmapDescriptors(t.cloud, PlaceConfig{});
    if (!d) return MakeError(d.error());
    t.blobs = std::move(d).value();
    out.push_back(std::move(t));
  }
  return out;
}

inline SubmapRecord TemplateRecord(const SubmapTemplate& t, const std::string& session, int i, const Pose& origin) {
  SubmapRecord r;
  r.meta.id = session + "/" + std::to_string(i);
  r.meta.session_id = session;
  r.meta.origin = origin;
  r.meta.bounds_map = MapBounds(t.cloud, origin);
  r.meta.point_count = t.cloud.size();
  r.meta.time_ns = int64_t{i} * 100'000'000;
  r.geometry = t.geometry;
  r.descriptors = t.blobs.descriptors;
  r.local_features = t.blobs.local_features;
  return r;
}

// One committed session of `n` submaps on a 100-wide grid, 40 m apart
// (batches of 500, progress on stderr).
inline Status FillGrid(MapStore& store, const std::vector<SubmapTemplate>& templates, const std::string& session,
                       int n) {
  if (auto s = store.CreateSession({session, session, "bench"}); !s) return MakeError(s.error());
  std::vector<SubmapRecord> batch;
  for (int i = 0; i < n; ++i) {
    batch.push_back(TemplateRecord(templates[i % templates.size()], session, i,
                                   testing::At(40.0 * (i % 100), 40.0 * (i / 100), 0, 0.1 * i)));
    if (batch.size() == 500 || i == n - 1) {
      if (auto p = store.PutSubmaps(batch); !p) return MakeError(p.error());
      batch.clear();
      std::fprintf(stderr, "\r  map: %d / %d submaps", i + 1, n);
    }
  }
  std::fprintf(stderr, "\n");
  return store.CommitSession(session);
}

}  // namespace cairn::bench
