#include "sim/world.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "sim/random.h"

namespace cairn::sim {

// ---------------------------------------------------------------- surfaces

const char* SurfaceName(Surface s) {
  static const char* names[] = {"road",  "lane-marking", "parking",   "sidewalk", "curb",   "terrain", "building",
                                "roof",  "trunk",        "foliage",   "pole",     "sign",   "fence",   "wall",
                                "hedge", "car",          "car-glass", "clutter",  "weather"};
  const auto i = static_cast<size_t>(s);
  return i < std::size(names) ? names[i] : "unknown";
}

uint16_t SemanticKittiLabel(Surface s) {
  switch (s) {
    case Surface::kRoad: return 40;
    case Surface::kLaneMarking: return 60;
    case Surface::kParking: return 44;
    case Surface::kSidewalk:
    case Surface::kCurb: return 48;
    case Surface::kTerrain: return 72;
    case Surface::kBuilding:
    case Surface::kRoof: return 50;
    case Surface::kTrunk: return 71;
    case Surface::kFoliage:
    case Surface::kHedge: return 70;
    case Surface::kPole: return 80;
    case Surface::kSign: return 81;
    case Surface::kFence: return 51;
    case Surface::kWall: return 52;
    case Surface::kCar:
    case Surface::kCarGlass: return 10;
    case Surface::kClutter: return 99;
    case Surface::kWeather: return 1;
    default: return 0;
  }
}

const char* ObjectKindName(ObjectKind k) {
  static const char* names[] = {"building", "tree", "pole", "fence", "wall", "hedge", "car", "clutter"};
  return names[static_cast<size_t>(k)];
}

// Tuned so that simulated HDL-64E intensities match KITTI's per-class means
// (road ~0.26, building ~0.42, vegetation ~0.35) after the incidence term.
float BaseReflectivity(Surface s) {
  switch (s) {
    case Surface::kRoad: return 0.36f;
    case Surface::kLaneMarking: return 0.85f;
    case Surface::kParking: return 0.38f;
    case Surface::kSidewalk:
    case Surface::kCurb: return 0.42f;
    case Surface::kTerrain: return 0.58f;
    case Surface::kBuilding: return 0.50f;
    case Surface::kRoof: return 0.40f;
    case Surface::kTrunk: return 0.45f;
    case Surface::kFoliage:
    case Surface::kHedge: return 0.42f;
    case Surface::kPole: return 0.35f;
    case Surface::kSign: return 0.95f;
    case Surface::kFence: return 0.33f;
    case Surface::kWall: return 0.45f;
    case Surface::kCar: return 0.38f;
    case Surface::kCarGlass: return 0.08f;
    case Surface::kClutter: return 0.40f;
    case Surface::kWeather: return 0.05f;
    default: return 0.3f;
  }
}

// -------------------------------------------------------------- route index

RouteIndex::RouteIndex(std::vector<Eigen::Vector3d> polyline, double cell_m)
    : pts_(std::move(polyline)), cell_m_(cell_m) {
  s_.assign(pts_.size(), 0.0);
  for (size_t i = 1; i < pts_.size(); ++i) s_[i] = s_[i - 1] + (pts_[i] - pts_[i - 1]).head<2>().norm();
  for (size_t i = 0; i + 1 < pts_.size(); ++i) {
    const Eigen::Vector2d a = pts_[i].head<2>(), b = pts_[i + 1].head<2>();
    const auto x0 = static_cast<int64_t>(std::floor(std::min(a.x(), b.x()) / cell_m_));
    const auto x1 = static_cast<int64_t>(std::floor(std::max(a.x(), b.x()) / cell_m_));
    const auto y0 = static_cast<int64_t>(std::floor(std::min(a.y(), b.y()) / cell_m_));
    const auto y1 = static_cast<int64_t>(std::floor(std::max(a.y(), b.y()) / cell_m_));
    for (int64_t cx = x0; cx <= x1; ++cx)
      for (int64_t cy = y0; cy <= y1; ++cy) grid_[Cell(cx, cy)].push_back(static_cast<uint32_t>(i));
  }
}

uint64_t RouteIndex::Cell(int64_t cx, int64_t cy) const {
  return (static_cast<uint64_t>(static_cast<uint32_t>(cx)) << 32) | static_cast<uint32_t>(cy);
}

RouteIndex::Nearest RouteIndex::Query(const Eigen::Vector2d& q, double max_distance) const {
  Nearest best;
  const auto cx = static_cast<int64_t>(std::floor(q.x() / cell_m_));
  const auto cy = static_cast<int64_t>(std::floor(q.y() / cell_m_));
  const int rings = static_cast<int>(std::ceil(max_distance / cell_m_)) + 1;
  for (int r = 0; r <= rings; ++r) {
    for (int64_t dx = -r; dx <= r; ++dx) {
      for (int64_t dy = -r; dy <= r; ++dy) {
        if (std::max(std::abs(dx), std::abs(dy)) != r) continue;  // ring only
        auto it = grid_.find(Cell(cx + dx, cy + dy));
        if (it == grid_.end()) continue;
        for (uint32_t i : it->second) {
          const Eigen::Vector2d a = pts_[i].head<2>(), ab = pts_[i + 1].head<2>() - a;
          const double len2 = ab.squaredNorm();
          const double t = len2 > 0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
          const double d = (a + t * ab - q).norm();
          if (d < best.distance || (d == best.distance && i < best.segment)) {
            best.distance = d;
            best.altitude = pts_[i].z() + t * (pts_[i + 1].z() - pts_[i].z());
            best.s = s_[i] + t * (s_[i + 1] - s_[i]);
            best.segment = i;
          }
        }
      }
    }
    // Cells of ring r+1 are at least r cells away from q.
    if (best.distance <= r * cell_m_) break;
  }
  if (best.distance > max_distance) best = Nearest{};
  return best;
}

void RouteIndex::Frame(double s, Eigen::Vector3d* pos, Eigen::Vector2d* tangent, Eigen::Vector2d* left) const {
  size_t i = std::upper_bound(s_.begin(), s_.end(), s) - s_.begin();
  i = std::clamp<size_t>(i, 1, pts_.size() - 1) - 1;
  const double len = std::max(1e-9, s_[i + 1] - s_[i]);
  const double t = std::clamp((s - s_[i]) / len, 0.0, 1.0);
  *pos = pts_[i] + t * (pts_[i + 1] - pts_[i]);
  *tangent = (pts_[i + 1] - pts_[i]).head<2>().normalized();
  *left = Eigen::Vector2d(-tangent->y(), tangent->x());
}

// ------------------------------------------------------------------ ground

namespace {

double SmoothStep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// Value noise in [-1, 1] on a `cell`-metre lattice.
double ValueNoise(uint64_t seed, const Eigen::Vector2d& xy, double cell) {
  const double fx = xy.x() / cell, fy = xy.y() / cell;
  const auto ix = static_cast<int64_t>(std::floor(fx)), iy = static_cast<int64_t>(std::floor(fy));
  const double tx = SmoothStep(fx - ix), ty = SmoothStep(fy - iy);
  auto v = [&](int64_t x, int64_t y) { return 2 * Unit(Hash(seed, 0x7e77ull, x, y)) - 1; };
  return (v(ix, iy) * (1 - tx) + v(ix + 1, iy) * tx) * (1 - ty) +
         (v(ix, iy + 1) * (1 - tx) + v(ix + 1, iy + 1) * tx) * ty;
}

struct GroundSample {
  double z = 0;
  double distance = std::numeric_limits<double>::infinity();
  double s = 0;
};

GroundSample SampleGround(const World& w, const Eigen::Vector2d& xy) {
  const WorldConfig& c = w.config;
  const auto n = w.route.Query(xy, c.ground_corridor_m);
  GroundSample g;
  g.distance = n.distance;
  g.s = n.s;
  if (!std::isfinite(n.distance)) return g;
  g.z = n.altitude - c.mount_height_m;
  // The step sits one grid cell behind the curb so that the ramp between
  // grid vertices hides under the curb's top (see MeshCurbs).
  if (n.distance > c.road_half_width_m + c.ground_cell_m) g.z += c.curb_height_m;
  const double lawn = c.road_half_width_m + c.sidewalk_m + 4.0;
  g.z += c.terrain_amplitude_m * SmoothStep((n.distance - lawn) / 12.0) * ValueNoise(c.seed, xy, 14.0);
  return g;
}

}  // namespace

double World::GroundHeight(const Eigen::Vector2d& xy) const { return SampleGround(*this, xy).z; }

const Block& World::BlockAt(double s) const {
  auto it = std::upper_bound(blocks.begin(), blocks.end(), s, [](double v, const Block& b) { return v < b.s1; });
  if (it == blocks.end()) return blocks.back();
  return *it;
}

TileKey World::TileOf(const Eigen::Vector2d& xy) const {
  return {static_cast<int32_t>(std::floor(xy.x() / config.tile_m)),
          static_cast<int32_t>(std::floor(xy.y() / config.tile_m))};
}

size_t World::Count(ObjectKind kind) const {
  return std::count_if(objects.begin(), objects.end(), [&](const WorldObject& o) { return o.kind == kind; });
}

void IndexTiles(World& world) {
  world.tile_objects.clear();
  for (size_t i = 0; i < world.objects.size(); ++i)
    world.tile_objects[world.TileOf(world.objects[i].base.head<2>().cast<double>()).Packed()].push_back(
        static_cast<uint32_t>(i));
}

// ------------------------------------------------------------------ layout

namespace {

// 2D oriented footprint.
struct Footprint {
  Eigen::Vector2d c, u, v;  // centre, unit axes
  double hu, hv;            // half extents
};

Footprint FootprintOf(const WorldObject& o, double shrink = 0.0) {
  Footprint f;
  f.c = o.base.head<2>().cast<double>();
  f.u = Eigen::Vector2d(std::cos(o.yaw), std::sin(o.yaw));
  f.v = Eigen::Vector2d(-f.u.y(), f.u.x());
  f.hu = std::max(0.05, 0.5 * o.size.x() - shrink);
  f.hv = std::max(0.05, 0.5 * o.size.y() - shrink);
  if (o.kind == ObjectKind::kTree) f.hu = f.hv = std::max(0.3, 0.7 * o.extra);  // crown, not trunk
  return f;
}

bool Overlap(const Footprint& a, const Footprint& b) {
  const Eigen::Vector2d d = b.c - a.c;
  for (const Eigen::Vector2d& axis : {a.u, a.v, b.u, b.v}) {
    const double ra = a.hu * std::abs(a.u.dot(axis)) + a.hv * std::abs(a.v.dot(axis));
    const double rb = b.hu * std::abs(b.u.dot(axis)) + b.hv * std::abs(b.v.dot(axis));
    if (std::abs(d.dot(axis)) > ra + rb) return false;
  }
  return true;
}

class Placer {
 public:
  explicit Placer(World& w) : w_(w) {}

