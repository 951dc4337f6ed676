#include "map/travel_yaw.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace cairn {

std::vector<double> EstimateTravelYaws(const std::vector<TravelSample>& samples, double min_chord_m) {
  std::vector<double> yaw(samples.size(), 0.0);
  std::map<std::string, std::vector<std::pair<int64_t, size_t>>> by_session;
  for (size_t i = 0; i < samples.size(); ++i)
    if (samples[i].origin) by_session[samples[i].session_id].push_back({samples[i].time_ns, i});
  for (auto& [session, order] : by_session) {
    std::sort(order.begin(), order.end());
    for (size_t k = 0; k < order.size(); ++k) {
      const size_t i = order[k].second;
      const size_t prev = order[k > 0 ? k - 1 : k].second, next = order[k + 1 < order.size() ? k + 1 : k].second;
      const Eigen::Vector3d chord = samples[i].origin->linear().transpose() *
                                    (samples[next].origin->translation() - samples[prev].origin->translation());
      if (chord.head<2>().norm() >= min_chord_m) yaw[i] = std::atan2(chord.y(), chord.x());
    }
  }
  return yaw;
}

}  // namespace cairn
