#!/usr/bin/env bash
# Trains the camera path's visual vocabulary, models/cairn-vocab.safetensors:
#   scripts/train-vocab.sh [WORKDIR]
# The images come from a simulated town that no benchmark uses (generated
# streets, world seed 77), driven three times under day, dusk and overcast
# light; 4096 ORB words by k-majority, IDF over those 746 images. About 6
# minutes on 2 cores (simulation 4, training 2). Deterministic: the same
# commit writes the same file (see models/manifest-cairn-vocab.json).
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-build/vocab-train}
scripts/build.sh --target cairn-sim cairn-vocab
mkdir -p "$WORK"
gen() { local out=$1; shift; [ -f "$out/poses.txt" ] || build/tools/cairn-sim generate --out "$out" "$@" --threads 2; }
T=(--generate-route 2500 --seed 77 --preset hdl64 --every-m 10 --camera)
gen "$WORK/train0" "${T[@]}" --session-index 0 --lighting day
gen "$WORK/train1" "${T[@]}" --session-index 1 --lighting dusk --start-m 5
gen "$WORK/train2" "${T[@]}" --session-index 2 --lighting overcast --start-m 3
build/tools/cairn-vocab --images "$WORK/train0" "$WORK/train1" "$WORK/train2" --words 4096 \
  --out models/cairn-vocab.safetensors --manifest models/manifest-cairn-vocab.json