  // Accepts `o` when its footprint keeps `clearance` from every pass of the
  // route (so revisits and crossings never get objects in the road) and does
  // not overlap anything placed before. Sets base z from the ground.
  bool TryPlace(WorldObject o, double clearance) {
    const Footprint f = FootprintOf(o);
    const double max_d = w_.config.object_corridor_m;
    if (w_.route.Query(f.c, max_d).distance > max_d) return false;
    const int nu = std::max(1, static_cast<int>(std::ceil(f.hu / 1.5)));
    const int nv = std::max(1, static_cast<int>(std::ceil(f.hv / 1.5)));
    double zmin = std::numeric_limits<double>::infinity();
    for (int i = -nu; i <= nu; ++i) {
      for (int j = -nv; j <= nv; ++j) {
        const Eigen::Vector2d q = f.c + f.u * (f.hu * i / nu) + f.v * (f.hv * j / nv);
        if (w_.route.Query(q, clearance).distance < clearance) return false;
        if (std::abs(i) == nu || std::abs(j) == nv) zmin = std::min(zmin, w_.GroundHeight(q));
      }
    }
    const Footprint fo = FootprintOf(o, 0.0);
    Eigen::Vector2d lo = fo.c, hi = fo.c;
    const double ext = std::abs(fo.hu) + std::abs(fo.hv);
    lo.array() -= ext;
    hi.array() += ext;
    std::vector<uint32_t> seen;
    for (int64_t cx = CellOf(lo.x()); cx <= CellOf(hi.x()); ++cx)
      for (int64_t cy = CellOf(lo.y()); cy <= CellOf(hi.y()); ++cy) {
        auto it = grid_.find(Key(cx, cy));
        if (it == grid_.end()) continue;
        for (uint32_t k : it->second)
          if (Overlap(fo, FootprintOf(w_.objects[k]))) return false;
      }
    // Buildings and walls sit on the lowest ground under them (sunk a bit)
    // so that slopes never show a gap; small things sit at their centre.
    const bool big = o.kind == ObjectKind::kBuilding || o.kind == ObjectKind::kWall;
    o.base.z() = static_cast<float>(big ? zmin - 0.3 : w_.GroundHeight(f.c));
    o.id = static_cast<uint32_t>(w_.objects.size() + 1);
    const auto index = static_cast<uint32_t>(w_.objects.size());
    w_.objects.push_back(o);
    for (int64_t cx = CellOf(lo.x()); cx <= CellOf(hi.x()); ++cx)
      for (int64_t cy = CellOf(lo.y()); cy <= CellOf(hi.y()); ++cy) grid_[Key(cx, cy)].push_back(index);
    return true;
  }

