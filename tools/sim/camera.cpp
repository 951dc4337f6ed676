#include "sim/camera.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <thread>

#include "sim/random.h"

namespace cairn::sim {

using V3 = Eigen::Vector3f;

// ------------------------------------------------------------------ config

Pose CameraMount(double forward_m, double down_m, double pitch_down_deg) {
  // Columns: the camera's x (right), y (down), z (forward) in the sensor frame.
  Eigen::Matrix3d base;
  base.col(0) = -Eigen::Vector3d::UnitY();
  base.col(1) = -Eigen::Vector3d::UnitZ();
  base.col(2) = Eigen::Vector3d::UnitX();
  // Pitching down turns the optical axis (z) toward the image's down (+y).
  const Eigen::Matrix3d pitch(Eigen::AngleAxisd(-pitch_down_deg * M_PI / 180.0, Eigen::Vector3d::UnitX()));
  Pose p = Pose::Identity();
  p.linear() = base * pitch;
  p.translation() = Eigen::Vector3d(forward_m, 0.0, -down_m);
  return p;
}

double CameraConfig::fx() const { return 0.5 * width / std::tan(0.5 * hfov_deg * M_PI / 180.0); }

Status CheckCameraConfig(const CameraConfig& c) {
  if (c.width < 16 || c.height < 16 || c.width > 16384 || c.height > 16384)
    return MakeError("camera: image size must be 16..16384 pixels a side");
  if (!(c.hfov_deg > 1.0 && c.hfov_deg < 170.0)) return MakeError("camera: hfov_deg must be in (1, 170)");
  if (!(c.near_m > 0.0 && c.far_m > c.near_m)) return MakeError("camera: need 0 < near_m < far_m");
  const Eigen::Matrix3d r = c.camera_in_sensor.linear();
  if (!(r.transpose() * r).isIdentity(1e-6) || r.determinant() < 0)
    return MakeError("camera: camera_in_sensor must be a proper rotation");
  return Status::Ok();
}

Eigen::Matrix3d CameraIntrinsics(const CameraConfig& c) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = c.fx();
  k(1, 1) = c.fy();
  k(0, 2) = c.cx();
  k(1, 2) = c.cy();
  return k;
}

Pose VeloToCamera(const CameraConfig& c) { return c.camera_in_sensor.inverse(); }

// -------------------------------------------------------------------- looks

std::vector<std::string> CameraLookPresetNames() { return {"day", "dusk", "overcast"}; }

Result<CameraLook> CameraLookPreset(const std::string& name) {
  CameraLook l;  // the defaults are "day"
  l.name = name;
  if (name == "day") return l;
  if (name == "dusk") {
    l.sun_azimuth_deg = 250.0;
    l.sun_elevation_deg = 7.0;
    l.sun_rgb = {0.85, 0.45, 0.20};
    l.ambient_rgb = {0.10, 0.11, 0.17};
    l.sky_zenith = {0.08, 0.12, 0.30};
    l.sky_horizon = {0.80, 0.45, 0.26};
    l.haze_m = 900.0;
    l.exposure = 2.0;
    l.white_balance = {0.92, 1.0, 1.12};  // auto white balance corrects part of the orange
    l.noise_sigma_dn = 3.0;               // higher gain, more noise
    l.jpeg_quality = 85;
    return l;
  }
  if (name == "overcast") {
    l.sun_azimuth_deg = 160.0;
    l.sun_elevation_deg = 40.0;
    l.sun_rgb = {0.10, 0.10, 0.10};  // a faint direction, no shadows
    l.ambient_rgb = {0.62, 0.64, 0.67};
    l.sky_zenith = {0.60, 0.62, 0.66};
    l.sky_horizon = {0.74, 0.75, 0.77};
    l.haze_m = 600.0;
    l.shadows = false;
    l.exposure = 0.9;
    l.white_balance = {1.0, 1.0, 0.97};
    l.noise_sigma_dn = 2.0;
    l.jpeg_quality = 90;
    return l;
  }
  std::string known;
  for (const auto& n : CameraLookPresetNames()) known += (known.empty() ? "" : ", ") + n;
  return MakeError("unknown lighting '" + name + "' (known: " + known + ")");
}

CameraLook JitterLook(const CameraLook& look, uint64_t seed) {
  Stream r(Hash(seed, 0x100cull));
  CameraLook l = look;
  l.sun_azimuth_deg = std::fmod(look.sun_azimuth_deg + r.Uniform(-40.0, 40.0) + 360.0, 360.0);
  l.sun_elevation_deg = std::clamp(look.sun_elevation_deg * r.Uniform(0.75, 1.25), 3.0, 80.0);
  l.exposure = look.exposure * r.Uniform(0.8, 1.25);
  l.ambient_rgb = look.ambient_rgb * r.Uniform(0.85, 1.15);
  for (int k = 0; k < 3; ++k) l.white_balance[k] = look.white_balance[k] * r.Uniform(0.93, 1.07);
  l.noise_sigma_dn = look.noise_sigma_dn * r.Uniform(0.8, 1.3);
  l.jpeg_quality = std::clamp(look.jpeg_quality + r.Int(-5, 5), 1, 100);
  return l;
}

