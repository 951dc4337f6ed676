#pragma once
// Stream consistency: the scans of one Localize stream come in order, with
// times, from one platform. A reliable prior that moved farther from the
// stream's previous reliable answer than the elapsed time allows is not
// trusted (reason "inconsistent_with_stream: ..."); answers that agree are
// counted. Several inconsistent answers that agree with each other replace
// the stream's track: it was the track that was wrong.
#include <cstdint>
#include <optional>

#include "localize/localizer.h"
#include "map/platform.h"

namespace cairn {

struct StreamCheckConfig {
  double sigmas = 3.0;       // each prior's position uncertainty counts this many sigmas
  double slack_m = 2.0;      // on top of speed x time: timing jitter, registration error
  double slack_deg = 10.0;
  int switch_after = 3;      // agreeing inconsistent answers that replace the track
};

struct StreamTrack {
  struct Anchor {
    Pose pose = Pose::Identity();
    int64_t time_ns = 0;
    double sigma_m = 0;  // position uncertainty of the prior
    int agreeing = 0;    // consecutive agreeing reliable answers, this one included
  };
  std::optional<Anchor> track;       // the stream's last trusted answer
  std::optional<Anchor> challenger;  // the last answer that contradicted it
};

struct StreamVerdict {
  bool checked = false;   // a reliable prior with a time met a track
  bool consistent = false;
  int agreeing = 0;       // the track's agreeing count after this answer (0: this prior is not reliable)
};

// Checks `prior` (time_ns: the scan's; 0 = unknown: it restarts the track
// unchecked) against the track and updates both: an inconsistent prior
// becomes unreliable with the reason.
StreamVerdict CheckStream(StreamTrack* stream, int64_t time_ns, const PlatformProfile& platform, PosePrior* prior,
                          const StreamCheckConfig& config = {});

}  // namespace cairn
