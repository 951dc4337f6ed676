#!/usr/bin/env bash
# The main job on the embedded default: simulate two mapping sessions of the
# same stretch of the real Boreas route (two days, different sensors, with
# the world changed in between), build submaps, store them compressed in the
# embedded map store, and print the store's summary.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${CAIRN_DEMO_OUT:-out/demo}
DIST=${CAIRN_DEMO_DISTANCE_M:-600}
BOREAS=../shared/data/boreas_2session_poses
S1=$BOREAS/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$BOREAS/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
if [ ! -f "$S1" ]; then
  echo "demo: $S1 not found; the demo needs ../shared/data beside the repository" >&2
  exit 1
fi

scripts/setup.sh
scripts/build.sh --target cairn-sim cairn-map

rm -rf "$OUT"
mkdir -p "$OUT"
echo "demo: simulating session 1 (HDL-64E, 2021-08-05 route) and session 2 (OS1-64, 2021-09-02 route, world changed)"
build/tools/cairn-sim generate --route "$S1" --session-index 0 --preset hdl64 --every-m 1 \
  --max-distance-m "$DIST" --out "$OUT/session1"
build/tools/cairn-sim generate --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 1 \
  --max-distance-m "$DIST" --out "$OUT/session2"

echo "demo: building submaps into $OUT/map.db"
build/tools/cairn-map build --store "$OUT/map.db" --session 2021-08-05 --sensor HDL-64E --kitti "$OUT/session1"
# Session 2 is ingested as if interrupted before its commit, then resumed:
# ids are client-given and records identical, so the rerun stores nothing twice.
build/tools/cairn-map build --store "$OUT/map.db" --session 2021-09-02 --sensor OS1-64 --kitti "$OUT/session2" --no-commit
echo "demo: resuming the open session 2021-09-02:"
build/tools/cairn-map build --store "$OUT/map.db" --session 2021-09-02 --sensor OS1-64 --kitti "$OUT/session2"
echo
build/tools/cairn-map summary --store "$OUT/map.db"
