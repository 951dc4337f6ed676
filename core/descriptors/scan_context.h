#pragma once
// Scan Context (Kim & Kim 2018; Kim et al. T-RO 2021): a polar grid of
// per-bin maximum heights around the sensor. Its ring key (row means) is
// invariant to yaw and drives retrieval; the full descriptor compared at the
// best column shift gives the distance and the yaw between two clouds.
#include <Eigen/Core>
#include <string>
#include <string_view>

#include "common/result.h"
#include "geometry/point_cloud.h"

namespace cairn {

struct ScanContextConfig {
  int rings = 20;
  int sectors = 60;
  float max_radius_m = 80.f;
  // Heights are measured above the cloud's lowest ground level (this
  // percentile of z), not above the sensor, so sensors mounted at
  // different heights produce comparable descriptors.
  float ground_percentile = 0.01f;
  int shift_search_radius = 3;  // columns searched around the sector-key shift
  // Points above this elevation angle from the sensor origin are ignored.
  // Sensors differ most in their upward field of view (HDL-64E +2 deg,
  // OS1-64 +22.5 deg), and a submap merged over a travel window sees higher
  // than any one scan; capping every cloud to a common cone makes
  // descriptors comparable across sensors. 90 disables the cap.
  float max_elevation_deg = 90.f;
  // Ring key harmonics: 1 gives the classic key (row means). More keep the
  // magnitudes of the first harmonics of each ring's DFT over sectors,
  // still exactly invariant to column shifts (yaw) but far more selective:
  // cross-sensor, the classic 20-d key shortlists the right submap rarely
  // enough to cap Recall@1 (see README's evaluation).
  int ring_key_harmonics = 1;
};

struct ScanContext {
  Eigen::MatrixXf bins;        // rings x sectors, metres above ground (0 = empty)
  Eigen::VectorXf ring_key;    // rings x harmonics, yaw-invariant; harmonic 0 = row means
  Eigen::VectorXf sector_key;  // sectors: mean of each column
};

ScanContext ComputeScanContext(const PointCloud& cloud, const ScanContextConfig& config = {});

struct ScanContextMatch {
  float distance = 1.f;  // 1 - mean column cosine, in [0, 1]; lower is more similar
  int shift = 0;         // columns: query column (j + shift) matches candidate column j
  double yaw_rad = 0.0;  // yaw of the query frame in the candidate frame, from the shift
};

// Distance at the best shift: a coarse shift from the sector keys, then the
// full distance within +-shift_search_radius columns of it.
ScanContextMatch MatchScanContext(const ScanContext& query, const ScanContext& candidate,
                                  const ScanContextConfig& config = {});
// Full distance over every shift (exact, slower): the reference for tests.
ScanContextMatch MatchScanContextExhaustive(const ScanContext& query, const ScanContext& candidate);

// Compact blob: magic "SCX1", u16 rings, u16 sectors, f32 max radius,
// f32 metres per step, then rings x sectors u8 heights (row-major).
std::string SerializeScanContext(const ScanContext& sc, float max_radius_m);
// `harmonics` as in ScanContextConfig::ring_key_harmonics.
Result<ScanContext> DeserializeScanContext(std::string_view blob, int harmonics = 1);
// Ring key length for a configuration.
inline int RingKeySize(const ScanContextConfig& c) { return c.rings * c.ring_key_harmonics; }

}  // namespace cairn