Eigen::Vector3d SunDirection(const CameraLook& l) {
  const double az = l.sun_azimuth_deg * M_PI / 180.0, el = l.sun_elevation_deg * M_PI / 180.0;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

// ---------------------------------------------------------- pattern helpers

namespace {

float SmoothF(float x) {
  x = std::clamp(x, 0.f, 1.f);
  return x * x * (3.f - 2.f * x);
}

float Rand(uint64_t h) { return static_cast<float>(Unit(h)); }

// Value noise in [-1, 1] on a unit lattice.
float Noise2(uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const float tx = SmoothF(static_cast<float>(x - fx)), ty = SmoothF(static_cast<float>(y - fy));
  auto v = [&](int64_t a, int64_t b) { return 2.f * Rand(Hash(seed, a, b)) - 1.f; };
  return (v(ix, iy) * (1 - tx) + v(ix + 1, iy) * tx) * (1 - ty) +
         (v(ix, iy + 1) * (1 - tx) + v(ix + 1, iy + 1) * tx) * ty;
}

float Noise3(uint64_t seed, double x, double y, double z) {
  const double fz = std::floor(z);
  const float tz = SmoothF(static_cast<float>(z - fz));
  const auto iz = static_cast<int64_t>(fz);
  return Noise2(Hash(seed, iz), x, y) * (1 - tz) + Noise2(Hash(seed, iz + 1), x, y) * tz;
}

// How much of a pattern of feature size `size` survives a pixel footprint
// `f` (the box-filtered contrast, as a mip level would keep it).
float Fade(float f, float size) { return std::clamp(1.f - f / size, 0.f, 1.f); }

// Fraction of [x - f/2, x + f/2] covered by [a, b].
float BoxCoverage(double x, double a, double b, double f) {
  if (f < 1e-5) return x >= a && x < b ? 1.f : 0.f;
  const double lo = std::max(a, x - 0.5 * f), hi = std::min(b, x + 0.5 * f);
  return static_cast<float>(std::clamp((hi - lo) / f, 0.0, 1.0));
}

// Fraction of [x - f/2, x + f/2] covered by lines of width w centred on
// multiples of `period` (mortar, joints, wires): a box-filtered pulse train.
float LineCoverage(double x, double period, double w, double f) {
  x += 0.5 * w;
  auto integral = [&](double y) {
    const double k = std::floor(y / period);
    return k * w + std::min(y - k * period, w);
  };
  if (f < 1e-5) return x - std::floor(x / period) * period < w ? 1.f : 0.f;
  return static_cast<float>(std::clamp((integral(x + 0.5 * f) - integral(x - 0.5 * f)) / f, 0.0, 1.0));
}

V3 Mix(const V3& a, const V3& b, float t) { return a + (b - a) * t; }

// Shape parameters of an object: equal for the objects that a repeated block
// template lays out, so look-alike places also look alike to a camera.
uint64_t ShapeKey(const WorldObject& o) {
  uint32_t b[4];
  std::memcpy(&b[0], &o.size.x(), 4);
  std::memcpy(&b[1], &o.size.y(), 4);
  std::memcpy(&b[2], &o.size.z(), 4);
  std::memcpy(&b[3], &o.extra, 4);
  return Hash(0xa99ea1ull, static_cast<uint64_t>(o.kind), o.variant, b[0], b[1], b[2], b[3]);
}

// Cars are each their own (a revisit's new car gets a new id and colour).
uint64_t AppearanceKey(const WorldObject& o) {
  return o.kind == ObjectKind::kCar ? Hash(ShapeKey(o), o.id) : ShapeKey(o);
}

template <size_t N>
V3 Pick(const std::array<V3, N>& palette, uint64_t h) {
  return palette[h % N];
}

// A surface point in the object's frame, with the facade coordinates of
// vertical faces: h runs along the face, half is the face's half width.
struct Local {
  V3 p, n;
  float f = 0.f;
  double h = 0.0, half = 0.0;
  int face = 0;  // 0..3: +y, -y, +x, -x; 4: top, 5: bottom
};

Local MakeLocal(const SurfacePoint& s, const WorldObject& o) {
  Local l;
  l.p = ToObjectFrame(o, s.p);
  const float c = std::cos(o.yaw), sn = std::sin(o.yaw);
  l.n = V3(c * s.n.x() + sn * s.n.y(), -sn * s.n.x() + c * s.n.y(), s.n.z());
  l.f = s.footprint_m;
  if (l.n.z() > 0.7f) {
    l.face = 4;
  } else if (l.n.z() < -0.7f) {
    l.face = 5;
  } else if (std::abs(l.n.y()) >= std::abs(l.n.x())) {
    l.face = l.n.y() > 0 ? 0 : 1;
    l.h = l.n.y() > 0 ? l.p.x() : -l.p.x();
    l.half = 0.5 * o.size.x();
  } else {
    l.face = l.n.x() > 0 ? 2 : 3;
    l.h = l.n.x() > 0 ? -l.p.y() : l.p.y();
    l.half = 0.5 * o.size.y();
  }
  return l;
}

// ------------------------------------------------------------- materials

V3 Bricks(uint64_t key, double h, double z, float f, const V3& brick, const V3& mortar, double course, double len) {
  const double row = std::floor(z / course);
  const double off = std::fmod(row, 2.0) != 0.0 ? 0.5 * len : 0.0;
  const double col = std::floor((h + off) / len);
  const float joint =
      1.f - (1.f - LineCoverage(z, course, 0.15 * course, f)) * (1.f - LineCoverage(h + off, len, 0.05 * len, f));
  const float jitter = (Rand(Hash(key, 0xb1ull, static_cast<int64_t>(row), static_cast<int64_t>(col))) - 0.5f) * 0.4f *
                       Fade(f, static_cast<float>(course));
  return Mix(brick * (1.f + jitter), mortar, joint);
}

V3 Plaster(uint64_t key, double h, double z, float f, const V3& base) {
  const float n = 0.06f * Noise2(key, h / 1.3, z / 1.3) + 0.04f * Noise2(key + 1, h / 0.35, z / 0.35) * Fade(f, 0.35f);
  const float stain = 0.12f * std::max(0.f, Noise2(key + 2, h / 0.7, z / 5.0));  // rain streaks
  return base * (1.f + n - stain);
}

Material Facade(const WorldObject& o, const Local& l, const TriangleInfo& info) {
  const uint64_t key = ShapeKey(o);
  Stream st(Hash(key, 0xfacadeull));
  const bool brick = st.Chance(0.45);
  static const std::array<V3, 4> kBrick = {V3(0.30f, 0.10f, 0.06f), V3(0.40f, 0.20f, 0.10f), V3(0.18f, 0.08f, 0.05f),
                                           V3(0.45f, 0.32f, 0.18f)};
  static const std::array<V3, 7> kPlaster = {V3(0.70f, 0.62f, 0.45f), V3(0.74f, 0.73f, 0.69f), V3(0.48f, 0.48f, 0.48f),
                                             V3(0.72f, 0.58f, 0.28f), V3(0.68f, 0.38f, 0.28f), V3(0.42f, 0.52f, 0.62f),
                                             V3(0.44f, 0.50f, 0.36f)};
  static const std::array<V3, 4> kFrame = {V3(0.75f, 0.75f, 0.72f), V3(0.08f, 0.05f, 0.03f), V3(0.28f, 0.28f, 0.30f),
                                           V3(0.70f, 0.68f, 0.60f)};
  const V3 wall_base = brick ? Pick(kBrick, st.Next()) * static_cast<float>(st.Uniform(0.85, 1.15))
                             : Pick(kPlaster, st.Next()) * static_cast<float>(st.Uniform(0.9, 1.1));
  const V3 frame = Pick(kFrame, st.Next());
  const double spacing = info.pattern > 0.5f ? info.pattern : 3.0;
  const double ww = spacing * st.Uniform(0.38, 0.6), wh = st.Uniform(1.2, 1.7), sill = st.Uniform(0.8, 1.0);
  const double fw = st.Uniform(0.06, 0.1);
  const bool mullion = st.Chance(0.6);
  const float f = l.f;
  const double z = l.p.z(), h = l.h;
  const double top = o.size.z() + 0.3;  // walls rise from the sunk base

  V3 wall =
      brick ? Bricks(key, h, z, f, wall_base, V3(0.42f, 0.40f, 0.37f), 0.075, 0.225) : Plaster(key, h, z, f, wall_base);
  if (!brick) wall = Mix(wall, wall_base * 1.2f, LineCoverage(z - 0.3, 3.0, 0.18, f));  // cornice at each floor
  wall = Mix(wall, V3(0.16f, 0.16f, 0.17f), BoxCoverage(z, -1.0, 0.55, f));             // plinth
  Material m;
  m.albedo = wall;
  if (l.face > 3 || z > top) return m;  // gable ends carry no windows

  const int floor_k = static_cast<int>(std::floor((z - 0.3) / 3.0));
  const double zf = z - 0.3 - 3.0 * floor_k;
  const double col = std::round(h / spacing), dh = h - col * spacing;
  if (floor_k < 0) return m;
  if (floor_k == 0 && col == 0 && l.face < 2) {  // front door, centred on the long faces
    const float cd = BoxCoverage(dh, -0.55, 0.55, f) * BoxCoverage(zf, -0.3, 2.2, f);
    const float panel = BoxCoverage(dh, -0.42, 0.42, f) * BoxCoverage(zf, 0.15, 2.05, f);
    const V3 door = st.Chance(0.5) ? V3(0.20f, 0.09f, 0.04f) : V3(0.03f, 0.12f, 0.08f);
    m.albedo = Mix(Mix(wall, frame, cd), door, panel);
    return m;
  }
  if (std::abs(col * spacing) + 0.5 * ww > l.half - 0.5) return m;
  if (0.3 + 3.0 * floor_k + sill + wh > top - 0.3) return m;
  const float outer = BoxCoverage(dh, -0.5 * ww, 0.5 * ww, f) * BoxCoverage(zf, sill, sill + wh, f);
  if (outer <= 0.f) {
    const float ledge = BoxCoverage(dh, -0.5 * ww - 0.06, 0.5 * ww + 0.06, f) * BoxCoverage(zf, sill - 0.09, sill, f);
    m.albedo = Mix(wall, V3(0.55f, 0.54f, 0.50f), ledge);
    return m;
  }
  const float pane = BoxCoverage(dh, -0.5 * ww + fw, 0.5 * ww - fw, f) * BoxCoverage(zf, sill + fw, sill + wh - fw, f);
  float bars = 0.f;
  if (mullion) {
    const float v = BoxCoverage(dh, -0.5 * fw, 0.5 * fw, f);
    const float hz = BoxCoverage(zf, sill + 0.62 * wh - 0.5 * fw, sill + 0.62 * wh + 0.5 * fw, f);
    bars = pane * (1.f - (1.f - v) * (1.f - hz));
  }
  // Some windows have a blind down part of the way (fixed per window).
  const uint64_t wkey = Hash(key, 0x817dull, l.face, floor_k, static_cast<int64_t>(col));
  V3 glass(0.025f, 0.03f, 0.04f);
  float mirror = 0.08f;
  if (Rand(wkey) < 0.25f) {
    const double down = sill + wh * (1.0 - Uniform(Hash(wkey, 1), 0.2, 0.9));
    const float blind = BoxCoverage(zf, down, sill + wh, f);
    glass = Mix(glass, V3(0.45f, 0.40f, 0.30f), blind);
    mirror *= 1.f - blind;
  }
  m.albedo = wall * (1.f - outer) + frame * (outer - pane + bars) + glass * (pane - bars);
  m.mirror = mirror * (pane - bars);
  return m;
}

Material Roof(const WorldObject& o, const Local& l) {
  const uint64_t key = ShapeKey(o);
  static const std::array<V3, 5> kRoof = {V3(0.07f, 0.07f, 0.08f), V3(0.32f, 0.11f, 0.06f), V3(0.10f, 0.12f, 0.15f),
                                          V3(0.15f, 0.09f, 0.06f), V3(0.20f, 0.20f, 0.19f)};
  const V3 base = Pick(kRoof, Hash(key, 0x400full));
  Material m;
  if (std::abs(l.n.z()) < 0.97f) {  // pitched: shingle courses with staggered joints
    const double row = std::floor(l.p.z() / 0.22);
    const double off = std::fmod(row, 2.0) != 0.0 ? 0.15 : 0.0;
    const float joint =
        1.f - (1.f - LineCoverage(l.p.z(), 0.22, 0.025, l.f)) * (1.f - LineCoverage(l.p.x() + off, 0.3, 0.02, l.f));
    m.albedo = base * (1.f - 0.5f * joint);
  } else {  // flat: gravel
    m.albedo = base * (1.f + 0.15f * Noise2(key, l.p.x() / 0.8, l.p.y() / 0.8));
  }
  return m;
}

Material Asphalt(const V3& p, float f, float base) {
  const double x = p.x(), y = p.y();
  float v = 1.f + 0.1f * Noise2(0xa5a1ull, x / 4.0, y / 4.0) +
            0.08f * Noise2(0xa5a2ull, x / 0.9, y / 0.9) * Fade(f, 0.9f) +
            0.14f * Noise2(0xa5a3ull, x / 0.12, y / 0.12) * Fade(f, 0.12f) +
            0.22f * Noise2(0xa5a5ull, x / 0.03, y / 0.03) * Fade(f, 0.03f);          // grain of the aggregate
  const float patch = SmoothF((Noise2(0xa5a4ull, x / 5.0, y / 5.0) - 0.6f) * 20.f);  // repaired patches
  v *= 1.f - 0.18f * patch;
  Material m;
  m.albedo = V3::Constant(base * v);
  // Manhole covers: a few per street, iron discs with a ring.
  const double cell = 15.0;
  const double cx = std::floor(x / cell), cy = std::floor(y / cell);
  const uint64_t h = Hash(0x3a40ull, static_cast<int64_t>(cx), static_cast<int64_t>(cy));
  if (Rand(h) < 0.35f) {
    const double mx = (cx + Uniform(Hash(h, 1), 0.2, 0.8)) * cell, my = (cy + Uniform(Hash(h, 2), 0.2, 0.8)) * cell;
    const double d = std::hypot(x - mx, y - my);
    const float disc = BoxCoverage(d, 0.0, 0.34, f), ring = BoxCoverage(d, 0.24, 0.28, f);
    m.albedo = Mix(m.albedo, V3(0.05f, 0.045f, 0.04f), disc);
    m.albedo = Mix(m.albedo, V3(0.14f, 0.13f, 0.12f), ring);
  }
  return m;
}

Material Ground(const SurfacePoint& s) {
  const V3& p = s.p;
  const float f = s.footprint_m;
  const double x = p.x(), y = p.y();
  Material m;
  switch (s.info.surface) {
    case Surface::kRoad: return Asphalt(p, f, 0.085f);
    case Surface::kParking: return Asphalt(p, f, 0.11f);
    case Surface::kLaneMarking: {
      const float wear = SmoothF((Noise2(0x1a4eull, x / 0.6, y / 0.6) + 0.55f) * 4.f);
      m.albedo = Mix(V3(0.09f, 0.09f, 0.09f), V3(0.72f, 0.72f, 0.68f), wear);
      return m;
    }
    case Surface::kSidewalk: {  // 0.5 m concrete flags
      const double t = 0.5;
      const float joint = 1.f - (1.f - LineCoverage(x, t, 0.014, f)) * (1.f - LineCoverage(y, t, 0.014, f));
      const uint64_t k =
          Hash(0x5e1dull, static_cast<int64_t>(std::floor(x / t)), static_cast<int64_t>(std::floor(y / t)));
      const float tone = 1.f + (Rand(k) - 0.5f) * 0.3f * Fade(f, 0.5f) + 0.08f * Noise2(0x5e2dull, x / 3.0, y / 3.0);
      m.albedo = Mix(V3(0.30f, 0.29f, 0.27f) * tone, V3(0.10f, 0.10f, 0.10f), joint);
      return m;
    }
    case Surface::kCurb: {
      const float joint = 1.f - (1.f - LineCoverage(x, 1.0, 0.012, f)) * (1.f - LineCoverage(y, 1.0, 0.012, f));
      const float tone = 1.f + 0.1f * Noise2(0xc0bull, (x + y) / 0.3, p.z() / 0.3) * Fade(f, 0.3f);
      m.albedo = Mix(V3(0.40f, 0.39f, 0.37f) * tone, V3(0.12f, 0.12f, 0.12f), joint);
      return m;
    }
    default: {  // terrain: grass with bare patches
      const float g = 0.5f + 0.5f * Noise2(0x6a55ull, x / 1.5, y / 1.5);
      V3 grass = Mix(V3(0.045f, 0.10f, 0.02f), V3(0.10f, 0.17f, 0.04f), g);
      grass *= 1.f + 0.25f * Noise2(0x6a56ull, x / 0.2, y / 0.2) * Fade(f, 0.2f);
      const float dirt = SmoothF((Noise2(0x6a57ull, x / 7.0, y / 7.0) - 0.4f) * 6.f);
      m.albedo = Mix(grass, V3(0.13f, 0.09f, 0.06f), dirt);
      return m;
    }
  }
}

Material Bark(const WorldObject& o, const Local& l) {
  const uint64_t key = ShapeKey(o);
  const double arc = std::atan2(l.p.y(), l.p.x()) * 0.2;
  const float streak = Noise2(key, arc / 0.04, l.p.z() / 0.6) * Fade(l.f, 0.04f);
  Material m;
  m.albedo = V3(0.10f, 0.075f, 0.055f) * (1.f + 0.4f * streak + 0.2f * Noise2(key + 1, arc / 0.2, l.p.z() / 1.5));
  return m;
}

Material Leaves(const WorldObject& o, const Local& l, bool hedge) {
  const uint64_t key = ShapeKey(o);
  Stream st(Hash(key, 0x1eafull));
  V3 dark(0.02f, 0.06f, 0.015f), light(0.10f, 0.20f, 0.04f);
  if (o.kind == ObjectKind::kTree && o.variant == 1) dark = V3(0.01f, 0.035f, 0.02f), light = V3(0.04f, 0.09f, 0.05f);
  if (hedge) dark = V3(0.015f, 0.05f, 0.015f), light = V3(0.06f, 0.14f, 0.035f);
  const V3 hue(static_cast<float>(st.Uniform(0.8, 1.25)), 1.f, static_cast<float>(st.Uniform(0.7, 1.2)));
  const double s1 = hedge ? 0.12 : 0.3, s2 = hedge ? 0.05 : 0.1;
  const V3& p = l.p;
  float n = 0.6f * Noise3(key, p.x() / s1, p.y() / s1, p.z() / s1) +
            0.4f * Noise3(key + 1, p.x() / s2, p.y() / s2, p.z() / s2) * Fade(l.f, static_cast<float>(s2));
  n += 0.3f * Noise3(key + 2, p.x() / 1.2, p.y() / 1.2, p.z() / 1.2);
  Material m;
  m.albedo = Mix(dark, light, std::clamp(0.5f + 0.6f * n, 0.f, 1.f)).cwiseProduct(hue);
  return m;
}

Material Sign(const WorldObject& o, const Local& l) {
  const uint64_t key = ShapeKey(o);
  Material m;
  // The plate faces the road (the pole's `extra` is its side).
  const int front = o.extra > 0 ? 1 : 0;
  if (l.face != front) {
    m.albedo = V3(0.28f, 0.28f, 0.29f);
    return m;
  }
  static const std::array<V3, 5> kPlate = {V3(0.55f, 0.02f, 0.02f), V3(0.02f, 0.08f, 0.40f), V3(0.02f, 0.25f, 0.07f),
                                           V3(0.70f, 0.50f, 0.02f), V3(0.75f, 0.75f, 0.72f)};
  const uint64_t pick = Hash(key, 0x5167ull) % kPlate.size();
  const V3 plate = kPlate[pick];
  const V3 ink = pick >= 3 ? V3(0.02f, 0.02f, 0.02f) : V3(0.78f, 0.78f, 0.76f);
  const double a = l.h, b = l.p.z() - (o.size.z() - 0.8);
  const float f = l.f;
  const float inner = BoxCoverage(a, -0.31, 0.31, f) * BoxCoverage(b, 0.04, 0.76, f);
  V3 c = Mix(ink, plate, inner);  // printed border
  // A printed 3 x 5 glyph grid: which cells are inked is fixed per sign.
  const double cw = 0.18, ch = 0.128;
  const double gi = std::floor((a + 0.27) / cw), gj = std::floor((b - 0.08) / ch);
  if (gi >= 0 && gi < 3 && gj >= 0 && gj < 5 &&
      Rand(Hash(key, 0x6179ull, static_cast<int64_t>(gi), static_cast<int64_t>(gj))) < 0.5f) {
    const double a0 = -0.27 + gi * cw, b0 = 0.08 + gj * ch;
    const float glyph = BoxCoverage(a, a0 + 0.025, a0 + cw - 0.025, f) * BoxCoverage(b, b0 + 0.02, b0 + ch - 0.02, f);
    c = Mix(c, ink, glyph);
  }
  m.albedo = c;
  return m;
}

Material Pole(const WorldObject& o, const Local& l) {
  static const std::array<V3, 3> kMetal = {V3(0.25f, 0.25f, 0.26f), V3(0.04f, 0.08f, 0.05f), V3(0.035f, 0.035f, 0.04f)};
  const uint64_t key = ShapeKey(o);
  Material m;
  m.albedo =
      Pick(kMetal, Hash(key, 0x901eull)) * (1.f + 0.1f * Noise2(key, l.p.z() / 0.4, std::atan2(l.p.y(), l.p.x())));
  m.albedo = Mix(m.albedo, V3(0.06f, 0.06f, 0.06f), BoxCoverage(l.p.z(), -1.0, 0.45, l.f));  // footing
  if (l.face == 5 && l.p.z() > o.size.z() - 0.4f) m.albedo = V3(0.85f, 0.85f, 0.75f);        // lamp lens
  return m;
}

Material Fence(const WorldObject& o, const Local& l, const TriangleInfo& info) {
  const uint64_t key = ShapeKey(o);
  Material m;
  if (info.flags & kPorous) {  // chain link: diamond wire mesh between posts, see-through
    m.albedo = V3(0.30f, 0.30f, 0.29f);
    if (l.face > 1 || std::abs(l.p.x()) > 0.5 * o.size.x() - 0.05 || l.p.z() > o.size.z() - 0.05) return m;
    const double a = (l.h + l.p.z()) * M_SQRT1_2, b = (l.h - l.p.z()) * M_SQRT1_2;
    const float wire = 1.f - (1.f - LineCoverage(a, 0.06, 0.004, l.f)) * (1.f - LineCoverage(b, 0.06, 0.004, l.f));
    m.alpha = std::max(wire, 0.02f);
    return m;
  }
  static const std::array<V3, 3> kWood = {V3(0.22f, 0.12f, 0.06f), V3(0.25f, 0.24f, 0.22f), V3(0.65f, 0.64f, 0.60f)};
  const V3 wood = Pick(kWood, Hash(key, 0xf0dull));
  const double plank = 0.14;
  const float gap = l.face < 4 ? LineCoverage(l.h, plank, 0.015, l.f) : 0.f;
  const float grain = 0.15f * Noise2(key, l.h / 0.03, l.p.z() / 0.5) * Fade(l.f, 0.03f);
  m.albedo = Mix(wood * (1.f + grain), V3(0.03f, 0.025f, 0.02f), gap);
  return m;
}

Material Wall(const WorldObject& o, const Local& l) {
  const uint64_t key = ShapeKey(o);
  static const std::array<V3, 3> kStone = {V3(0.35f, 0.34f, 0.31f), V3(0.42f, 0.36f, 0.27f), V3(0.24f, 0.23f, 0.22f)};
  const V3 stone = Pick(kStone, Hash(key, 0x3a11ull));
  Material m;
  if (l.face == 4) {  // coping
    m.albedo = stone * 1.3f;
    return m;
  }
  if (o.variant == 0)
    m.albedo = Bricks(key, l.h, l.p.z(), l.f, stone, stone * 0.45f, 0.2, 0.4);  // concrete blocks
  else
    m.albedo = Bricks(key, l.h, l.p.z(), l.f, V3(0.28f, 0.10f, 0.06f), V3(0.40f, 0.38f, 0.35f), 0.075, 0.225);
  return m;
}

Material Car(const WorldObject& o, const Local& l, bool glass) {
  const uint64_t key = AppearanceKey(o);
  static const std::array<V3, 10> kPaint = {V3(0.70f, 0.70f, 0.70f), V3(0.02f, 0.02f, 0.02f), V3(0.35f, 0.36f, 0.37f),
                                            V3(0.14f, 0.14f, 0.15f), V3(0.40f, 0.02f, 0.02f), V3(0.03f, 0.06f, 0.25f),
                                            V3(0.02f, 0.08f, 0.04f), V3(0.45f, 0.38f, 0.25f), V3(0.72f, 0.72f, 0.72f),
                                            V3(0.55f, 0.40f, 0.02f)};
  const V3 paint = Pick(kPaint, Hash(key, 0xca7ull));
  const float L = o.size.x(), W = o.size.y(), H = o.size.z();
  const V3& p = l.p;
  const float f = l.f;
  Material m;
  m.albedo = paint;
  m.mirror = 0.05f;
  const float belt = 0.55f * H + 0.1f;
  const float cabin = o.variant == 2 ? 0.85f : o.variant == 1 ? 0.6f : 0.5f;
  const float shift = o.variant == 0 ? -0.05f : -0.5f * (1 - cabin) + 0.05f;
  if (glass) {
    const double cc = shift * L, ch = 0.5 * cabin * L;
    float pillar = 0.f;
    if (l.face < 2) {
      pillar = 1.f - BoxCoverage(p.x(), cc - ch + 0.12, cc + ch - 0.12, f) *
                         (1.f - BoxCoverage(p.x(), cc - 0.05, cc + 0.05, f));
    } else if (l.face < 4) {
      pillar = 1.f - BoxCoverage(p.y(), -0.45 * W + 0.08, 0.45 * W - 0.08, f);
    }
    pillar = std::max(pillar, BoxCoverage(p.z(), belt - 1.0, belt + 0.04, f));  // seal along the belt
    m.albedo = Mix(V3(0.02f, 0.025f, 0.03f), paint, pillar);
    m.mirror = 0.3f * (1.f - pillar);
    return m;
  }
  // Tyres and rims under the wheel arches.
  for (float wx : {-0.32f * L, 0.32f * L}) {
    const double d = std::hypot(p.x() - wx, p.z() - 0.33);
    if (d < 0.45 && l.face < 2) {
      m.albedo = Mix(m.albedo, V3(0.025f, 0.025f, 0.025f), BoxCoverage(d, 0.0, 0.34, f));
      m.albedo = Mix(m.albedo, V3(0.30f, 0.30f, 0.31f), BoxCoverage(d, 0.0, 0.17, f));
      m.mirror = 0.f;
    }
  }
  if (l.face < 2) m.albedo = Mix(m.albedo, paint * 0.3f, BoxCoverage(p.z(), 0.52, 0.545, f));  // side trim
  if (l.face == 2 || l.face == 3) {
    const bool fronted = l.face == 2;  // +x is the nose
    const double y = std::abs(p.y());
    const float lamp =
        BoxCoverage(y, 0.5 * W - 0.38, 0.5 * W - 0.08, f) * BoxCoverage(p.z(), belt - 0.3, belt - 0.12, f);
    const V3 lens = fronted ? V3(0.85f, 0.85f, 0.80f) : V3(0.55f, 0.03f, 0.02f);
    const float bumper = BoxCoverage(p.z(), 0.2, 0.42, f);
    const float plate = BoxCoverage(p.y(), -0.26, 0.26, f) * BoxCoverage(p.z(), 0.45, 0.57, f);
    const float text = plate * LineCoverage(p.y(), 0.06, 0.025, f) * BoxCoverage(p.z(), 0.475, 0.545, f);
    m.albedo = Mix(m.albedo, V3(0.05f, 0.05f, 0.05f), bumper);
    m.albedo = Mix(m.albedo, lens, lamp);
    m.albedo = Mix(m.albedo, V3(0.80f, 0.80f, 0.78f), plate);
    m.albedo = Mix(m.albedo, V3(0.03f, 0.03f, 0.03f), text);
  }
  if (p.z() < 0.3f) m.albedo = V3(0.025f, 0.025f, 0.025f);  // tyres
  return m;
}

Material Clutter(const WorldObject& o, const Local& l) {
  const uint64_t key = ShapeKey(o);
  Material m;
  const float f = l.f;
  if (o.variant == 0) {  // bin: ribs and a lid
    static const std::array<V3, 4> kBin = {V3(0.03f, 0.10f, 0.04f), V3(0.15f, 0.15f, 0.15f), V3(0.03f, 0.06f, 0.20f),
                                           V3(0.03f, 0.03f, 0.03f)};
    const V3 c = Pick(kBin, Hash(key, 0xb1dull));
    m.albedo = Mix(c, c * 0.5f, LineCoverage(l.p.z(), 0.15, 0.02, f));
    m.albedo = Mix(m.albedo, c * 0.6f, BoxCoverage(l.p.z(), o.size.z() - 0.07, 100.0, f));
  } else if (o.variant == 1) {  // box or cabinet with a label
    const V3 c = Rand(Hash(key, 0xb0cull)) < 0.5f ? V3(0.30f, 0.20f, 0.10f) : V3(0.30f, 0.31f, 0.30f);
    const float label = l.face < 4 ? BoxCoverage(l.h, -0.12, 0.12, f) *
                                         BoxCoverage(l.p.z(), 0.5 * o.size.z(), 0.5 * o.size.z() + 0.15, f)
                                   : 0.f;
    const float bars = label * LineCoverage(l.h, 0.04, 0.015, f);
    m.albedo = Mix(Mix(c, V3(0.8f, 0.8f, 0.78f), label), V3(0.02f, 0.02f, 0.02f), bars);
  } else {  // bench: wooden slats
    const double along = l.face >= 4 ? l.p.y() : l.p.z();
    m.albedo = Mix(V3(0.25f, 0.14f, 0.06f), V3(0.03f, 0.03f, 0.03f), LineCoverage(along, 0.1, 0.02, f));
  }
  return m;
}

Material ObjectMaterial(const SurfacePoint& s, const WorldObject& o) {
  const Local l = MakeLocal(s, o);
  switch (s.info.surface) {
    case Surface::kBuilding: return Facade(o, l, s.info);
    case Surface::kRoof: return Roof(o, l);
    case Surface::kTrunk: return Bark(o, l);
    case Surface::kFoliage: return Leaves(o, l, false);
    case Surface::kHedge: return Leaves(o, l, true);
    case Surface::kPole: return Pole(o, l);
    case Surface::kSign: return Sign(o, l);
    case Surface::kFence: return Fence(o, l, s.info);
    case Surface::kWall: return Wall(o, l);
    case Surface::kCar: return Car(o, l, false);
    case Surface::kCarGlass: return Car(o, l, true);
    case Surface::kClutter: return Clutter(o, l);
    default: return Ground(s);
  }
}

}  // namespace

Eigen::Vector3f ToObjectFrame(const WorldObject& o, const Eigen::Vector3f& p) {
  const float c = std::cos(o.yaw), s = std::sin(o.yaw);
  const V3 d = p - o.base;
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z()};
}

