#!/usr/bin/env bash
# Configures and builds Cairn into build/ (Ninja, ccache). Extra arguments
# are passed to `cmake --build`, e.g. `scripts/build.sh --target cairn-map`.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${CAIRN_BUILD_DIR:-build}
JOBS=${CAIRN_JOBS:-$(nproc)}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
fi
cmake --build "$BUILD_DIR" -j "$JOBS" "$@"
