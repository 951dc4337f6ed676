#pragma once
// Routes for the simulator: real trajectories (Boreas Applanix CSV) moved to
// a shared map origin, generated street-grid drives, and selection of scan
// poses by travelled distance / time windows.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "common/result.h"
#include "geometry/pose.h"
#include "io/trajectory.h"

namespace cairn::sim {

// First pose's position of a Boreas CSV: the map origin that every session
// of one experiment subtracts, so that all of them share one map frame.
Result<Eigen::Vector3d> OriginFromBoreasCsv(const std::string& path);

// Boreas CSV poses with `origin` subtracted from the translations.
Result<std::vector<StampedPose>> LoadBoreasRoute(const std::string& path, const Eigen::Vector3d& origin);

struct GeneratedRouteConfig {
  uint64_t seed = 1;
  double length_m = 1500.0;  // total driven distance
  double block_m = 110.0;    // street grid spacing
  double turn_radius_m = 10.0;
  double speed_mps = 10.0;
  double rate_hz = 10.0;  // pose rate, as a real INS log
  double grade = 0.03;    // peak road grade of the gentle hills
  // > 0: streets between intersections bend, every ~25 m piece turning by a
  // random angle up to this many degrees, as real roads do (a straight grid
  // teaches nothing about curves). 0: a straight grid.
  double bend_deg = 0.0;
};

// A drive on a street grid: straight (or bent) segments, rounded turns at
// intersections (chosen from the seed), slow hills. The sensor stays
// upright; yaw follows the travel direction.
std::vector<StampedPose> GenerateRoute(const GeneratedRouteConfig& config);

struct ScanSelectConfig {
  double every_m = 1.0;         // one scan per this much travel (0: use every_s)
  double every_s = 0.0;         // one scan per this much time (used when every_m == 0)
  double start_m = 0.0;         // skip this much travel first
  double max_distance_m = 0.0;  // stop after this much travel past start (0: to the end)
  size_t max_scans = 0;         // 0: unlimited
};

// The drive moved sideways by `offset_m` (positive: to the vehicle's left),
// perpendicular to its heading: another lane of the same road. The world
// stays built around the original line.
std::vector<StampedPose> ShiftLaterally(std::vector<StampedPose> route, double offset_m);

// The drive in the opposite direction: poses in reverse order, turned 180
// degrees about the vertical, timestamps running forward from the first.
std::vector<StampedPose> Reversed(const std::vector<StampedPose>& route);

// How a sensor rides on a platform that is not a car: tilted on its mount
// and rocking with the gait of whoever carries it (or the bumps a small
// robot rolls over). Angles in degrees.
struct CarryConfig {
  double pitch_deg = 0.0, roll_deg = 0.0;  // constant mount tilt (pitch > 0: looking down ahead)
  double sway_deg = 0.0;                   // gait: pitch rocks by this much, roll by 0.6x it
  double yaw_sway_deg = 0.0;               // heading wobble about the direction of travel
  double step_hz = 1.8;                    // gait frequency
  double bob_m = 0.0;                      // vertical bounce
  // A vehicle's slow roll and pitch (camber, grade, suspension) over the
  // distance driven: per axis three waves of 40-250 m with random phases,
  // each of half this amplitude. 1.5 gives what the two Boreas drives
  // log (|roll| and |pitch| median 0.7-0.8 deg, p95 1.8-2.2).
  double attitude_deg = 0.0;
  uint64_t seed = 1;  // phases of the gait and of the attitude
};

// The route as a carried sensor follows it: positions stay on the route
// (the world is built around it), orientation and height move.
std::vector<StampedPose> Carry(std::vector<StampedPose> route, const CarryConfig& config);

// Indices into `route` of the scan poses.
Result<std::vector<size_t>> SelectScans(const std::vector<StampedPose>& route, const ScanSelectConfig& config);

// Cumulative travelled distance (xy+z) at every pose.
std::vector<double> TravelledDistance(const std::vector<StampedPose>& route);

// Positions resampled every `step_m` of travel (stationary stretches
// collapse), the polyline the world is built around.
std::vector<Eigen::Vector3d> ResampleByDistance(const std::vector<StampedPose>& route, double step_m);

}  // namespace cairn::sim