Eigen::Vector3f FromObjectFrame(const WorldObject& o, const Eigen::Vector3f& q) {
  const float c = std::cos(o.yaw), s = std::sin(o.yaw);
  return o.base + V3(c * q.x() - s * q.y(), s * q.x() + c * q.y(), q.z());
}

Material SurfaceMaterial(const SurfacePoint& s) {
  if (s.object == nullptr) return Ground(s);
  return ObjectMaterial(s, *s.object);
}

// ---------------------------------------------------------------- renderer

namespace {

struct Renderer {
  const SimScene& scene;
  const CameraConfig& cam;
  const CameraLook& look;
  std::vector<int32_t> by_id;  // object id -> index into world.objects (-1: none)
  Eigen::Matrix3f R;           // camera -> map
  V3 origin, sun, sun_rgb, ambient, zenith, horizon, gain;
  float fx = 1, cx = 0, cy = 0, inv_haze = 0, noise = 0;
  uint64_t seed = 0;
  std::array<uint8_t, 4096> gamma{};

  Renderer(const SimScene& s, const Pose& sensor_pose, const CameraConfig& c, const CameraLook& l, uint64_t sd)
      : scene(s), cam(c), look(l), seed(sd) {
    const World& w = s.world();
    uint32_t max_id = 0;
    for (const auto& o : w.objects) max_id = std::max(max_id, o.id);
    by_id.assign(static_cast<size_t>(max_id) + 1, -1);
    for (size_t i = 0; i < w.objects.size(); ++i) by_id[w.objects[i].id] = static_cast<int32_t>(i);
    const Pose cam_map = sensor_pose * c.camera_in_sensor;
    R = cam_map.linear().cast<float>();
    origin = cam_map.translation().cast<float>();
    sun = SunDirection(l).cast<float>();
    sun_rgb = l.sun_rgb.cast<float>();
    ambient = l.ambient_rgb.cast<float>();
    zenith = l.sky_zenith.cast<float>();
    horizon = l.sky_horizon.cast<float>();
    gain = (l.white_balance * l.exposure).cast<float>();
    fx = static_cast<float>(c.fx());
    cx = static_cast<float>(c.cx());
    cy = static_cast<float>(c.cy());
    inv_haze = l.haze_m > 0 ? static_cast<float>(1.0 / l.haze_m) : 0.f;
    noise = static_cast<float>(l.noise_sigma_dn / 255.0);
    for (size_t i = 0; i < gamma.size(); ++i)
      gamma[i] = static_cast<uint8_t>(std::lround(255.0 * std::pow(i / 4095.0, 1.0 / 2.2)));
  }

