#include "sim/lidar.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <thread>
#include <unordered_map>

#include "sim/random.h"

namespace cairn::sim {

// ------------------------------------------------------------------ presets

namespace {
std::vector<float> Linspace(float a, float b, int n) {
  std::vector<float> v(n);
  for (int i = 0; i < n; ++i) v[i] = n == 1 ? a : a + (b - a) * i / (n - 1);
  return v;
}
}  // namespace

std::vector<std::string> LidarPresetNames() { return {"hdl64", "os1-64", "os2-128", "vlp16", "xt32"}; }

Result<LidarConfig> LidarPreset(const std::string& name) {
  LidarConfig c;
  c.name = name;
  if (name == "hdl64") {
    // Two blocks of 32 lasers: +2..-8.33 deg (1/3 deg pitch) and -8.83 down
    // to -24 (KITTI's lowest beam measures about -24, not the -24.8 spec).
    c.elevation_deg = Linspace(2.0f, -8.33f, 32);
    const auto lower = Linspace(-8.83f, -24.0f, 32);
    c.elevation_deg.insert(c.elevation_deg.end(), lower.begin(), lower.end());
    c.azimuth_steps = 2083;  // 0.173 deg at 10 Hz
    c.max_range_m = 120.0;
    c.crop_range_m = 80.0;  // as the KITTI odometry clouds
    c.range_noise_m = 0.02;
    c.min_range_m = 2.0;
    // KITTI's car roof and bonnet hide the lowest beams to front and back.
    c.ego_mask = true;
    c.ego_min = Eigen::Vector3f(-3.0f, -1.0f, -1.8f);
    c.ego_max = Eigen::Vector3f(1.6f, 1.0f, -0.6f);
  } else if (name == "os1-64") {
    c.elevation_deg = Linspace(16.6f, -16.6f, 64);
    c.azimuth_steps = 2048;
    c.max_range_m = 120.0;
    c.range_noise_m = 0.03;
    c.min_range_m = 0.5;
  } else if (name == "os2-128") {
    c.elevation_deg = Linspace(11.25f, -11.25f, 128);
    c.azimuth_steps = 2048;
    c.max_range_m = 240.0;
    c.range_noise_m = 0.025;
    c.min_range_m = 1.0;
  } else if (name == "vlp16") {
    c.elevation_deg = Linspace(15.f, -15.f, 16);
    c.azimuth_steps = 1800;
    c.max_range_m = 100.0;
    c.range_noise_m = 0.03;
    c.min_range_m = 0.5;
  } else if (name == "xt32") {
    c.elevation_deg = Linspace(15.f, -16.f, 32);
    c.azimuth_steps = 2000;
    c.max_range_m = 80.0;
    c.range_noise_m = 0.02;
    c.min_range_m = 0.3;
  } else {
    std::string known;
    for (const auto& n : LidarPresetNames()) known += (known.empty() ? "" : ", ") + n;
    return MakeError("unknown LiDAR preset '" + name + "' (known: " + known + ")");
  }
  return c;
}

// ------------------------------------------------------------------- scene

struct SimScene::Impl {
  const World* world = nullptr;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  struct Tile {
    RTCGeometry geometry = nullptr;
    std::vector<TriangleInfo> info;
    uint64_t last_used = 0;
  };
  std::unordered_map<uint64_t, Tile> cache;
  std::vector<const Tile*> slots;  // geomID -> tile of the current scene
  std::set<uint64_t> loaded;
  size_t max_cached = 400;
  size_t triangles = 0;
  size_t rebuilds = 0;
  uint64_t clock = 0;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    for (auto& [k, t] : cache)
      if (t.geometry) rtcReleaseGeometry(t.geometry);
    if (device) rtcReleaseDevice(device);
  }

  Tile& GetTile(TileKey key) {
    auto it = cache.find(key.Packed());
    if (it != cache.end()) return it->second;
    Mesh mesh = MeshTile(*world, key);
    Tile tile;
    if (!mesh.triangles.empty()) {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                            3 * sizeof(float), mesh.vertices.size()));
      for (size_t i = 0; i < mesh.vertices.size(); ++i)
        for (int k = 0; k < 3; ++k) v[3 * i + k] = mesh.vertices[i][k];
      auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(uint32_t), mesh.triangles.size()));
      for (size_t i = 0; i < mesh.triangles.size(); ++i)
        for (int k = 0; k < 3; ++k) idx[3 * i + k] = mesh.triangles[i][k];
      rtcCommitGeometry(g);
      tile.geometry = g;
      tile.info = std::move(mesh.info);
    }
    return cache.emplace(key.Packed(), std::move(tile)).first->second;
  }
};

