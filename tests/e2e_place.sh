#!/usr/bin/env bash
# End-to-end place recognition on a short simulated two-session route: the
# map is built from one session (HDL-64E), queried with the other (OS1-64,
# world changed) through cairn-eval, and the report's recall and pose-prior
# errors are checked against the simulator's ground truth.
set -euo pipefail
BIN=$1        # build/tools
SHARED=$2     # ../shared/data
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
S1=$SHARED/boreas_2session_poses/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$SHARED/boreas_2session_poses/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
if [ ! -f "$S1" ]; then
  echo "shared data not found: $S1"
  if [ "${CAIRN_REQUIRE_DATA:-0}" = 1 ]; then echo "CAIRN_REQUIRE_DATA=1: failing"; exit 1; fi
  exit 77  # ctest: skipped
fi
# The tools' progress goes to a log; a tool that fails shows its end and the free space.
failed() { echo "$1 failed:"; tail -n 20 "$WORK/log"; df -h "$WORK" | tail -n 1; exit 1; }
"$BIN/cairn-sim" generate --route "$S1" --session-index 0 --preset hdl64 --every-m 1 --start-m 1000 \
  --max-distance-m 300 --out "$WORK/db" >> "$WORK/log" 2>&1 || failed "cairn-sim (database)"
"$BIN/cairn-sim" generate --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 5 \
  --start-m 1000 --max-distance-m 300 --out "$WORK/q" >> "$WORK/log" 2>&1 || failed "cairn-sim (queries)"
"$BIN/cairn-eval" --benchmark e2e --database "$WORK/db" --query "$WORK/q" --out "$WORK/out" \
  --quick --variants none,trigger --query-every-m 15 2>> "$WORK/log" || failed cairn-eval
/usr/bin/python3 - "$WORK/out/e2e.json" <<'PY'
import json, sys
rep = {r["rerank"]: r for r in json.load(open(sys.argv[1]))}
fails = []
def check(name, value, op, bound):
    ok = value is not None and (value >= bound if op == ">=" else value <= bound)
    print(f"{name}: {value} (want {op} {bound}) {'ok' if ok else 'FAIL'}")
    if not ok: fails.append(name)
for variant in ("none", "trigger"):
    r = rep[variant]["results"]
    check(f"{variant} R@1 25m clean", r["25m"]["clean"]["recall_at_1"], ">=", 0.8)
    check(f"{variant} R@5 25m clean", r["25m"]["clean"]["recall_at_5"], ">=", 0.9)
    check(f"{variant} R@1 25m yaw180", r["25m"]["yaw180"]["recall_at_1"], ">=", 0.7)
    check(f"{variant} pose median m", r["25m"]["clean"]["pose_error_m_median"], "<=", 0.15)
    check(f"{variant} pose median deg", r["25m"]["clean"]["pose_error_deg_median"], "<=", 0.5)
check("trigger ratio", rep["trigger"]["results"]["25m"]["clean"]["trigger_ratio"], "<=", 0.75)
sys.exit(1 if fails else 0)
PY
# The curve data beside the report: one entry per variant, threshold and
# condition, and tools/plot_eval.py draws every figure from it.
/usr/bin/python3 - "$WORK/out/e2e-curves.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
got = sorted((e["variant"], e["match_threshold"], e["condition"]) for e in c["curves"])
want = sorted((v, t, k) for v in ("none", "trigger") for t in ("25m", "4m") for k in ("clean", "yaw180"))
print(f"curves: {len(got)} entries, {len(c['database']['x'])} database points")
sys.exit(0 if got == want and c["database"]["x"] else f"curves: entries {got}, want {want}")
PY
if /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
  /usr/bin/python3 "$(dirname "$0")/../tools/plot_eval.py" "$WORK/out" --out "$WORK/png" >/dev/null
  for f in none-pr none-recall-at-n none-route trigger-pr trigger-recall-at-n trigger-route pr recall-at-n; do
    [ -s "$WORK/png/e2e-$f.png" ] || { echo "plot_eval.py wrote no $WORK/png/e2e-$f.png"; exit 1; }
  done
  echo "figures: ok"
else
  echo "figures: not drawn (no matplotlib; scripts/setup.sh installs python3-matplotlib)"
fi