  const WorldObject* Object(uint32_t id) const {
    if (id == 0 || id >= by_id.size() || by_id[id] < 0) return nullptr;
    return &scene.world().objects[by_id[id]];
  }

  V3 Sky(const V3& d) const {
    if (d.z() < 0.f) return horizon * 0.8f;  // below the horizon beyond the modelled ground: haze
    V3 c = Mix(horizon, zenith, std::pow(d.z(), 0.6f));
    const float s = std::max(0.f, d.dot(sun));
    const float s2 = s * s, s4 = s2 * s2, s16 = s4 * s4 * s4 * s4;
    c += sun_rgb * (0.5f * s16 * s16 * s16 * s16);  // glow around the sun
    return c;
  }

  // Fraction of direct sun reaching p (chain-link fences let most through).
  float Sunlight(const V3& p, const V3& n) const {
    if (!look.shadows) return 1.f;
    V3 o = p + 0.03f * n;
    float vis = 1.f;
    for (int k = 0; k < 3; ++k) {
      const auto h = scene.Intersect(o, sun, 0.01f, 300.f);
      if (!h) return vis;
      if (!(h->info.flags & kPorous)) return 0.f;
      vis *= 0.8f;
      o += (h->t + 0.08f) * sun;
    }
    return vis;
  }

