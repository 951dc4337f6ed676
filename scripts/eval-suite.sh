#!/usr/bin/env bash
# Place recognition across worlds, drives, sensors and changes:
#   scripts/eval-suite.sh OUTDIR [--validation] [--quick]
# (also: scripts/eval.sh OUTDIR --suite [--validation] [--quick]).
# The benchmark suite: six combinations on the two recorded Boreas drives,
# each in its own procedural world (seeds 11-16: neither sim-boreas's 7 nor a
# training or validation seed), either drive as the database, every sensor
# as database or revisit (vlp16 and os2-128 never appear in training), and
# the changes between sessions varied (default, heavy, weather).
# The validation suite (--validation): eight generated towns (seeds 601-608)
# with bent streets, never benchmarked: six of 1.5 km mixing sensors, two of
# 4 km revisited with the training sensors (HDL-64E, OS1-64), where Scan
# Context meets more look-alike places and verification has work to do.
# Everything tuned for robustness is chosen there, never on the benchmark
# suite. h1 and h2 are hand-held walks (seeds 41 and 43), where the
# small-space platforms' trigger is chosen.
# Each combination is one cairn-eval run writing OUTDIR/<combination>.json;
# tools/suite_report.py prints each one's table, then every row's mean and
# worst, into OUTDIR/suite.md and OUTDIR/suite.json, and draws
# OUTDIR/suite.png. Simulated sessions and maps are reused between runs.
# CAIRN_SUITE_DIST=M limits every drive to M metres (0: whole drives);
# CAIRN_SUITE_ONLY=name1,name2 runs those combinations only. Kept sessions
# take about 7 GB per Boreas combination (45 GB for the benchmark suite);
# CAIRN_SUITE_PRUNE=1 removes each combination's sessions and map once its
# report is written (a rerun simulates them again).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: scripts/eval-suite.sh OUTDIR [--validation] [--quick]}
shift
SUITE=benchmark QUICK=
for arg in "$@"; do
  case "$arg" in
    --validation) SUITE=validation ;;
    --quick) QUICK=--quick ;;
    *) echo "eval-suite.sh: unknown argument $arg" >&2; exit 2 ;;
  esac
done
BOREAS=../shared/data/boreas_2session_poses
S1=$BOREAS/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$BOREAS/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
DIST=${CAIRN_SUITE_DIST:-0}; EVERY=40; WALK=1500
COND=(--conditions "${CAIRN_EVAL_CONDITIONS:-clean,yaw180,down80}")
if [ "$QUICK" = --quick ]; then DIST=400; EVERY=40; WALK=400; COND=(--quick); fi
SIM=$OUT/sim-d$DIST
start=$(date +%s)
scripts/build.sh --target cairn-sim cairn-eval
mkdir -p "$SIM"

# name|seed|db drive|db sensor|revisit 1 sensor|revisit 2 sensor|change options for the revisits
BENCHMARK=(
  "b1-os164-map|11|S2|os1-64|hdl64|vlp16|"
  "b2-hdl64-map|12|S1|hdl64|vlp16|os2-128|"
  "b3-os2128-map|13|S1|os2-128|os1-64|vlp16|--cars-moved 0.8 --foliage 0.5 --clutter 0.6"
  "b4-vlp16-map|14|S2|vlp16|hdl64|os2-128|"
  "b5-os164-rain|15|S1|os1-64|os2-128|hdl64|--weather 0.004"
  "b6-hdl64-heavy|16|S2|hdl64|os1-64|vlp16|--cars-moved 0.8 --cars-added 0.3 --foliage 0.5"
)
# Validation towns: generated routes with bent streets; the revisits drive
# another lane and the route backwards.
VALIDATION=(
  "v1-hdl64-map|601|town|hdl64|vlp16|os2-128|"
  "v2-os164-map|602|town|os1-64|hdl64|vlp16|--cars-moved 0.8 --foliage 0.5"
  "v3-vlp16-map|603|town|vlp16|os1-64|os2-128|"
  "v4-hdl64-same|604|town|hdl64|hdl64|os1-64|"
  "v5-os2128-map|605|town|os2-128|vlp16|hdl64|--weather 0.004"
  "v6-os164-same|606|town|os1-64|os1-64|os2-128|--cars-moved 0.8 --cars-added 0.3"
  "v7-hdl64-long|607|town:4000|hdl64|os1-64|hdl64|"
  "v8-os164-long|608|town:4000|os1-64|os1-64|hdl64|--cars-moved 0.8 --foliage 0.5"
  "h1-handheld|41|walk|xt32|xt32|xt32|"
  "h2-handheld|43|walk|xt32|xt32|xt32|"
)
if [ "$SUITE" = validation ]; then COMBOS=("${VALIDATION[@]}"); else COMBOS=("${BENCHMARK[@]}"); fi