 private:
  static constexpr double kCell = 16.0;
  static int64_t CellOf(double v) { return static_cast<int64_t>(std::floor(v / kCell)); }
  static uint64_t Key(int64_t x, int64_t y) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(x)) << 32) | static_cast<uint32_t>(y);
  }
  World& w_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid_;
};

// Object at arc length s, lateral offset `lateral` on `side` (+1 left, -1
// right), its length axis along the road.
WorldObject Along(const World& w, double s, int side, double lateral, ObjectKind kind) {
  Eigen::Vector3d p;
  Eigen::Vector2d t, l;
  w.route.Frame(s, &p, &t, &l);
  WorldObject o;
  o.kind = kind;
  const Eigen::Vector2d xy = p.head<2>() + side * lateral * l;
  o.base = Eigen::Vector3f(static_cast<float>(xy.x()), static_cast<float>(xy.y()), 0.f);
  o.yaw = static_cast<float>(std::atan2(t.y(), t.x()));
  return o;
}

struct StyleParams {
  double frontage[2], depth[2], height[2], setback[2], gap[2];
  double gable_p, lshape_p;
  double street_tree_p, tree_spacing, yard_trees_per_100m;
  double hedge_p, fence_p, wall_p;  // property-line treatment (else none)
  double car_occupancy, pole_spacing, clutter_per_100m, lot_p;
};

StyleParams ParamsFor(BlockStyle s) {
  switch (s) {
    case BlockStyle::kResidential:
      return {{9, 15}, {9, 13}, {5, 9}, {3, 7}, {2, 6}, 0.75, 0.25, 1.0, 6, 22, 0.85, 0.1, 0.05, 0.2, 35, 2, 0};
    case BlockStyle::kApartments:
      return {{16, 32}, {12, 18}, {10, 24}, {2, 6}, {4, 12}, 0.0, 0.3, 1.0, 8, 10, 0.6, 0.2, 0.1, 0.3, 30, 3, 0};
    case BlockStyle::kCommercial:
      return {{18, 40}, {14, 26}, {4, 10}, {1, 3}, {2, 8}, 0.1, 0.2, 0.6, 12, 3, 0.3, 0.1, 0.1, 0.3, 25, 6, 0.4};
    case BlockStyle::kPark:
      return {{6, 10}, {6, 10}, {3, 5}, {12, 25}, {40, 90}, 0.5, 0.0, 1.0, 7, 30, 0.4, 0.5, 0.0, 0.1, 40, 2, 0};
    case BlockStyle::kAlley:
      return {{5, 12}, {6, 10}, {4, 12}, {0, 1.5}, {0.3, 2.5}, 0.2, 0.2, 0.15, 9, 3, 0.1, 0.25, 0.4, 0.0, 18, 30, 0};
    case BlockStyle::kCourtyard:
      return {{8, 20}, {8, 14}, {6, 15}, {3, 9}, {2, 6}, 0.1, 0.3, 0.5, 7, 15, 0.35, 0.1, 0.3, 0.0, 14, 30, 0};
    case BlockStyle::kIndustrial:
    default:
      return {{28, 60}, {20, 40}, {6, 12}, {8, 18}, {6, 15}, 0.0, 0.1, 0.5, 12, 4, 0.2, 0.3, 0.5, 0.15, 40, 2, 0.3};
  }
}

BlockStyle StyleOfTemplate(uint64_t seed, int t, bool small_spaces) {
  const double u = Unit(Hash(seed, 0x57e1ull, t));
  if (small_spaces) return u < 0.55 ? BlockStyle::kAlley : BlockStyle::kCourtyard;
  if (u < 0.55) return BlockStyle::kResidential;
  if (u < 0.70) return BlockStyle::kApartments;
  if (u < 0.80) return BlockStyle::kCommercial;
  if (u < 0.92) return BlockStyle::kPark;
  return BlockStyle::kIndustrial;
}

WorldObject MakeTree(Stream& r, WorldObject o, bool big) {
  o.variant = static_cast<uint8_t>(r.Chance(0.2) ? 1 : (big ? 0 : 2));  // 0 broadleaf, 1 conifer, 2 bush
  const double crown = o.variant == 2 ? r.Uniform(0.8, 1.6) : r.Uniform(2.2, 4.5);
  const double h = o.variant == 2 ? r.Uniform(1.0, 2.2) : r.Uniform(2.2, 3.0) * crown;
  o.extra = static_cast<float>(crown);
  o.size = Eigen::Vector3f(0.6f, 0.6f, static_cast<float>(h));
  o.reflectivity = static_cast<float>(r.Uniform(0.85, 1.15));
  return o;
}

