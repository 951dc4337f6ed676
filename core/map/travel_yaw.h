#pragma once
// Direction of travel of submaps sent without one: the chord between each
// submap's neighbours in time among the same session's submaps (one
// neighbour at the ends), in the submap's own frame.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "geometry/pose.h"

namespace cairn {

struct TravelSample {
  std::string session_id;
  int64_t time_ns = 0;
  std::optional<Pose> origin;  // unset: no usable origin (gets 0)
};

// Radians per sample; 0 for a sample alone in its session, without origin,
// or whose neighbours lie under `min_chord_m` apart.
std::vector<double> EstimateTravelYaws(const std::vector<TravelSample>& samples, double min_chord_m = 1.0);

}  // namespace cairn