  V3 Shade(const Material& m, const V3& p, const V3& n, const V3& d) const {
    const float ndl = n.dot(sun);
    const float direct = ndl > 0.f ? ndl * Sunlight(p, n) : 0.f;
    const float sky = 0.35f + 0.65f * 0.5f * (1.f + n.z());  // hemisphere: up-facing surfaces see more sky
    V3 light = sun_rgb * direct + ambient * sky;
    V3 rad = m.albedo.cwiseProduct(light);
    if (m.mirror > 0.f) {
      const float c = std::abs(n.dot(d));
      const float fresnel = m.mirror * (1.f + 2.f * std::pow(1.f - c, 5.f));
      rad += std::min(fresnel, 0.9f) * Sky(d - 2.f * d.dot(n) * n);
    }
    return rad;
  }

  // Radiance along a ray and the ray length of its first opaque-enough hit
  // (0: none). Porous surfaces blend with what lies behind them.
  V3 Trace(const V3& d, float* t_out, Surface* surface) const {
    float t0 = static_cast<float>(cam.near_m);
    const float tfar = static_cast<float>(cam.far_m);
    V3 acc = V3::Zero();
    float weight = 1.f;
    *t_out = 0.f;
    *surface = Surface::kCount;
    for (int layer = 0; layer < 4 && weight > 0.01f; ++layer) {
      const auto h = scene.Intersect(origin, d, t0, tfar);
      if (!h) {
        acc += weight * Sky(d);
        break;
      }
      SurfacePoint s;
      s.p = origin + h->t * d;
      s.n = h->normal.dot(d) > 0.f ? V3(-h->normal) : h->normal;
      s.info = h->info;
      s.object = Object(h->info.object_id);
      const float cosi = std::max(std::abs(s.n.dot(d)), 0.2f);
      s.footprint_m = h->t / (fx * cosi);
      const Material m = SurfaceMaterial(s);
      V3 rad = Shade(m, s.p, s.n, d);
      const float fog = 1.f - std::exp(-h->t * inv_haze);
      rad = Mix(rad, horizon, fog);
      if (*t_out == 0.f && m.alpha >= 0.5f) {
        *t_out = h->t;
        *surface = h->info.surface;
      }
      acc += weight * m.alpha * rad;
      weight *= 1.f - m.alpha;
      t0 = h->t + 0.08f;  // through both faces of a thin fence
    }
    return acc;
  }