void LayoutSide(World& w, Placer& placer, const Block& b, size_t block_index, int side) {
  const WorldConfig& c = w.config;
  const StyleParams p = ParamsFor(b.style);
  const double road = c.road_half_width_m, walk_edge = road + c.sidewalk_m;
  const double property = walk_edge + c.verge_m;
  const double s0 = b.s0, s1 = b.s1;
  // Layout draws depend on the template (not the block), so blocks of one
  // template look alike; parked cars and clutter depend on the block.
  Stream lay(Hash(c.seed, 0x1a70ull, b.template_id, side + 2));
  Stream var(Hash(c.seed, 0xca75ull, block_index, side + 2));

  // Parked cars along the curb, nose to tail with gaps.
  for (double s = s0 + var.Uniform(0, 6); s < s1 - 5;) {
    const double len = var.Uniform(3.9, 5.0);
    if (var.Chance(p.car_occupancy)) {
      WorldObject o = Along(w, s + len / 2, side, road - 1.15, ObjectKind::kCar);
      o.size = Eigen::Vector3f(static_cast<float>(len), static_cast<float>(var.Uniform(1.7, 1.95)),
                               static_cast<float>(var.Uniform(1.4, 1.75)));
      o.variant = static_cast<uint8_t>(var.Int(0, 2));  // sedan, hatchback, van-ish
      o.reflectivity = static_cast<float>(var.Uniform(0.3, 1.8));
      o.yaw += static_cast<float>(var.Uniform(-0.03, 0.03));
      placer.TryPlace(o, road - 2.1);
    }
    s += len + var.Uniform(0.6, 4.0);
  }
  // Street lights and sign posts at the kerb.
  for (double s = s0 + lay.Uniform(2, p.pole_spacing); s < s1; s += p.pole_spacing * lay.Uniform(0.8, 1.2)) {
    WorldObject o = Along(w, s, side, road + 0.5, ObjectKind::kPole);
    o.variant = static_cast<uint8_t>(lay.Chance(0.7) ? 0 : 1);  // light with arm, sign post
    o.size =
        Eigen::Vector3f(0.25f, 0.25f, static_cast<float>(o.variant == 0 ? lay.Uniform(7, 9.5) : lay.Uniform(2.5, 3.5)));
    o.extra = static_cast<float>(side);  // arm points over the road
    o.reflectivity = static_cast<float>(lay.Uniform(0.8, 1.2));
    placer.TryPlace(o, road + 0.2);
  }
  // Street trees in the verge between sidewalk and property line.
  if (lay.Chance(p.street_tree_p)) {
    for (double s = s0 + lay.Uniform(1, p.tree_spacing); s < s1; s += p.tree_spacing * lay.Uniform(0.8, 1.25)) {
      WorldObject o = MakeTree(lay, Along(w, s, side, walk_edge + 1.2, ObjectKind::kTree), true);
      placer.TryPlace(o, walk_edge + 0.3);
    }
  }
  // Property line: hedge, fence or wall pieces with driveway gaps.
  const double u = lay.Unit();
  const ObjectKind line = u < p.hedge_p                          ? ObjectKind::kHedge
                          : u < p.hedge_p + p.fence_p            ? ObjectKind::kFence
                          : u < p.hedge_p + p.fence_p + p.wall_p ? ObjectKind::kWall
                                                                 : ObjectKind::kBuilding;  // none
  if (line != ObjectKind::kBuilding) {
    const double piece = line == ObjectKind::kWall ? 3.0 : 2.5;
    const double height = line == ObjectKind::kHedge   ? lay.Uniform(1.0, 2.2)
                          : line == ObjectKind::kFence ? lay.Uniform(1.0, 1.8)
                                                       : lay.Uniform(1.2, 2.6);
    const double thick = line == ObjectKind::kHedge ? lay.Uniform(0.6, 1.2) : line == ObjectKind::kWall ? 0.3 : 0.06;
    const uint8_t variant = static_cast<uint8_t>(lay.Int(0, 1));  // fence: 0 chain-link, 1 wooden
    double next_gap = s0 + lay.Uniform(8, 25);
    for (double s = s0 + 0.5; s < s1 - piece; s += piece) {
      if (s > next_gap) {  // driveway
        s += lay.Uniform(3, 5);
        next_gap = s + lay.Uniform(10, 30);
        continue;
      }
      WorldObject o = Along(w, s + piece / 2, side, property + thick / 2, line);
      o.size = Eigen::Vector3f(static_cast<float>(piece + 0.02), static_cast<float>(thick), static_cast<float>(height));
      o.variant = variant;
      o.reflectivity = static_cast<float>(lay.Uniform(0.85, 1.15));
      placer.TryPlace(o, property - 0.2);
    }
  }
  // Buildings behind the property line; parking lots in front of some.
  for (double s = s0 + lay.Uniform(p.gap[0], p.gap[1]) * 0.5; s < s1 - 4;) {
    const double front = lay.Uniform(p.frontage[0], p.frontage[1]);
    const double depth = lay.Uniform(p.depth[0], p.depth[1]);
    const bool lot = lay.Chance(p.lot_p);
    const double setback = lot ? lay.Uniform(16, 24) : lay.Uniform(p.setback[0], p.setback[1]);
    if (s + front > s1 + 3) break;
    WorldObject o = Along(w, s + front / 2, side, property + 0.5 + setback + depth / 2, ObjectKind::kBuilding);
    o.size = Eigen::Vector3f(static_cast<float>(front), static_cast<float>(depth),
                             static_cast<float>(lay.Uniform(p.height[0], p.height[1])));
    o.variant = static_cast<uint8_t>(lay.Chance(p.gable_p) ? 1 : lay.Chance(p.lshape_p) ? 2 : 0);
    o.extra = static_cast<float>(lay.Uniform(2.2, 3.6));  // window spacing
    o.reflectivity = static_cast<float>(lay.Uniform(0.7, 1.3));
    o.yaw += static_cast<float>(lay.Uniform(-0.04, 0.04));
    placer.TryPlace(o, property);
    if (lot) {  // cars parked in rows in the lot, perpendicular to the road
      for (double ls = s + 1.5; ls < s + front - 2.5; ls += 2.7) {
        if (!var.Chance(0.55)) continue;
        WorldObject car = Along(w, ls, side, property + 2.5 + 2.4, ObjectKind::kCar);
        car.yaw += static_cast<float>(M_PI / 2 + var.Uniform(-0.05, 0.05));
        car.size =
            Eigen::Vector3f(static_cast<float>(var.Uniform(4.0, 4.9)), 1.8f, static_cast<float>(var.Uniform(1.4, 1.7)));
        car.variant = static_cast<uint8_t>(var.Int(0, 2));
        car.reflectivity = static_cast<float>(var.Uniform(0.3, 1.8));
        placer.TryPlace(car, property);
      }
    }
    s += front + lay.Uniform(p.gap[0], p.gap[1]);
  }
  // Yard trees and bushes scattered behind the property line.
  const int yard = static_cast<int>(std::round(p.yard_trees_per_100m * (s1 - s0) / 100.0));
  for (int i = 0; i < yard; ++i) {
    const double s = lay.Uniform(s0, s1);
    WorldObject o =
        MakeTree(lay, Along(w, s, side, property + lay.Uniform(1.5, 35), ObjectKind::kTree), lay.Chance(0.6));
    placer.TryPlace(o, property + 0.5);
  }
  // Clutter: bins, boxes, benches on the sidewalk.
  const int clutter = static_cast<int>(std::round(p.clutter_per_100m * (s1 - s0) / 100.0));
  for (int i = 0; i < clutter; ++i) {
    WorldObject o = Along(w, var.Uniform(s0, s1), side, road + var.Uniform(0.8, 1.7), ObjectKind::kClutter);
    o.variant = static_cast<uint8_t>(var.Int(0, 2));  // bin, box, bench
    o.size = o.variant == 2 ? Eigen::Vector3f(1.8f, 0.5f, 0.8f)
                            : Eigen::Vector3f(0.6f, 0.6f, static_cast<float>(var.Uniform(0.8, 1.3)));
    o.reflectivity = static_cast<float>(var.Uniform(0.6, 1.6));
    placer.TryPlace(o, road + 0.3);
  }
}

}  // namespace

