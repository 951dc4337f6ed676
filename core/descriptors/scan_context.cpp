#include "descriptors/scan_context.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

namespace cairn {
namespace {

constexpr float kHeightStep = 0.125f;  // u8 quantization: 0 .. 31.9 m

bool SameShape(const ScanContext& a, const ScanContext& b) {
  return a.bins.rows() == b.bins.rows() && a.bins.cols() == b.bins.cols() && a.bins.cols() > 0 &&
         a.sector_key.size() == a.bins.cols() && b.sector_key.size() == b.bins.cols();
}

Eigen::VectorXf ColumnNorms(const Eigen::MatrixXf& bins) {
  Eigen::VectorXf n(bins.cols());
  for (Eigen::Index j = 0; j < bins.cols(); ++j) n[j] = bins.col(j).norm();
  return n;
}

// The mean cosine distance of the columns, q turned by `shift` sectors; the
// columns' norms are computed once per match (qn, cn), not once per shift.
float ColumnDistance(const Eigen::MatrixXf& q, const Eigen::VectorXf& qn, const Eigen::MatrixXf& c,
                     const Eigen::VectorXf& cn, int shift) {
  const int sectors = static_cast<int>(c.cols());
  double sum = 0;
  int used = 0;
  for (int j = 0, k = shift; j < sectors; ++j, k = k + 1 == sectors ? 0 : k + 1) {  // k = (j + shift) % sectors
    const float na = qn[k], nb = cn[j];
    if (na == 0.f || nb == 0.f) continue;
    sum += q.col(k).dot(c.col(j)) / (na * nb);
    ++used;
  }
  return used ? static_cast<float>(1.0 - sum / used) : 1.f;
}

double YawFromShift(int shift, int sectors) {
  double yaw = -2.0 * M_PI * shift / sectors;
  while (yaw <= -M_PI) yaw += 2 * M_PI;
  while (yaw > M_PI) yaw -= 2 * M_PI;
  return yaw;
}

void FillKeys(ScanContext* sc, int harmonics) {
  const Eigen::Index rings = sc->bins.rows(), sectors = sc->bins.cols();
  harmonics = std::clamp<int>(harmonics, 1, static_cast<int>(sectors / 2));
  sc->ring_key.resize(rings * harmonics);
  for (Eigen::Index r = 0; r < rings; ++r)
    for (int h = 0; h < harmonics; ++h) {
      // |DFT_h| / sectors: h = 0 is the row mean; magnitudes ignore shifts.
      double re = 0, im = 0;
      for (Eigen::Index s = 0; s < sectors; ++s) {
        const double a = 2 * M_PI * h * s / sectors;
        re += sc->bins(r, s) * std::cos(a);
        im -= sc->bins(r, s) * std::sin(a);
      }
      sc->ring_key[r * harmonics + h] = static_cast<float>(std::hypot(re, im) / sectors);
    }
  // Unit length: sensors differ in how high and how densely they see, which
  // scales every bin; the key should compare shapes, as the cosine distance does.
  const float norm = sc->ring_key.norm();
  if (norm > 0.f) sc->ring_key /= norm;
  sc->sector_key = sc->bins.colwise().mean().transpose();
}

}  // namespace

ScanContext ComputeScanContext(const PointCloud& cloud, const ScanContextConfig& config) {
  ScanContext sc;
  sc.bins = Eigen::MatrixXf::Zero(config.rings, config.sectors);
  const float r_max = config.max_radius_m;
  std::vector<float> z;
  z.reserve(cloud.size());
  for (const auto& p : cloud.xyz)
    if (p.head<2>().squaredNorm() < r_max * r_max) z.push_back(p.z());
  if (z.empty()) {
    FillKeys(&sc, config.ring_key_harmonics);
    return sc;
  }
  const size_t k = static_cast<size_t>(config.ground_percentile * (z.size() - 1));
  std::nth_element(z.begin(), z.begin() + k, z.end());
  const float ground = z[k];
  const float tan_max = config.max_elevation_deg >= 90.f
                            ? std::numeric_limits<float>::infinity()
                            : std::tan(config.max_elevation_deg * static_cast<float>(M_PI) / 180.f);
  const float ring_scale = config.rings / r_max;
  const float sector_scale = config.sectors / (2.f * static_cast<float>(M_PI));
  for (const auto& p : cloud.xyz) {
    const float r = p.head<2>().norm();
    if (r >= r_max || r <= 0.f || p.z() > r * tan_max) continue;
    float angle = std::atan2(p.y(), p.x());
    if (angle < 0) angle += 2.f * static_cast<float>(M_PI);
    const int ring = std::min(static_cast<int>(r * ring_scale), config.rings - 1);
    const int sector = std::min(static_cast<int>(angle * sector_scale), config.sectors - 1);
    const float h = std::max(p.z() - ground, 0.f);
    float& bin = sc.bins(ring, sector);
    bin = std::max(bin, h);
  }
  FillKeys(&sc, config.ring_key_harmonics);
  return sc;
}

ScanContextMatch MatchScanContext(const ScanContext& query, const ScanContext& candidate,
                                  const ScanContextConfig& config) {
  const int sectors = static_cast<int>(candidate.bins.cols());
  if (!SameShape(query, candidate)) return {};  // descriptors of another layout do not match
  // Coarse: align the sector keys (one vector per cloud, cheap).
  int coarse = 0;
  float best_key = std::numeric_limits<float>::max();
  const Eigen::VectorXf& qk = query.sector_key;
  const Eigen::VectorXf& ck = candidate.sector_key;
  for (int s = 0; s < sectors; ++s) {
    // key[(j + s) % sectors] in two runs, j before and after the wrap: no
    // division per element, the sum in the same order.
    float d = 0;
    for (int j = 0; j < sectors - s; ++j) d += (qk[j + s] - ck[j]) * (qk[j + s] - ck[j]);
    for (int j = sectors - s; j < sectors; ++j) d += (qk[j + s - sectors] - ck[j]) * (qk[j + s - sectors] - ck[j]);
    if (d < best_key) best_key = d, coarse = s;
  }
  const Eigen::VectorXf qn = ColumnNorms(query.bins), cn = ColumnNorms(candidate.bins);
  ScanContextMatch best;
  for (int o = -config.shift_search_radius; o <= config.shift_search_radius; ++o) {
    const int s = ((coarse + o) % sectors + sectors) % sectors;
    const float d = ColumnDistance(query.bins, qn, candidate.bins, cn, s);
    if (d < best.distance) best.distance = d, best.shift = s;
  }
  best.yaw_rad = YawFromShift(best.shift, sectors);
  return best;
}

ScanContextMatch MatchScanContextExhaustive(const ScanContext& query, const ScanContext& candidate) {
  const int sectors = static_cast<int>(candidate.bins.cols());
  if (!SameShape(query, candidate)) return {};
  const Eigen::VectorXf qn = ColumnNorms(query.bins), cn = ColumnNorms(candidate.bins);
  ScanContextMatch best;
  for (int s = 0; s < sectors; ++s) {
    const float d = ColumnDistance(query.bins, qn, candidate.bins, cn, s);
    if (d < best.distance) best.distance = d, best.shift = s;
  }
  best.yaw_rad = YawFromShift(best.shift, sectors);
  return best;
}

std::string SerializeScanContext(const ScanContext& sc, float max_radius_m) {
  const uint16_t rings = static_cast<uint16_t>(sc.bins.rows()), sectors = static_cast<uint16_t>(sc.bins.cols());
  std::string out(16 + static_cast<size_t>(rings) * sectors, '\0');
  std::memcpy(out.data(), "SCX1", 4);
  std::memcpy(out.data() + 4, &rings, 2);
  std::memcpy(out.data() + 6, &sectors, 2);
  std::memcpy(out.data() + 8, &max_radius_m, 4);
  std::memcpy(out.data() + 12, &kHeightStep, 4);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < sectors; ++s)
      out[16 + r * sectors + s] =
          static_cast<char>(std::clamp(static_cast<int>(std::lround(sc.bins(r, s) / kHeightStep)), 0, 255));
  return out;
}

Result<ScanContext> DeserializeScanContext(std::string_view blob, int harmonics) {
  if (blob.size() < 16 || std::memcmp(blob.data(), "SCX1", 4) != 0)
    return MakeError("scan context blob: bad magic or shorter than its 16-byte header");
  uint16_t rings, sectors;
  float radius, step;
  std::memcpy(&rings, blob.data() + 4, 2);
  std::memcpy(&sectors, blob.data() + 6, 2);
  std::memcpy(&radius, blob.data() + 8, 4);
  std::memcpy(&step, blob.data() + 12, 4);
  if (rings == 0 || sectors == 0 || rings > 1024 || sectors > 1024 || !(step > 0))
    return MakeError("scan context blob: invalid shape or step");
  if (blob.size() != 16 + static_cast<size_t>(rings) * sectors)
    return MakeError("scan context blob: size does not match rings x sectors");
  ScanContext sc;
  sc.bins.resize(rings, sectors);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < sectors; ++s) sc.bins(r, s) = static_cast<unsigned char>(blob[16 + r * sectors + s]) * step;
  FillKeys(&sc, harmonics);
  return sc;
}

}  // namespace cairn
