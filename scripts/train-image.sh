#!/usr/bin/env bash
# Trains the camera path's learned image descriptor, models/cairn-image.safetensors:
#   scripts/train-image.sh [WORKDIR [train_image.py args, e.g. --validate MAP Q1 Q2]]
# Views from two simulated towns that no benchmark or validation uses, each
# driven under day, dusk and overcast light: the vocabulary's town (generated
# streets, world seed 77, the sessions of scripts/train-vocab.sh, reused when
# WORKDIR is its folder) and a town of bent streets (seed 79, a view every
# 5 m, the day drive with a rear camera and the dusk drive the other way, so
# that rear keyframes meet vehicles driving either way). The towns are level,
# so the camera's roll (+-3 deg) and zoom (up to 10%) are randomised. Chosen on
# the camera validation towns (scripts/eval-camera.sh VAL --validation: seed 78,
# level, and seed 82, rolling and pitching as the Boreas drives do). About
# 33 minutes on 2 cores (simulation 25, training 8). Writes the manifest and the
# golden descriptor of the C++ parity test (tests/test_image_descriptor.cpp).
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-build/vocab-train}
[ $# -gt 0 ] && shift
scripts/build.sh --target cairn-sim
mkdir -p "$WORK"
. scripts/camera-towns.sh
render_vocab_town "$WORK"
render_bent_town "$WORK"
/usr/bin/python3 training/train_image.py --sessions "$WORK"/train0 "$WORK"/train1 "$WORK"/train2 "$WORK"/t79a \
  "$WORK"/t79b "$WORK"/t79c --roll-deg 3 --zoom 0.1 --out models/cairn-image.safetensors \
  --manifest models/manifest-cairn-image.json \
  --golden ../shared/data/tum_fr2_5frames/rgb/1311878194.338155.png models/cairn-image-golden.json "$@"