WorldConfig SmallSpaceWorld() {
  WorldConfig c;
  c.mount_height_m = 1.3;
  c.road_half_width_m = 1.2;
  c.sidewalk_m = 0.6;
  c.curb_height_m = 0.05;
  c.object_corridor_m = 25.0;
  c.ground_corridor_m = 30.0;
  c.tile_m = 32.0;
  c.ground_cell_m = 0.5;
  c.route_step_m = 1.0;
  c.block_templates = 4;
  c.block_min_m = 20.0, c.block_max_m = 45.0;
  c.terrain_amplitude_m = 0.2;
  c.verge_m = 0.3;
  c.small_spaces = true;
  return c;
}

Result<World> BuildWorld(const std::vector<Eigen::Vector3d>& route, const WorldConfig& config) {
  if (route.size() < 2) return MakeError("world: route needs at least 2 positions");
  if (config.tile_m <= 0 || config.ground_cell_m <= 0 || config.route_step_m <= 0)
    return MakeError("world: tile, ground cell and route step sizes must be positive");
  if (config.block_templates < 1) return MakeError("world: block_templates must be >= 1");
  std::vector<Eigen::Vector3d> line{route.front()};
  for (const auto& p : route)
    if ((p - line.back()).head<2>().norm() >= config.route_step_m) line.push_back(p);
  if ((route.back() - line.back()).head<2>().norm() > 0.1) line.push_back(route.back());
  if (line.size() < 2) return MakeError("world: route is shorter than one resampling step");

  World w;
  w.config = config;
  w.route = RouteIndex(std::move(line), 16.0);
  for (size_t b = 0; b == 0 || w.blocks.back().s1 < w.route.length(); ++b) {
    Block blk;
    blk.s0 = b == 0 ? 0.0 : w.blocks.back().s1;
    blk.s1 = blk.s0 + Uniform(Hash(config.seed, 0xb10cull, b), config.block_min_m, config.block_max_m);
    blk.template_id = static_cast<int>(Hash(config.seed, 0x7e3bull, b) % config.block_templates);
    blk.style = StyleOfTemplate(config.seed, blk.template_id, config.small_spaces);
    w.blocks.push_back(blk);
  }
  Placer placer(w);
  for (size_t b = 0; b < w.blocks.size(); ++b)
    for (int side : {-1, 1}) LayoutSide(w, placer, w.blocks[b], b, side);
  IndexTiles(w);
  return w;
}

// ----------------------------------------------------------------- meshing