MODEL=${CAIRN_LEARNED_MODEL:-models/cairn-learned.safetensors}
DESC=(--descriptors scan_context --variants none,trigger)
[ -f "$MODEL" ] && DESC=(--learned-model "$MODEL" --descriptors scan_context,retriever,fusion --variants none,trigger)
# A map holds the descriptors of the weights it was built with: one map per weights file.
MAPNAME=map.db
[ -f "$MODEL" ] && MAPNAME=map-$(sha256sum "$MODEL" | cut -c1-12).db
# CAIRN_SUITE_VARIANTS=none,always,trigger with CAIRN_SUITE_DUMP=1 keeps every
# candidate in OUTDIR/<combination>-candidates.csv (training/trigger_probe.py).
[ -n "${CAIRN_SUITE_VARIANTS:-}" ] && DESC=("${DESC[@]:0:${#DESC[@]}-2}" --variants "$CAIRN_SUITE_VARIANTS")
# Extra cairn-eval options for every combination (e.g. a trigger setting under study).
read -r -a EXTRA <<< "${CAIRN_SUITE_EVAL_ARGS:-}"

# gen OUT ARGS...: simulate a session unless OUT already holds it.
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" --threads 2 "$@"; }
names=()
i=0
for combo in "${COMBOS[@]}"; do
  i=$((i + 1))
  IFS='|' read -r name seed drive dbs r1 r2 changes <<< "$combo"
  if [ -n "${CAIRN_SUITE_ONLY:-}" ] && [[ ",$CAIRN_SUITE_ONLY," != *",$name,"* ]]; then continue; fi
  names+=("$name")
  echo "eval-suite.sh: [$i/${#COMBOS[@]}] $name (seed $seed, map $dbs on $drive, revisits $r1 and $r2) at $(( $(date +%s) - start )) s"
  read -r -a CH <<< "$changes"
  d=$SIM/$name
  PLAT=(--query-every-m "$EVERY")
  if [ "$drive" = walk ]; then
    # A hand-held unit walking alleys and courtyards (as sim-handheld, another world).
    PLAT=(--platform handheld --query-every-m 10)
    T=(--generate-route "$(( WALK * 4 / 5 ))" --platform handheld --seed "$seed")
    gen "$d/db" "${T[@]}" --session-index 0 --preset "$dbs" --every-m 1
    gen "$d/q1" "${T[@]}" --session-index 1 --preset "$r1" --every-m 5 --lateral-offset-m 0.6 "${CH[@]}"
    gen "$d/q2" "${T[@]}" --session-index 2 --preset "$r2" --every-m 5 --reverse "${CH[@]}"
  elif [[ "$drive" == town* ]]; then
    len=$WALK
    [[ "$drive" == town:* && "$QUICK" != --quick ]] && len=${drive#town:}
    T=(--generate-route "$len" --bend-deg 15 --seed "$seed")
    gen "$d/db" "${T[@]}" --session-index 0 --preset "$dbs" --every-m 2
    gen "$d/q1" "${T[@]}" --session-index 1 --preset "$r1" --every-m 10 --lateral-offset-m 1.2 "${CH[@]}"
    gen "$d/q2" "${T[@]}" --session-index 2 --preset "$r2" --every-m 10 --reverse --lateral-offset-m 0.6 "${CH[@]}"
  else
    if [ "$drive" = S1 ]; then DB=$S1 Q=$S2; else DB=$S2 Q=$S1; fi
    R=(--seed "$seed" --origin-from "$S1" --max-distance-m "$DIST")
    gen "$d/db" "${R[@]}" --route "$DB" --session-index 0 --preset "$dbs" --every-m 2
    gen "$d/q1" "${R[@]}" --route "$Q" --session-index 1 --preset "$r1" --every-m 10 "${CH[@]}"
    gen "$d/q2" "${R[@]}" --route "$Q" --session-index 2 --preset "$r2" --every-m 10 "${CH[@]}"
  fi
  build/tools/cairn-eval --benchmark "$name" --map "$d/$MAPNAME" --database "$d/db" --query "$d/q1" --query "$d/q2" \
    --out "$OUT" "${PLAT[@]}" "${DESC[@]}" "${COND[@]}" "${EXTRA[@]}" \
    ${CAIRN_SUITE_DUMP:+--dump-candidates "$OUT/$name-candidates.csv"} > "$OUT/$name.md"
  tail -n 12 "$OUT/$name.md"
  if [ "${CAIRN_SUITE_PRUNE:-0}" = 1 ]; then rm -rf "$d"; fi
done
/usr/bin/python3 tools/suite_report.py "$OUT" --suite "$SUITE" "${names[@]}" | tee "$OUT/suite.md"
echo "eval-suite.sh: done in $(( $(date +%s) - start )) s"
