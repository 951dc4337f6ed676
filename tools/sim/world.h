#pragma once
// Procedural world around a route: a list of parametric objects (buildings,
// trees, poles, fences, walls, hedges, parked cars, clutter) laid out along
// the route in blocks, plus a ground height field with roads and curbs.
// Objects are cheap parameters for the whole route; triangles are made per
// square tile on demand (MeshTile), so an 8 km route stays small in memory.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "common/result.h"

namespace cairn::sim {

enum class Surface : uint8_t {
  kRoad,
  kLaneMarking,
  kParking,
  kSidewalk,
  kCurb,
  kTerrain,
  kBuilding,
  kRoof,
  kTrunk,
  kFoliage,
  kPole,
  kSign,
  kFence,
  kWall,
  kHedge,
  kCar,
  kCarGlass,
  kClutter,
  kWeather,
  kCount
};
const char* SurfaceName(Surface s);
// SemanticKITTI class id of a surface (road 40, building 50, car 10, ...).
uint16_t SemanticKittiLabel(Surface s);

enum class ObjectKind : uint8_t { kBuilding, kTree, kPole, kFence, kWall, kHedge, kCar, kClutter };
const char* ObjectKindName(ObjectKind k);

struct WorldObject {
  uint32_t id = 0;  // stable across sessions: changes keep ids of what they keep
  ObjectKind kind = ObjectKind::kBuilding;
  uint8_t variant = 0;                             // roof style, tree species, pole type, fence type...
  Eigen::Vector3f base = Eigen::Vector3f::Zero();  // footprint centre on the ground
  float yaw = 0.f;                                 // of the length axis
  Eigen::Vector3f size = Eigen::Vector3f::Ones();  // length, width, height
  float reflectivity = 1.f;                        // multiplies the surface's base reflectivity
  float extra = 0.f;                               // building: window spacing; tree: crown radius

  bool operator==(const WorldObject&) const = default;
};

struct WorldConfig {
  uint64_t seed = 1;
  double mount_height_m = 1.8;     // ground is built this far below the route
  double road_half_width_m = 5.5;  // from the driven path to the curb
  double sidewalk_m = 2.0;
  double curb_height_m = 0.14;
  double object_corridor_m = 60.0;  // objects only this close to the route
  double ground_corridor_m = 80.0;  // ground only this close to the route
  double tile_m = 64.0;
  double ground_cell_m = 1.0;
  double route_step_m = 2.0;  // resampling of the route polyline
  int block_templates = 6;    // distinct block layouts: repeats cause perceptual aliasing
  double block_min_m = 70.0, block_max_m = 140.0;
  double terrain_amplitude_m = 0.5;  // undulation of lawns away from the road
  double verge_m = 2.5;              // from the sidewalk's outer edge to the property line
  // Blocks are alleys and courtyards (kAlley, kCourtyard) instead of streets.
  bool small_spaces = false;
};

// A world for sensors carried on foot or by small robots: a footpath between
// alleys (buildings and walls a metre or two away) and courtyards (trees,
// hedges, benches and bins), no parked cars; most surfaces within 20 m.
WorldConfig SmallSpaceWorld();

// Nearest-point queries on the route polyline (2D, with altitude).
class RouteIndex {
 public:
  RouteIndex() = default;
  RouteIndex(std::vector<Eigen::Vector3d> polyline, double cell_m);

  struct Nearest {
    double distance = std::numeric_limits<double>::infinity();
    double altitude = 0.0;  // route altitude at the nearest point
    double s = 0.0;         // arc length at the nearest point
    size_t segment = 0;
  };
  // Nearest point within max_distance (distance is +inf when none).
  Nearest Query(const Eigen::Vector2d& xy, double max_distance) const;

  const std::vector<Eigen::Vector3d>& points() const { return pts_; }
  const std::vector<double>& arc_length() const { return s_; }
  double length() const { return s_.empty() ? 0.0 : s_.back(); }
  // Position, unit tangent and left normal at arc length s.
  void Frame(double s, Eigen::Vector3d* pos, Eigen::Vector2d* tangent, Eigen::Vector2d* left) const;

 private:
  uint64_t Cell(int64_t cx, int64_t cy) const;
  std::vector<Eigen::Vector3d> pts_;
  std::vector<double> s_;
  double cell_m_ = 16.0;
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid_;  // cell -> segment ids
};

enum class BlockStyle : uint8_t { kResidential, kApartments, kCommercial, kPark, kIndustrial, kAlley, kCourtyard };

struct Block {
  double s0 = 0, s1 = 0;  // arc-length span on the route
  int template_id = 0;    // blocks sharing a template share their layout
  BlockStyle style = BlockStyle::kResidential;
};

struct TileKey {
  int32_t ix = 0, iy = 0;
  bool operator==(const TileKey&) const = default;
  uint64_t Packed() const {
    return (static_cast<uint64_t>(static_cast<uint32_t>(ix)) << 32) | static_cast<uint32_t>(iy);
  }
};

struct World {
  WorldConfig config;
  RouteIndex route;
  std::vector<Block> blocks;
  std::vector<WorldObject> objects;
  std::unordered_map<uint64_t, std::vector<uint32_t>> tile_objects;  // TileKey -> object index

  // Ground height (map frame z) at xy: route altitude minus mount height, a
  // curb step off the road, undulating lawns further out.
  double GroundHeight(const Eigen::Vector2d& xy) const;
  const Block& BlockAt(double s) const;
  TileKey TileOf(const Eigen::Vector2d& xy) const;
  size_t Count(ObjectKind kind) const;
};

// Lays out the world around `route` (map frame positions, e.g. from
// ResampleByDistance or the raw poses; resampled again internally).
Result<World> BuildWorld(const std::vector<Eigen::Vector3d>& route, const WorldConfig& config);
// Rebuilds World::tile_objects after objects changed.
void IndexTiles(World& world);

struct TriangleInfo {
  Surface surface = Surface::kTerrain;
  uint8_t flags = 0;  // kHasWindows...
  float reflectivity = 0.3f;
  float pattern = 0.f;     // window spacing for facades
  uint32_t object_id = 0;  // 0 for ground, curbs and markings
};
constexpr uint8_t kHasWindows = 1;  // facade: glass where the window grid says so
constexpr uint8_t kPorous = 2;      // chain-link fence: most rays pass through

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<TriangleInfo> info;  // one per triangle
  size_t size() const { return triangles.size(); }
};

// Ground, curbs, lane markings of one tile plus the objects whose base lies
// in it. A pure function of (world, key): tiles can be made in any order.
Mesh MeshTile(const World& world, TileKey key);

// Base reflectivity (0..1) of a surface at normal incidence.
float BaseReflectivity(Surface s);

}  // namespace cairn::sim
