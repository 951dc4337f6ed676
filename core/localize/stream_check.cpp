#include "localize/stream_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cairn {
namespace {

double PositionSigma(const PosePrior& p) {
  const double v = p.covariance.topLeftCorner<3, 3>().diagonal().maxCoeff();
  return std::isfinite(v) && v > 0 ? std::sqrt(v) : 0.0;
}

struct Motion {
  double moved_m = 0, turned_deg = 0, allowed_m = 0, allowed_deg = 0, dt_s = 0;
  bool within() const { return moved_m <= allowed_m && turned_deg <= allowed_deg; }
};

Motion Compare(const StreamTrack::Anchor& from, const Pose& pose, double sigma_m, int64_t time_ns,
               const PlatformProfile& platform, const StreamCheckConfig& c) {
  Motion m;
  m.dt_s = std::abs(static_cast<double>(time_ns - from.time_ns)) * 1e-9;
  m.moved_m = (pose.translation() - from.pose.translation()).norm();
  m.turned_deg = RotationAngle(from.pose, pose) * 180.0 / M_PI;
  m.allowed_m = platform.max_speed_mps * m.dt_s + c.sigmas * (sigma_m + from.sigma_m) + c.slack_m;
  m.allowed_deg = platform.max_yaw_rate_dps * m.dt_s + c.slack_deg;
  return m;
}

}  // namespace

StreamVerdict CheckStream(StreamTrack* s, int64_t time_ns, const PlatformProfile& platform, PosePrior* prior,
                          const StreamCheckConfig& c) {
  StreamVerdict v;
  if (!prior->valid || !prior->reliable) return v;
  const StreamTrack::Anchor here{prior->pose, time_ns, PositionSigma(*prior), 1};
  if (!s->track || time_ns == 0 || s->track->time_ns == 0) {
    // Nothing to compare with (or no times to compare by): this answer starts the track.
    s->track = here;
    s->challenger.reset();
    v.agreeing = 1;
    return v;
  }
  v.checked = true;
  const Motion m = Compare(*s->track, prior->pose, here.sigma_m, time_ns, platform, c);
  if (m.within()) {
    const int agreeing = s->track->agreeing + 1;
    s->track = here;
    s->track->agreeing = agreeing;
    s->challenger.reset();
    v.consistent = true;
    v.agreeing = agreeing;
    return v;
  }
  // Inconsistent. If it agrees with the previous contradicting answers often
  // enough, those were right and the track was wrong: they become the track.
  StreamTrack::Anchor next = here;
  if (s->challenger && Compare(*s->challenger, prior->pose, here.sigma_m, time_ns, platform, c).within())
    next.agreeing = s->challenger->agreeing + 1;
  if (next.agreeing >= c.switch_after) {
    s->track = next;
    s->challenger.reset();
    v.consistent = true;
    v.agreeing = next.agreeing;
    return v;
  }
  s->challenger = next;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "inconsistent_with_stream: %.1f m and %.0f degrees from the stream's previous answer %.2f s earlier "
                "(at most %.1f m and %.0f degrees for platform '%s')",
                m.moved_m, m.turned_deg, m.dt_s, m.allowed_m, m.allowed_deg, platform.name.c_str());
  prior->reliable = false;
  prior->reason = buf;
  return v;
}

}  // namespace cairn