namespace {

class MeshBuilder {
 public:
  explicit MeshBuilder(Mesh& m) : m_(m) {}
  uint32_t V(const Eigen::Vector3f& p) {
    m_.vertices.push_back(p);
    return static_cast<uint32_t>(m_.vertices.size() - 1);
  }
  void Tri(uint32_t a, uint32_t b, uint32_t c, const TriangleInfo& info) {
    m_.triangles.push_back({a, b, c});
    m_.info.push_back(info);
  }
  void Quad(uint32_t a, uint32_t b, uint32_t c, uint32_t d, const TriangleInfo& info) {
    Tri(a, b, c, info);
    Tri(a, c, d, info);
  }
  // Oriented box; `top` may differ from the sides (roof, car paint).
  void Box(const Eigen::Vector2f& c, float yaw, float len, float wid, float z0, float z1, const TriangleInfo& sides,
           const TriangleInfo& top) {
    const Eigen::Vector2f u(std::cos(yaw), std::sin(yaw)), v(-u.y(), u.x());
    uint32_t b[4], t[4];
    const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2f xy = c + u * (0.5f * len * su[i]) + v * (0.5f * wid * sv[i]);
      b[i] = V({xy.x(), xy.y(), z0});
      t[i] = V({xy.x(), xy.y(), z1});
    }
    for (int i = 0; i < 4; ++i) Quad(b[i], b[(i + 1) % 4], t[(i + 1) % 4], t[i], sides);
    Quad(t[0], t[1], t[2], t[3], top);
  }
  // Vertical n-gon prism (trunks, poles, bins).
  void Prism(const Eigen::Vector2f& c, float r, float z0, float z1, int n, const TriangleInfo& info) {
    const auto base = static_cast<uint32_t>(m_.vertices.size());
    for (int i = 0; i < n; ++i) {
      const float a = 2.f * static_cast<float>(M_PI) * i / n;
      V({c.x() + r * std::cos(a), c.y() + r * std::sin(a), z0});
      V({c.x() + r * std::cos(a), c.y() + r * std::sin(a), z1});
    }
    const uint32_t top = V({c.x(), c.y(), z1});
    for (int i = 0; i < n; ++i) {
      const uint32_t j = (i + 1) % n;
      Quad(base + 2 * i, base + 2 * j, base + 2 * j + 1, base + 2 * i + 1, info);
      Tri(base + 2 * i + 1, base + 2 * j + 1, top, info);
    }
  }
  void Cone(const Eigen::Vector3f& c, float r, float h, int n, const TriangleInfo& info) {
    const auto base = static_cast<uint32_t>(m_.vertices.size());
    for (int i = 0; i < n; ++i) {
      const float a = 2.f * static_cast<float>(M_PI) * i / n;
      V({c.x() + r * std::cos(a), c.y() + r * std::sin(a), c.z()});
    }
    const uint32_t apex = V({c.x(), c.y(), c.z() + h});
    const uint32_t mid = V(c);
    for (int i = 0; i < n; ++i) {
      Tri(base + i, base + (i + 1) % n, apex, info);
      Tri(base + i, base + (i + 1) % n, mid, info);
    }
  }
  // Lumpy ellipsoid from a once-subdivided icosahedron (80 faces).
  void Blob(const Eigen::Vector3f& c, const Eigen::Vector3f& radii, Stream& r, const TriangleInfo& info);

 private:
  Mesh& m_;
};

struct Icosphere {
  std::vector<Eigen::Vector3f> v;
  std::vector<std::array<uint32_t, 3>> f;
};

