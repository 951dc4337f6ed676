#!/usr/bin/env bash
# The main job, over a real server on the embedded default store:
#  1. simulate two sessions of the same stretch of the real Boreas route
#     (two days, HDL-64E then OS1-64, the world changed in between);
#  2. start cairn-server on a loopback port with an embedded SQLite store;
#  3. `cairn ingest` the first session (submaps built client-side, Draco);
#  4. `cairn localize` the second: Recall@1 and pose errors against the
#     simulator's ground truth;
#  5. `cairn fetch` the region around the first query;
#  6. stop the server cleanly (SIGTERM) and print the store's summary.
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
scripts/build.sh --target cairn-sim cairn-map cairn-server cairn

rm -rf "$OUT"
mkdir -p "$OUT"
echo "demo: simulating session 1 (HDL-64E, 2021-08-05 route) and session 2 (OS1-64, 2021-09-02 route, world changed)"
build/tools/cairn-sim generate --route "$S1" --session-index 0 --preset hdl64 --every-m 1 \
  --max-distance-m "$DIST" --out "$OUT/session1"
build/tools/cairn-sim generate --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 10 \
  --max-distance-m "$DIST" --out "$OUT/session2"

echo "demo: starting cairn-server with the embedded store $OUT/map.db"
build/server/cairn-server --listen 127.0.0.1:0 --port-file "$OUT/port" --store "$OUT/map.db" \
  --log-level warn > "$OUT/server.log" 2>&1 &
SERVER_PID=$!
trap 'kill $SERVER_PID 2>/dev/null || true' EXIT
for _ in $(seq 1 100); do [ -s "$OUT/port" ] && break; sleep 0.1; done
[ -s "$OUT/port" ] || { echo "demo: the server did not start; see $OUT/server.log" >&2; exit 1; }
SERVER=127.0.0.1:$(cat "$OUT/port")
CAIRN="build/client/cli/cairn --server $SERVER"

echo "demo: ingesting session 1 over gRPC ($SERVER)"
$CAIRN ingest "$OUT/session1" --session 2021-08-05 --sensor HDL-64E
$CAIRN info

echo "demo: localizing session 2 against the map"
$CAIRN localize "$OUT/session2" --csv "$OUT/localize.csv"

read -r X Y < <(awk 'NR == 1 { print $4, $8 }' "$OUT/session2/poses.txt")
echo "demo: fetching the submaps whose extent covers the first query position ($X, $Y)"
$CAIRN fetch --around "$X,$Y" --radius 1 --out "$OUT/region" | tail -n 3
echo "demo: $(ls "$OUT/region" | wc -l) submaps written to $OUT/region"

echo "demo: stopping the server"
kill -TERM $SERVER_PID
wait $SERVER_PID || true
trap - EXIT
build/tools/cairn-map summary --store "$OUT/map.db"