  // Cheap deterministic N(0,1): sum of four uniforms (Irwin-Hall), rescaled.
  static float Gauss(uint64_t h) {
    float s = 0.f;
    for (int k = 0; k < 4; ++k) s += static_cast<float>((h >> (16 * k)) & 0xffffu) * (1.f / 65536.f);
    return (s - 2.f) * 1.7320508f;
  }

  void Row(int v, CameraImage& img) const {
    for (int u = 0; u < cam.width; ++u) {
      const V3 dc = V3((u - cx) / fx, (v - cy) / fx, 1.f).normalized();
      const V3 d = R * dc;
      float t = 0.f;
      const size_t i = static_cast<size_t>(v) * cam.width + u;
      const V3 rad = Trace(d, &t, &img.surface[i]);
      img.depth_m[i] = t * dc.z();
      const uint64_t h = Hash(seed, 0xca3e7aull, i);
      for (int k = 0; k < 3; ++k) {
        float x = rad[k] * gain[k] + noise * Gauss(Mix64(h + k));
        x = std::clamp(x, 0.f, 1.f);
        img.rgb[3 * i + k] = gamma[static_cast<size_t>(x * 4095.f + 0.5f)];
      }
    }
  }
};

}  // namespace

CameraImage RenderCamera(const SimScene& scene, const Pose& sensor_pose, const CameraConfig& config,
                         const CameraLook& look, uint64_t seed, int threads) {
  CameraImage img;
  img.width = config.width;
  img.height = config.height;
  img.rgb.assign(static_cast<size_t>(config.width) * config.height * 3, 0);
  img.depth_m.assign(static_cast<size_t>(config.width) * config.height, 0.f);
  img.surface.assign(img.depth_m.size(), Surface::kCount);
  const Renderer r(scene, sensor_pose, config, look, seed);
  const int n = std::clamp(threads, 1, 64);
  auto rows = [&](int t) {
    for (int v = t; v < config.height; v += n) r.Row(v, img);  // interleaved: balanced sky and ground
  };
  if (n == 1) {
    rows(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < n; ++t) pool.emplace_back(rows, t);
    for (auto& th : pool) th.join();
  }
  return img;
}

}  // namespace cairn::sim