Icosphere MakeIcosphere() {
  const float t = (1.f + std::sqrt(5.f)) / 2.f;
  Icosphere s;
  s.v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
         {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<uint32_t, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                            {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                            {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                            {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  std::unordered_map<uint64_t, uint32_t> mid;
  auto midpoint = [&](uint32_t a, uint32_t b) {
    const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    s.v.push_back(0.5f * (s.v[a] + s.v[b]));
    return mid[key] = static_cast<uint32_t>(s.v.size() - 1);
  };
  for (const auto& tri : f) {
    const uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
    s.f.push_back({tri[0], a, c});
    s.f.push_back({tri[1], b, a});
    s.f.push_back({tri[2], c, b});
    s.f.push_back({a, b, c});
  }
  for (auto& p : s.v) p.normalize();
  return s;
}

void MeshBuilder::Blob(const Eigen::Vector3f& c, const Eigen::Vector3f& radii, Stream& r, const TriangleInfo& info) {
  static const Icosphere kSphere = MakeIcosphere();  // immutable table
  const auto base = static_cast<uint32_t>(m_.vertices.size());
  for (const auto& p : kSphere.v) V(c + (p.cwiseProduct(radii) * static_cast<float>(r.Uniform(0.8, 1.15))));
  for (const auto& f : kSphere.f) Tri(base + f[0], base + f[1], base + f[2], info);
}

TriangleInfo Info(Surface s, float reflectivity_scale, uint32_t id, uint8_t flags = 0, float pattern = 0) {
  TriangleInfo t;
  t.surface = s;
  t.reflectivity = BaseReflectivity(s) * reflectivity_scale;
  t.object_id = id;
  t.flags = flags;
  t.pattern = pattern;
  return t;
}

void MeshObject(MeshBuilder& mb, const WorldObject& o) {
  const Eigen::Vector2f c = o.base.head<2>();
  const float z = o.base.z();
  const float L = o.size.x(), W = o.size.y(), H = o.size.z();
  const Eigen::Vector2f u(std::cos(o.yaw), std::sin(o.yaw)), v(-u.y(), u.x());
  Stream r(Hash(0x0b1ec7ull, o.id, static_cast<uint64_t>(o.kind), static_cast<uint64_t>(o.variant)));
  switch (o.kind) {
    case ObjectKind::kBuilding: {
      const TriangleInfo wall = Info(Surface::kBuilding, o.reflectivity, o.id, kHasWindows, o.extra);
      const TriangleInfo roof = Info(Surface::kRoof, o.reflectivity, o.id);
      const float top = z + 0.3f + H;  // base is sunk 0.3 m
      if (o.variant == 2) {            // L shape: front bar plus a wing at one end
        const float side = r.Chance(0.5) ? 1.f : -1.f;
        mb.Box(c - v * (0.225f * W), o.yaw, L, 0.55f * W, z, top, wall, roof);
        mb.Box(c + u * (side * 0.3f * L), o.yaw, 0.4f * L, W, z, top, wall, roof);
      } else {
        mb.Box(c, o.yaw, L, W, z, top, wall, roof);
      }
      if (o.variant == 1) {  // gable roof, ridge along the length axis
        const float ridge = 0.35f * W;
        uint32_t e[4];
        const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
        for (int i = 0; i < 4; ++i) {
          const Eigen::Vector2f xy = c + u * (0.5f * L * su[i]) + v * (0.5f * W * sv[i]);
          e[i] = mb.V({xy.x(), xy.y(), top});
        }
        const Eigen::Vector2f r0 = c - u * (0.5f * L), r1 = c + u * (0.5f * L);
        const uint32_t a = mb.V({r0.x(), r0.y(), top + ridge}), b = mb.V({r1.x(), r1.y(), top + ridge});
        mb.Quad(e[0], e[1], b, a, roof);
        mb.Quad(e[3], e[2], b, a, roof);
        mb.Tri(e[0], e[3], a, wall);
        mb.Tri(e[1], e[2], b, wall);
      }
      break;
    }
    case ObjectKind::kTree: {
      const TriangleInfo trunk = Info(Surface::kTrunk, o.reflectivity, o.id);
      const TriangleInfo leaves = Info(Surface::kFoliage, o.reflectivity, o.id);
      const float crown = o.extra;
      if (o.variant == 2) {  // bush
        mb.Blob({c.x(), c.y(), z + 0.5f * H}, {crown, crown, 0.55f * H}, r, leaves);
      } else if (o.variant == 1) {  // conifer: stacked cones
        mb.Prism(c, 0.15f, z - 0.2f, z + 0.3f * H, 6, trunk);
        mb.Cone({c.x(), c.y(), z + 0.15f * H}, crown, 0.55f * H, 10, leaves);
        mb.Cone({c.x(), c.y(), z + 0.45f * H}, 0.7f * crown, 0.55f * H, 10, leaves);
      } else {  // broadleaf: trunk and a few lumpy blobs
        const float crown_base = z + H - 2.f * crown;
        mb.Prism(c, static_cast<float>(r.Uniform(0.12, 0.3)), z - 0.2f, crown_base + 0.5f * crown, 6, trunk);
        const int blobs = r.Int(2, 4);
        for (int i = 0; i < blobs; ++i) {
          const float a = static_cast<float>(r.Uniform(0, 2 * M_PI));
          const float off = static_cast<float>(r.Uniform(0.1, 0.45)) * crown;
          const Eigen::Vector3f bc(c.x() + off * std::cos(a), c.y() + off * std::sin(a),
                                   crown_base + crown * static_cast<float>(r.Uniform(0.8, 1.2)));
          const float br = crown * static_cast<float>(r.Uniform(0.6, 0.85));
          mb.Blob(bc, {br, br, br * 0.9f}, r, leaves);
        }
      }
      break;
    }
    case ObjectKind::kPole: {
      const TriangleInfo pole = Info(Surface::kPole, o.reflectivity, o.id);
      mb.Prism(c, 0.12f, z - 0.2f, z + H, 8, pole);
      if (o.variant == 0) {                        // arm over the road with a lamp head
        const Eigen::Vector2f dir = -v * o.extra;  // towards the road
        mb.Box(c + dir * 1.2f, o.yaw + static_cast<float>(M_PI / 2), 2.4f, 0.12f, z + H - 0.15f, z + H, pole, pole);
        mb.Box(c + dir * 2.3f, o.yaw, 0.5f, 0.3f, z + H - 0.35f, z + H - 0.1f, pole, pole);
      } else {  // sign plate facing the road
        const TriangleInfo sign = Info(Surface::kSign, 1.f, o.id);
        mb.Box(c, o.yaw, 0.7f, 0.04f, z + H - 0.8f, z + H, sign, sign);
      }
      break;
    }
    case ObjectKind::kFence:
      mb.Box(c, o.yaw, L, W, z - 0.1f, z + H, Info(Surface::kFence, o.reflectivity, o.id, o.variant == 0 ? kPorous : 0),
             Info(Surface::kFence, o.reflectivity, o.id));
      break;
    case ObjectKind::kWall:
      mb.Box(c, o.yaw, L, W, z, z + 0.3f + H, Info(Surface::kWall, o.reflectivity, o.id),
             Info(Surface::kWall, o.reflectivity, o.id));
      break;
    case ObjectKind::kHedge: {
      // Lumpy top: three blobs over a box core.
      const TriangleInfo hedge = Info(Surface::kHedge, o.reflectivity, o.id);
      mb.Box(c, o.yaw, L, W, z - 0.1f, z + 0.8f * H, hedge, hedge);
      for (int i = -1; i <= 1; ++i)
        mb.Blob({c.x() + u.x() * i * L / 3, c.y() + u.y() * i * L / 3, z + 0.8f * H}, {L / 3, 0.5f * W, 0.2f * H}, r,
                hedge);
      break;
    }
    case ObjectKind::kCar: {
      const TriangleInfo paint = Info(Surface::kCar, o.reflectivity, o.id);
      const TriangleInfo glass = Info(Surface::kCarGlass, 1.f, o.id);
      const float clearance = 0.28f, belt = z + 0.55f * H + 0.1f;
      mb.Box(c, o.yaw, L, W, z + clearance, belt, paint, paint);
      // Wheels, so that rays under the body are blocked at the axles.
      for (float su : {-0.32f, 0.32f})
        for (float sv : {-0.42f, 0.42f})
          mb.Box(c + u * (su * L) + v * (sv * W), o.yaw, 0.65f, 0.22f, z, z + clearance + 0.05f, paint, paint);
      const float cabin = o.variant == 2 ? 0.85f : o.variant == 1 ? 0.6f : 0.5f;
      const float shift = o.variant == 0 ? -0.05f : -0.5f * (1 - cabin) + 0.05f;
      mb.Box(c + u * (shift * L), o.yaw, cabin * L, 0.9f * W, belt, z + H - 0.04f, glass, paint);
      break;
    }
    case ObjectKind::kClutter: {
      const TriangleInfo info = Info(Surface::kClutter, o.reflectivity, o.id);
      if (o.variant == 0)
        mb.Prism(c, 0.5f * L, z, z + H, 8, info);
      else
        mb.Box(c, o.yaw, L, W, z, z + H, info, info);
      break;
    }
  }
}

// Ground height field of the tile.
void MeshGround(MeshBuilder& mb, const World& w, TileKey key) {
  const WorldConfig& c = w.config;
  const int n = static_cast<int>(std::round(c.tile_m / c.ground_cell_m));
  const double cell = c.tile_m / n;
  const Eigen::Vector2d origin(key.ix * c.tile_m, key.iy * c.tile_m);
  std::vector<GroundSample> g((n + 1) * (n + 1));
  std::vector<uint32_t> vid((n + 1) * (n + 1), UINT32_MAX);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) g[j * (n + 1) + i] = SampleGround(w, origin + Eigen::Vector2d(i * cell, j * cell));
  auto vertex = [&](int i, int j) {
    uint32_t& id = vid[j * (n + 1) + i];
    if (id == UINT32_MAX) {
      const Eigen::Vector2d xy = origin + Eigen::Vector2d(i * cell, j * cell);
      id = mb.V(Eigen::Vector3f(static_cast<float>(xy.x()), static_cast<float>(xy.y()),
                                static_cast<float>(g[j * (n + 1) + i].z)));
    }
    return id;
  };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const GroundSample* s[4] = {&g[j * (n + 1) + i], &g[j * (n + 1) + i + 1], &g[(j + 1) * (n + 1) + i + 1],
                                  &g[(j + 1) * (n + 1) + i]};
      double dmean = 0;
      bool ok = true;
      for (auto* p : s) {
        ok &= std::isfinite(p->distance);
        dmean += 0.25 * p->distance;
      }
      if (!ok) continue;
      Surface surf = Surface::kRoad;
      if (dmean > c.road_half_width_m + c.sidewalk_m) {
        const BlockStyle st = w.BlockAt(s[0]->s).style;
        surf = st == BlockStyle::kCommercial || st == BlockStyle::kIndustrial ? Surface::kParking : Surface::kTerrain;
      } else if (dmean > c.road_half_width_m) {
        surf = Surface::kSidewalk;
      }
      // Per-cell reflectivity jitter: asphalt patches, grass tufts.
      const float jitter = static_cast<float>(Uniform(Hash(c.seed, 0x9d0ull, key.Packed(), j * n + i), 0.8, 1.2));
      mb.Quad(vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1), vertex(i, j + 1), Info(surf, jitter, 0));
    }
  }
}

