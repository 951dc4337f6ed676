#!/usr/bin/env bash
# tools/camera_candidates.py on tests/data/camera-candidates-sample.csv (three
# camera queries: answered right, right place verified but beaten, no right
# place; rows out of rank order and a LiDAR row to ignore): every figure it
# prints is the one worked out by hand.
#   tests/camera_candidates_smoke.sh [SOURCE_DIR]
set -euo pipefail
SRC=${1:-$(cd "$(dirname "$0")/.." && pwd)}
out=$(/usr/bin/python3 "$SRC/tools/camera_candidates.py" "$SRC/tests/data/camera-candidates-sample.csv")
echo "$out"
fails=0
expect() { grep -qxF -- "$1" <<<"$out" || { echo "camera_candidates_smoke: FAIL: missing line: $1" >&2; fails=$((fails + 1)); }; }
expect "  verified right: 2 candidates, median inliers 26, none 0.000, >= 15 0.500"
expect "  verified wrong: 4 candidates, median inliers 4.5, none 0.500, >= 15 0.250"
expect "  ranks: R@1 0.333, R@8 0.667, R@25 0.667 (25 m)"
expect "  lost among the verified: 1; winner / right >= 15 inliers: no/no 1"
[ "$fails" -eq 0 ] && echo "camera_candidates_smoke: PASSED"
exit "$fails"