SimScene::SimScene() : impl_(std::make_unique<Impl>()) {}
SimScene::~SimScene() = default;

Result<std::unique_ptr<SimScene>> SimScene::Create(const World& world, size_t max_cached_tiles) {
  std::unique_ptr<SimScene> s(new SimScene());
  s->impl_->world = &world;
  s->impl_->max_cached = std::max<size_t>(max_cached_tiles, 16);
  // One build thread: Embree's BVH (and so tie-breaking between coincident
  // triangles) must not depend on how many cores happen to be free.
  s->impl_->device = rtcNewDevice("threads=1");
  if (!s->impl_->device)
    return MakeError("Embree: rtcNewDevice failed (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  return s;
}

Status SimScene::Focus(const Eigen::Vector2d& xy, double radius) {
  Impl& m = *impl_;
  const World& w = *m.world;
  const double tile = w.config.tile_m;
  auto tiles_within = [&](double r) {
    std::set<uint64_t> out;
    const TileKey lo = w.TileOf(xy - Eigen::Vector2d(r, r)), hi = w.TileOf(xy + Eigen::Vector2d(r, r));
    for (int32_t ix = lo.ix; ix <= hi.ix; ++ix)
      for (int32_t iy = lo.iy; iy <= hi.iy; ++iy) {
        const Eigen::Vector2d mn(ix * tile, iy * tile);
        const Eigen::Vector2d q = xy.cwiseMax(mn).cwiseMin(mn + Eigen::Vector2d(tile, tile));
        if ((q - xy).norm() <= r) out.insert(TileKey{ix, iy}.Packed());
      }
    return out;
  };
  // Objects are binned by their base; reach over a tile edge by their size.
  const double reach = radius + 25.0;
  const std::set<uint64_t> need = tiles_within(reach);
  if (m.scene && std::includes(m.loaded.begin(), m.loaded.end(), need.begin(), need.end())) return Status::Ok();

  m.loaded = tiles_within(reach + tile);
  ++m.clock;
  RTCScene scene = rtcNewScene(m.device);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
  m.slots.clear();
  m.triangles = 0;
  for (uint64_t packed : m.loaded) {
    const TileKey key{static_cast<int32_t>(packed >> 32), static_cast<int32_t>(packed & 0xffffffffu)};
    Impl::Tile& t = m.GetTile(key);
    t.last_used = m.clock;
    if (!t.geometry) continue;
    rtcAttachGeometryByID(scene, t.geometry, static_cast<unsigned>(m.slots.size()));
    m.slots.push_back(&t);
    m.triangles += t.info.size();
  }
  rtcCommitScene(scene);
  const RTCError err = rtcGetDeviceError(m.device);
  if (err != RTC_ERROR_NONE) {
    rtcReleaseScene(scene);
    return MakeError("Embree: scene build failed (error " + std::to_string(static_cast<int>(err)) + ")");
  }
  if (m.scene) rtcReleaseScene(m.scene);
  m.scene = scene;
  ++m.rebuilds;
  // Evict least recently used tiles beyond the cache budget.
  if (m.cache.size() > m.max_cached) {
    std::vector<std::pair<uint64_t, uint64_t>> age;
    for (auto& [k, t] : m.cache)
      if (!m.loaded.count(k)) age.push_back({t.last_used, k});
    std::sort(age.begin(), age.end());
    for (size_t i = 0; i < age.size() && m.cache.size() > m.max_cached; ++i) {
      auto it = m.cache.find(age[i].second);
      if (it->second.geometry) rtcReleaseGeometry(it->second.geometry);
      m.cache.erase(it);
    }
  }
  return Status::Ok();
}

std::optional<SimScene::Hit> SimScene::Intersect(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float tnear,
                                                 float tfar) const {
  if (!impl_->scene) return std::nullopt;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = o.x(), rh.ray.org_y = o.y(), rh.ray.org_z = o.z();
  rh.ray.dir_x = d.x(), rh.ray.dir_y = d.y(), rh.ray.dir_z = d.z();
  rh.ray.tnear = tnear, rh.ray.tfar = tfar;
  rh.ray.mask = 0xffffffffu, rh.ray.flags = 0, rh.ray.time = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  Hit h;
  h.t = rh.ray.tfar;
  h.normal = Eigen::Vector3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z).normalized();
  h.info = impl_->slots[rh.hit.geomID]->info[rh.hit.primID];
  return h;
}