// Curbs (vertical face plus a sidewalk-wide top) and solid edge lines along
// every route segment whose midpoint lies in the tile; skipped where the
// offset point falls inside the road of another pass of the route.
void MeshCurbs(MeshBuilder& mb, const World& w, TileKey key) {
  const WorldConfig& c = w.config;
  const auto& pts = w.route.points();
  const double rw = c.road_half_width_m;
  const double cap = std::max(c.sidewalk_m, 2 * c.ground_cell_m) + 0.1;
  auto normal_at = [&](size_t i) {
    const size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, pts.size() - 1);
    const Eigen::Vector2d t = (pts[b] - pts[a]).head<2>().normalized();
    return Eigen::Vector2d(-t.y(), t.x());
  };
  auto valid = [&](const Eigen::Vector2d& q) { return w.route.Query(q, rw).distance >= rw - 0.3; };
  for (size_t i = 0; i + 1 < pts.size(); ++i) {
    const Eigen::Vector2d mid = 0.5 * (pts[i] + pts[i + 1]).head<2>();
    if (!(w.TileOf(mid) == key)) continue;
    const Eigen::Vector2d n0 = normal_at(i), n1 = normal_at(i + 1);
    for (int side : {-1, 1}) {
      const Eigen::Vector2d a = pts[i].head<2>() + side * rw * n0, b = pts[i + 1].head<2>() + side * rw * n1;
      if (!valid(a) || !valid(b)) continue;
      const float za = static_cast<float>(pts[i].z() - c.mount_height_m);
      const float zb = static_cast<float>(pts[i + 1].z() - c.mount_height_m);
      const float h = static_cast<float>(c.curb_height_m);
      auto P = [](const Eigen::Vector2d& xy, float z) {
        return Eigen::Vector3f(static_cast<float>(xy.x()), static_cast<float>(xy.y()), z);
      };
      const TriangleInfo curb = Info(Surface::kCurb, 1.f, 0), walk = Info(Surface::kSidewalk, 1.f, 0);
      const uint32_t a0 = mb.V(P(a, za - 0.05f)), b0 = mb.V(P(b, zb - 0.05f));
      const uint32_t a1 = mb.V(P(a, za + h)), b1 = mb.V(P(b, zb + h));
      mb.Quad(a0, b0, b1, a1, curb);
      const Eigen::Vector2d ao = pts[i].head<2>() + side * (rw + cap) * n0,
                            bo = pts[i + 1].head<2>() + side * (rw + cap) * n1;
      mb.Quad(a1, b1, mb.V(P(bo, zb + h)), mb.V(P(ao, za + h)), walk);
      // Edge line 0.3..0.45 m inside the curb.
      const TriangleInfo paint = Info(Surface::kLaneMarking, 1.f, 0);
      const Eigen::Vector2d la = pts[i].head<2>() + side * (rw - 0.3) * n0,
                            lb = pts[i + 1].head<2>() + side * (rw - 0.3) * n1;
      const Eigen::Vector2d li = pts[i].head<2>() + side * (rw - 0.45) * n0,
                            lj = pts[i + 1].head<2>() + side * (rw - 0.45) * n1;
      mb.Quad(mb.V(P(li, za + 0.01f)), mb.V(P(lj, zb + 0.01f)), mb.V(P(lb, zb + 0.01f)), mb.V(P(la, za + 0.01f)),
              paint);
    }
  }
}

}  // namespace

Mesh MeshTile(const World& world, TileKey key) {
  Mesh mesh;
  MeshBuilder mb(mesh);
  MeshGround(mb, world, key);
  MeshCurbs(mb, world, key);
  auto it = world.tile_objects.find(key.Packed());
  if (it != world.tile_objects.end())
    for (uint32_t k : it->second) MeshObject(mb, world.objects[k]);
  return mesh;
}

}  // namespace cairn::sim
