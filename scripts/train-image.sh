#!/usr/bin/env bash
# Trains the camera path's learned image descriptor, models/cairn-image.safetensors:
#   scripts/train-image.sh [WORKDIR [train_image.py args, e.g. --validate MAP Q1 Q2]]
# Views from two simulated towns that no benchmark or validation uses, each
# driven under day, dusk and overcast light: the vocabulary's town (generated
# streets, world seed 77, the sessions of scripts/train-vocab.sh, reused when
# WORKDIR is its folder) and a town of bent streets (seed 79, a view every
# 5 m, the day drive with a rear camera and the dusk drive the other way, so
# that rear keyframes meet vehicles driving either way). Chosen on the camera
# validation town (scripts/eval-camera.sh VAL --validation, seed 78). About
# 30 minutes on 2 cores (simulation 25, training 5). Writes the manifest and the
# golden descriptor of the C++ parity test (tests/test_image_descriptor.cpp).
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-build/vocab-train}
[ $# -gt 0 ] && shift
scripts/build.sh --target cairn-sim
mkdir -p "$WORK"
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@" --threads 2; }
T=(--generate-route 2500 --seed 77 --preset hdl64 --every-m 10 --camera)
gen "$WORK/train0" "${T[@]}" --session-index 0 --lighting day
gen "$WORK/train1" "${T[@]}" --session-index 1 --lighting dusk --start-m 5
gen "$WORK/train2" "${T[@]}" --session-index 2 --lighting overcast --start-m 3
B=(--generate-route 2500 --seed 79 --bend-deg 15 --every-m 5 --camera)
gen "$WORK/t79a" "${B[@]}" --preset hdl64 --session-index 0 --lighting day --camera-rear
gen "$WORK/t79b" "${B[@]}" --preset os1-64 --session-index 1 --lighting dusk --start-m 2 --reverse
gen "$WORK/t79c" "${B[@]}" --preset hdl64 --session-index 2 --lighting overcast --start-m 3
/usr/bin/python3 training/train_image.py --sessions "$WORK"/train0 "$WORK"/train1 "$WORK"/train2 "$WORK"/t79a \
  "$WORK"/t79b "$WORK"/t79c --out models/cairn-image.safetensors --manifest models/manifest-cairn-image.json \
  --golden ../shared/data/tum_fr2_5frames/rgb/1311878194.338155.png models/cairn-image-golden.json "$@"