size_t SimScene::triangle_count() const { return impl_->triangles; }
size_t SimScene::tile_count() const { return impl_->slots.size(); }
size_t SimScene::rebuild_count() const { return impl_->rebuilds; }
const World& SimScene::world() const { return *impl_->world; }

// -------------------------------------------------------------------- scan

namespace {

struct RayOut {
  float range = 0.f;  // 0: no return
  float intensity = 0.f;
  Surface surface = Surface::kTerrain;
  uint32_t object_id = 0;
};

struct RawHit {
  bool hit = false;
  float t = 0.f;
  Eigen::Vector3f ng = Eigen::Vector3f::Zero();
  unsigned geom = 0, prim = 0;
};

template <int N>
void IntersectPacket(RTCScene scene, const Eigen::Vector3f& org, const Eigen::Vector3f* dirs, int n, float tnear,
                     float tfar, RawHit* out) {
  struct alignas(64) Packet {
    int valid[N];
  } v;
  using RH = std::conditional_t<N == 4, RTCRayHit4, std::conditional_t<N == 8, RTCRayHit8, RTCRayHit16>>;
  alignas(64) RH rh;
  for (int i = 0; i < N; ++i) {
    const bool on = i < n;
    v.valid[i] = on ? -1 : 0;
    const Eigen::Vector3f d = on ? dirs[i] : Eigen::Vector3f::UnitX();
    rh.ray.org_x[i] = org.x(), rh.ray.org_y[i] = org.y(), rh.ray.org_z[i] = org.z();
    rh.ray.dir_x[i] = d.x(), rh.ray.dir_y[i] = d.y(), rh.ray.dir_z[i] = d.z();
    rh.ray.tnear[i] = tnear, rh.ray.tfar[i] = tfar;
    rh.ray.mask[i] = 0xffffffffu, rh.ray.flags[i] = 0, rh.ray.time[i] = 0;
    rh.ray.id[i] = i;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
  }
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  if constexpr (N == 4) rtcIntersect4(v.valid, scene, &ctx, &rh);
  if constexpr (N == 8) rtcIntersect8(v.valid, scene, &ctx, &rh);
  if constexpr (N == 16) rtcIntersect16(v.valid, scene, &ctx, &rh);
  for (int i = 0; i < n; ++i) {
    out[i].hit = rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    out[i].t = rh.ray.tfar[i];
    out[i].ng = Eigen::Vector3f(rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]);
    out[i].geom = rh.hit.geomID[i];
    out[i].prim = rh.hit.primID[i];
  }
}

void Intersect1(RTCScene scene, const Eigen::Vector3f& org, const Eigen::Vector3f& d, float tnear, float tfar,
                RawHit* out) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = org.x(), rh.ray.org_y = org.y(), rh.ray.org_z = org.z();
  rh.ray.dir_x = d.x(), rh.ray.dir_y = d.y(), rh.ray.dir_z = d.z();
  rh.ray.tnear = tnear, rh.ray.tfar = tfar;
  rh.ray.mask = 0xffffffffu, rh.ray.flags = 0, rh.ray.time = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &ctx, &rh);
  out->hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
  out->t = rh.ray.tfar;
  out->ng = Eigen::Vector3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  out->geom = rh.hit.geomID;
  out->prim = rh.hit.primID;
}

bool RayHitsBox(const Eigen::Vector3f& d, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  float t0 = 0.f, t1 = 1e9f;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12f) {
      if (0.f < lo[k] || 0.f > hi[k]) return false;
      continue;
    }
    float a = lo[k] / d[k], b = hi[k] / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1;
}

// Purposes of per-ray random draws.
enum : uint64_t { kDrop = 1, kNoise, kPass, kIntensity, kWeatherHit, kWeatherRange, kWeatherInt, kGlass };

}  // namespace

