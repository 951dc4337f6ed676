#!/usr/bin/env bash
# Installs what is missing, builds everything and runs every test (ctest).
# From a clean clone on a 2-core machine this takes well under 25 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
scripts/setup.sh
scripts/build.sh
echo "test.sh: build done in $(( $(date +%s) - start )) s"
cd "${CAIRN_BUILD_DIR:-build}"
ctest --output-on-failure -j "${CAIRN_JOBS:-$(nproc)}" --timeout 600
echo "test.sh: all tests passed in $(( $(date +%s) - start )) s"
