#!/usr/bin/env bash
# Pose-prior honesty in every setting, and Recall@1 beside it:
#   scripts/eval-platforms.sh OUTDIR [--quick]
# Each setting is one cairn-eval run writing OUTDIR/<setting>.json; the
# table at the end is read from those files.
#  sim-boreas    the database and revisits of scripts/eval.sh (HDL-64E map,
#                OS1-64 and HDL-64E revisits along the other drive).
#  sim-sensors   the same map, revisited by other sensors with other changes:
#                a 16-beam VLP-16 and a 128-beam OS2-128.
#  sim-handheld  another world (seed 31) of alleys and courtyards, walked
#                with a hand-held 32-beam unit: tilted 15 degrees, swaying
#                with the gait, 60 degrees blocked by the person, ranges
#                cropped at 20 m. Map: one walk; queries: the walk repeated
#                on the other side of the path, and walked in reverse.
# OUTDIR/sim is reused between runs (scans are simulated once).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: scripts/eval-platforms.sh OUTDIR [--quick]}
QUICK=${2:-}
BOREAS=../shared/data/boreas_2session_poses
S1=$BOREAS/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$BOREAS/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
DIST=0; WALK=1200; EVERY=40; SIM=$OUT/sim; TAG=
COND=(--conditions "${CAIRN_EVAL_CONDITIONS:-clean,yaw180,down80}")
# --quick simulates and maps apart, so a later full run never reuses its shorter sessions.
if [ "$QUICK" = "--quick" ]; then DIST=600; WALK=300; EVERY=20; COND=(--quick); SIM=$OUT/sim-quick; TAG=-quick; fi
start=$(date +%s)
scripts/build.sh --target cairn-sim cairn-eval
mkdir -p "$SIM"
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@"; }
gen "$SIM/db" --route "$S1" --session-index 0 --preset hdl64 --every-m 2 --max-distance-m "$DIST"
gen "$SIM/q1" --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 10 --max-distance-m "$DIST"
gen "$SIM/q2" --route "$S2" --origin-from "$S1" --session-index 2 --preset hdl64 --every-m 10 --max-distance-m "$DIST"
gen "$SIM/q3" --route "$S2" --origin-from "$S1" --session-index 3 --preset vlp16 --every-m 10 --max-distance-m "$DIST"
gen "$SIM/q4" --route "$S2" --origin-from "$S1" --session-index 4 --preset os2-128 --every-m 10 --max-distance-m "$DIST"
HH=(--generate-route "$WALK" --platform handheld --seed 31 --preset xt32)
gen "$SIM/hh0" "${HH[@]}" --session-index 0 --every-m 1
gen "$SIM/hh1" "${HH[@]}" --session-index 1 --lateral-offset-m 0.6 --every-m 5
gen "$SIM/hh2" "${HH[@]}" --session-index 2 --reverse --every-m 5

MODEL=${CAIRN_LEARNED_MODEL:-models/cairn-learned.safetensors}
DESC=(--descriptors scan_context --variants none,trigger)
[ -f "$MODEL" ] && DESC=(--learned-model "$MODEL" --descriptors scan_context,fusion --variants none,trigger)
ev() { build/tools/cairn-eval "$@" "${DESC[@]}" "${COND[@]}" --out "$OUT" --dump-priors "$OUT/$2-priors.csv" | tee "$OUT/$2.md"; }
ev --benchmark sim-boreas --map "$OUT/sim-boreas$TAG-map.db" --database "$SIM/db" \
  --query "$SIM/q1" --query "$SIM/q2" --query-every-m "$EVERY"
ev --benchmark sim-sensors --map "$OUT/sim-boreas$TAG-map.db" --query "$SIM/q3" --query "$SIM/q4" \
  --query-every-m "$EVERY"
ev --benchmark sim-handheld --platform handheld --map "$OUT/sim-handheld$TAG-map.db" --database "$SIM/hh0" \
  --query "$SIM/hh1" --query "$SIM/hh2" --query-every-m 10

/usr/bin/python3 - "$OUT" <<'EOF'
import json, math, sys
out = sys.argv[1]
def f(x):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"
print("\n| setting | variant | condition | R@1 25 m | R@1 4 m | reliable | reliable wrong (>1 m or 5 deg) | NEES within |")
print("|---|---|---|---|---|---|---|---|")
for setting in ("sim-boreas", "sim-sensors", "sim-handheld"):
    for v in json.load(open(f"{out}/{setting}.json")):
        for cond, m in v["results"]["25m"].items():
            m4 = v["results"].get("4m", {}).get(cond, {})
            print(f"| {setting} | {v['descriptor']}/{v['rerank']} | {cond} | {f(m['recall_at_1'])} | "
                  f"{f(m4.get('recall_at_1'))} | {f(m['reliable_ratio'])} | {f(m['reliable_wrong_ratio'])} | "
                  f"{f(m['nees_within_bound'])} |")
EOF
echo "eval-platforms.sh: done in $(( $(date +%s) - start )) s"
