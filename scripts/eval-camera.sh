#!/usr/bin/env bash
# Camera queries on sim-boreas: scripts/eval-camera.sh OUTDIR [--validation [cairn-eval args]]
#  map      the 2021-08-05 Boreas drive simulated with an HDL-64E, day light,
#           front and rear 1280x960 keyframes every third scan (6 m)
#  queries  the 2021-09-02 drive in a changed world: an OS1-64 at dusk and an
#           HDL-64E under overcast sky, one front camera (image every 2nd scan)
# Keyframes are retrieved by the learned image descriptor (CAIRN_IMAGE_MODEL,
# default models/cairn-image.safetensors; none: the bag of words alone).
# Rows: image (camera only), <descriptor>/trigger (LiDAR), <descriptor>/trigger+camera
# (the LiDAR answer checked by the camera); then bench_camera's latency per
# 1280x960 JPEG. Rendering takes about 30 minutes on 2 cores (once: OUTDIR/sim
# is reused), the evaluation about 10.
# --validation: the camera path's three validation towns instead, where its
# settings are chosen (never on the benchmark): generated 4 km towns with bent
# streets (world seeds 78, 82 and 89, which no benchmark or training uses)
# mapped and revisited the same way (HDL-64E day map with rear keyframes; OS1-64
# dusk and HDL-64E overcast revisits in a changed world). Town 78 drives level;
# towns 82 and 89 roll and pitch by a degree or two as the Boreas drives do.
# About 55 minutes of rendering, 10 of evaluation; extra arguments go to
# cairn-eval (e.g. --camera-ratio 0.85).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: scripts/eval-camera.sh OUTDIR [--validation [cairn-eval args]]}
shift
BOREAS=../shared/data/boreas_2session_poses
S1=$BOREAS/boreas-2021-08-05-13-34/applanix/lidar_poses.csv
S2=$BOREAS/boreas-2021-09-02-11-42/applanix/lidar_poses.csv
VOCAB=${CAIRN_VOCABULARY:-models/cairn-vocab.safetensors}
MODEL=${CAIRN_LEARNED_MODEL:-models/cairn-learned.safetensors}
# The learned image descriptor (CAIRN_IMAGE_MODEL=none: the bag of words
# alone). A map holds its keyframe descriptors, so each weights file gets its
# own map, named by a prefix of its sha256.
IMAGE=${CAIRN_IMAGE_MODEL:-models/cairn-image.safetensors}
IMG=()
TAG=bow
if [ "$IMAGE" != none ]; then
  IMG=(--image-model "$IMAGE")
  TAG=$(sha256sum "$IMAGE" | cut -c1-8)
fi
start=$(date +%s)
scripts/build.sh --target cairn-sim cairn-eval bench_camera
mkdir -p "$OUT/sim"
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@" --threads 2; }
if [ "${1:-}" = "--validation" ]; then
  shift
  # town:seed:attitude. val drives level; val82 rolls and pitches as the
  # Boreas drives do; val89 as val82, its block templates of the benchmark
  # world's styles in its shares (four residential, one of apartments, one
  # commercial).
  for spec in val:78:0 val82:82:1.5 val89:89:1.5; do
    IFS=: read -r town seed attitude <<< "$spec"
    V=(--generate-route 4000 --bend-deg 20 --seed "$seed" --attitude-deg "$attitude")
    gen "$OUT/sim/$town-map" "${V[@]}" --session-index 0 --lighting day --preset hdl64 --every-m 2 --camera --camera-every 3 --camera-rear
    gen "$OUT/sim/$town-q1" "${V[@]}" --session-index 1 --lighting dusk --preset os1-64 --every-m 10 --start-m 5 --camera --camera-every 2
    gen "$OUT/sim/$town-q2" "${V[@]}" --session-index 2 --lighting overcast --preset hdl64 --every-m 10 --start-m 3 --camera --camera-every 2
    build/tools/cairn-eval --benchmark $town-camera --database "$OUT/sim/$town-map" --query "$OUT/sim/$town-q1" \
      --query "$OUT/sim/$town-q2" --map "$OUT/$town-camera-map-$TAG.db" --query-every-m 40 --camera --vocabulary "$VOCAB" "${IMG[@]}" \
      --descriptors scan_context --variants trigger --out "$OUT" --dump-priors "$OUT/$town-camera-priors.csv" \
      --dump-candidates "$OUT/$town-camera-candidates.csv" "$@" | tee "$OUT/$town-camera.md"
  done
  echo "eval-camera.sh --validation: done in $(( $(date +%s) - start )) s"
  exit 0
fi
[ $# -eq 0 ] || { echo "eval-camera.sh: unexpected arguments '$*' (cairn-eval arguments go after --validation)" >&2; exit 2; }
gen "$OUT/sim/dbr" --route "$S1" --session-index 0 --preset hdl64 --every-m 2 --camera --camera-every 3 --camera-rear
gen "$OUT/sim/q1" --route "$S2" --origin-from "$S1" --session-index 1 --preset os1-64 --every-m 10 --camera --camera-every 2
gen "$OUT/sim/q2" --route "$S2" --origin-from "$S1" --session-index 2 --preset hdl64 --every-m 10 --camera --camera-every 2
DESC=(--descriptors scan_context --variants trigger)
[ -f "$MODEL" ] && DESC=(--learned-model "$MODEL" --descriptors scan_context,fusion --variants trigger)
build/tools/cairn-eval --benchmark sim-camera --database "$OUT/sim/dbr" --query "$OUT/sim/q1" --query "$OUT/sim/q2" \
  --map "$OUT/sim-camera-map-$TAG.db" --query-every-m 40 --camera --vocabulary "$VOCAB" "${IMG[@]}" "${DESC[@]}" \
  --out "$OUT" --dump-priors "$OUT/sim-camera-priors.csv" | tee "$OUT/sim-camera.md"
build/bench/bench_camera --map "$OUT/sim-camera-map-$TAG.db" --queries "$OUT/sim/q1" --vocabulary "$VOCAB" "${IMG[@]}" \
  | tee "$OUT/bench-camera.md"
echo "eval-camera.sh: done in $(( $(date +%s) - start )) s"
