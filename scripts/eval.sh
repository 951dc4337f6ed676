#!/usr/bin/env bash
# Reproduces the README's accuracy table:
#   scripts/eval.sh OUTDIR [--quick]
# sim-boreas: the database is the simulated 2021-08-05 drive (HDL-64E); the
# queries are two simulated revisits along the real 2021-09-02 drive with the
# world changed (OS1-64, and HDL-64E with other changes and weather). Writes
# OUTDIR/sim-boreas.json, the curve data OUTDIR/sim-boreas-curves.json and
# PNG figures drawn from it by tools/plot_eval.py; --quick runs a short section.
# (The real KITTI loop pair has no poses to build a database from; its
# figures are printed by the KittiLoopPair test in scripts/test.sh.)
# scripts/eval.sh OUTDIR --suite [--validation] [--quick] runs the suite of
# worlds and sensors instead (scripts/eval-suite.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: scripts/eval.sh OUTDIR [--quick | --suite [--validation] [--quick]]}
QUICK=${2:-}
if [ "$QUICK" = --suite ]; then exec scripts/eval-suite.sh "$OUT" "${@:3}"; fi
BOREAS=../shared/data/boreas_2session_poses
S1=$BOREAS/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$BOREAS/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
DIST=0; EVERY=40; EXTRA=(--conditions "${CAIRN_EVAL_CONDITIONS:-clean,yaw30,yaw180,down50,down80,outliers256}")
if [ "$QUICK" = "--quick" ]; then DIST=600; EVERY=20; EXTRA=(--quick); fi
# CAIRN_EVAL_CONDITIONS=clean,yaw180 scripts/eval.sh OUT runs fewer robustness conditions.
start=$(date +%s)
scripts/setup.sh
scripts/build.sh --target cairn-sim cairn-eval
mkdir -p "$OUT/sim"
# gen OUT ARGS...: simulate a session unless OUT already holds it (reruns reuse scans).
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@" --max-distance-m "$DIST"; }
gen "$OUT/sim/db" --route "$S1" --session-index 0 --preset hdl64 --every-m 2
gen "$OUT/sim/q1" --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 10
gen "$OUT/sim/q2" --route "$S2" --origin-from "$S1" --session-index 2 --preset hdl64 --every-m 10
# The learned path is compared when its weights are there (training/train.py):
# Scan Context, the Retriever on the stored compressed features, and their
# fusion, each without and with verification (trigger).
MODEL=${CAIRN_LEARNED_MODEL:-models/cairn-learned.safetensors}
if [ -f "$MODEL" ]; then
  EXTRA+=(--learned-model "$MODEL" --descriptors scan_context,retriever,fusion --variants none,trigger)
fi
build/tools/cairn-eval --benchmark sim-boreas --database "$OUT/sim/db" --query "$OUT/sim/q1" --query "$OUT/sim/q2" \
  --out "$OUT" --query-every-m "$EVERY" "${EXTRA[@]}" | tee "$OUT/sim-boreas.md"
# The paper's ablation: the same Retriever trained on raw cell statistics
# instead of the compressed features (its own map: its descriptors differ).
ABLATION=${CAIRN_ABLATION_MODEL:-models/cairn-retriever-cellstats.safetensors}
if [ -f "$ABLATION" ]; then
  ABL=(--conditions "${CAIRN_EVAL_CONDITIONS:-clean,yaw30,yaw180,down50,down80,outliers256}")
  [ "$QUICK" = "--quick" ] && ABL=(--quick)
  build/tools/cairn-eval --benchmark sim-boreas-cellstats --database "$OUT/sim/db" --query "$OUT/sim/q1" --query "$OUT/sim/q2" \
    --out "$OUT" --query-every-m "$EVERY" --learned-model "$ABLATION" --descriptors retriever --variants none "${ABL[@]}" \
    | tee "$OUT/sim-boreas-cellstats.md"
fi
# Figures (PR curves, Recall@N, route maps) of every benchmark run above.
/usr/bin/python3 tools/plot_eval.py "$OUT"
echo "eval.sh: done in $(( $(date +%s) - start )) s"
