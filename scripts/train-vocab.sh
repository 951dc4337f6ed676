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
. scripts/camera-towns.sh
render_vocab_town "$WORK"
build/tools/cairn-vocab --images "$WORK/train0" "$WORK/train1" "$WORK/train2" --words 4096 \
  --out models/cairn-vocab.safetensors --manifest models/manifest-cairn-vocab.json