Scan SimulateScan(const SimScene& scene, const Pose& sensor_pose, const LidarConfig& lidar, const ScanConfig& cfg) {
  const SimScene::Impl& m = *scene.impl_;
  const int rings = static_cast<int>(lidar.elevation_deg.size());
  const int cols = lidar.azimuth_steps;
  std::vector<RayOut> rays(static_cast<size_t>(rings) * cols);
  const Eigen::Matrix3f R = sensor_pose.linear().cast<float>();
  const Eigen::Vector3f org = sensor_pose.translation().cast<float>();
  std::vector<float> ce(rings), se(rings);
  for (int r = 0; r < rings; ++r) {
    const double e = lidar.elevation_deg[r] * M_PI / 180.0;
    ce[r] = static_cast<float>(std::cos(e));
    se[r] = static_cast<float>(std::sin(e));
  }
  const float tfar =
      static_cast<float>(lidar.crop_range_m > 0 ? std::min(lidar.crop_range_m, lidar.max_range_m) : lidar.max_range_m) +
      1.f;
  const float tnear = static_cast<float>(lidar.min_range_m);
  const int packet = cfg.packet == 4 || cfg.packet == 8 || cfg.packet == 16 ? cfg.packet : 1;

  // Turns a raw hit into a return: pass-through, reach, dropout, noise, intensity.
  auto shade = [&](int ring, int col, const Eigen::Vector3f& dir_map, RawHit h, RayOut* out) {
    const uint64_t key = Hash(cfg.seed, cfg.scan_index, ring, col);
    float t_start = tnear;
    for (int bounce = 0; h.hit && !cfg.ideal && bounce < 3; ++bounce) {
      const TriangleInfo& info = m.slots[h.geom]->info[h.prim];
      const double pass = info.surface == Surface::kFoliage ? 0.25
                          : info.surface == Surface::kHedge ? 0.12
                          : (info.flags & kPorous)          ? 0.65
                                                            : 0.0;
      if (pass == 0.0 || Unit(Hash(key, kPass, bounce)) >= pass) break;
      t_start = h.t + 0.05f;
      Intersect1(m.scene, org, dir_map, t_start, tfar, &h);
    }
    float range = 0.f, intensity = 0.f;
    Surface surf = Surface::kTerrain;
    uint32_t obj = 0;
    if (h.hit) {
      const TriangleInfo& info = m.slots[h.geom]->info[h.prim];
      const Eigen::Vector3f n = h.ng.normalized();
      const float cosi = std::max(0.02f, std::abs(n.dot(dir_map)));
      float refl = info.reflectivity;
      bool keep = true;
      if (!cfg.ideal) {
        double drop = lidar.dropout + lidar.grazing_dropout * std::pow(1.0 - cosi, 4.0);
        if (info.surface == Surface::kCarGlass) {
          drop += 0.45;
        } else if ((info.flags & kHasWindows) && std::abs(n.z()) < 0.3f && info.pattern > 0) {
          // Window grid on the facade: glass mostly mirrors the beam away.
          const Eigen::Vector3f p = org + h.t * dir_map;
          const Eigen::Vector2f tan(-n.y(), n.x());
          const float u = tan.dot(p.head<2>()) / info.pattern;
          const float v = (p.z() + 1000.f) / 3.0f;
          if (u - std::floor(u) > 0.25f && v - std::floor(v) > 0.35f && v - std::floor(v) < 0.85f) {
            drop += 0.25;
            refl *= 0.3f;
          }
        }
        // Reach shrinks for dark and grazing targets (power ~ rho cos / r^2).
        const double reach = lidar.max_range_m * std::min(1.0, std::sqrt(refl * cosi / 0.12));
        keep = Unit(Hash(key, kDrop)) >= drop && h.t <= reach;
      }
      if (keep) {
        range = h.t + (cfg.ideal ? 0.f : static_cast<float>(lidar.range_noise_m * Gaussian(Hash(key, kNoise))));
        const double g = 0.62 + 0.45 * cosi;
        const double noise = cfg.ideal ? 1.0 : std::exp(lidar.intensity_noise * Gaussian(Hash(key, kIntensity)));
        intensity = static_cast<float>(refl * g * noise);
        surf = info.surface;
        obj = info.object_id;
      }
    }
    if (!cfg.ideal && cfg.weather.rate > 0 && Unit(Hash(key, kWeatherHit)) < cfg.weather.rate) {
      const double r = lidar.min_range_m - cfg.weather.mean_range_m * std::log(1.0 - Unit(Hash(key, kWeatherRange)));
      if (r < cfg.weather.max_range_m && (range == 0.f || r < range)) {
        range = static_cast<float>(r);
        intensity = static_cast<float>(Uniform(Hash(key, kWeatherInt), 0.0, 0.08));
        surf = Surface::kWeather;
        obj = 0;
      }
    }
    const double crop = lidar.crop_range_m > 0 ? lidar.crop_range_m : lidar.max_range_m;
    if (range > 0.f && (range < lidar.min_range_m || range > crop)) range = 0.f;
    out->range = range;
    out->intensity = std::clamp(intensity, 0.f, lidar.intensity_max);
    out->surface = surf;
    out->object_id = obj;
  };

  auto cast_columns = [&](int c0, int c1) {
    std::vector<Eigen::Vector3f> ds(rings), dm(rings);
    std::vector<RawHit> hits(rings);
    std::vector<int> live(rings);
    for (int col = c0; col < c1; ++col) {
      const double az = 2.0 * M_PI * col / cols - M_PI;
      if (std::abs(az) > 0.5 * lidar.fov_deg * M_PI / 180.0) continue;  // blocked: no returns
      const float ca = static_cast<float>(std::cos(az)), sa = static_cast<float>(std::sin(az));
      int n = 0;
      for (int r = 0; r < rings; ++r) {
        ds[r] = Eigen::Vector3f(ce[r] * ca, ce[r] * sa, se[r]);
        if (lidar.ego_mask && RayHitsBox(ds[r], lidar.ego_min, lidar.ego_max)) continue;
        live[n] = r;
        dm[n] = R * ds[r];
        ++n;
      }
      for (int i = 0; i < n; i += packet) {
        const int k = std::min(packet, n - i);
        if (packet == 4)
          IntersectPacket<4>(m.scene, org, &dm[i], k, tnear, tfar, &hits[i]);
        else if (packet == 8)
          IntersectPacket<8>(m.scene, org, &dm[i], k, tnear, tfar, &hits[i]);
        else if (packet == 16)
          IntersectPacket<16>(m.scene, org, &dm[i], k, tnear, tfar, &hits[i]);
        else
          Intersect1(m.scene, org, dm[i], tnear, tfar, &hits[i]);
      }
      for (int i = 0; i < n; ++i) {
        const int r = live[i];
        RayOut& out = rays[static_cast<size_t>(r) * cols + col];
        shade(r, col, dm[i], hits[i], &out);
      }
    }
  };

  if (m.scene) {
    const int threads = std::clamp(cfg.threads, 1, 64);
    if (threads == 1) {
      cast_columns(0, cols);
    } else {
      std::vector<std::thread> pool;
      const int chunk = (cols + threads - 1) / threads;
      for (int t = 0; t < threads; ++t)
        pool.emplace_back(cast_columns, std::min(cols, t * chunk), std::min(cols, (t + 1) * chunk));
      for (auto& th : pool) th.join();
    }
  }

  Scan scan;
  size_t count = 0;
  for (const RayOut& r : rays) count += r.range > 0.f;
  scan.cloud.reserve(count);
  scan.cloud.ring.reserve(count);
  scan.cloud.time_s.reserve(count);
  scan.surface.reserve(count);
  scan.object_id.reserve(count);
  for (int r = 0; r < rings; ++r) {
    for (int col = 0; col < cols; ++col) {
      const RayOut& o = rays[static_cast<size_t>(r) * cols + col];
      if (o.range <= 0.f) continue;
      const double az = 2.0 * M_PI * col / cols - M_PI;
      const Eigen::Vector3f d(ce[r] * static_cast<float>(std::cos(az)), ce[r] * static_cast<float>(std::sin(az)),
                              se[r]);
      scan.cloud.push_back(d * o.range, o.intensity);
      scan.cloud.ring.push_back(static_cast<uint16_t>(r));
      scan.cloud.time_s.push_back(static_cast<float>(col / (cols * lidar.rotation_hz)));
      scan.surface.push_back(o.surface);
      scan.object_id.push_back(o.object_id);
    }
  }
  return scan;
}

}  // namespace cairn::sim
