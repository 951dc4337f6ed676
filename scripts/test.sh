#!/usr/bin/env bash
# Installs what is missing, builds everything and runs every test (ctest).
# Each GoogleTest case is its own ctest entry; a test that did not run (no
# ../shared/data, a missing optional tool) is counted as skipped, never as
# passed. CAIRN_REQUIRE_DATA=1 (as .ci/run sets) turns missing data into a
# failure. Ends with one line: passed / skipped / failed.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
if [ "${CAIRN_REQUIRE_DATA:-0}" = 1 ] && [ ! -d ../shared/data ]; then
  echo "test.sh: CAIRN_REQUIRE_DATA=1 but ../shared/data is missing" >&2
  exit 1
fi
scripts/setup.sh
scripts/build.sh
echo "test.sh: build done in $(( $(date +%s) - start )) s"
BUILD=${CAIRN_BUILD_DIR:-build}
# The log stays in the build folder (a test's clean-up of /tmp cannot take it).
log="$BUILD/ctest-run.log"
set +e
(cd "$BUILD" && ctest --output-on-failure -j "${CAIRN_JOBS:-$(nproc)}" --timeout "${CAIRN_CTEST_TIMEOUT:-600}") 2>&1 | tee "$log"
rc=${PIPESTATUS[0]}
set -e
# ctest prints one "Test #N: name ... Passed|***Skipped|***Failed..." line per test.
lines=$(grep -aE '^ *[0-9]+/[0-9]+ Test +#[0-9]+:' "$log" || true)
total=$(printf '%s' "$lines" | grep -c . || true)
passed=$(printf '%s\n' "$lines" | grep -cE ' Passed +[0-9.]+ sec' || true)
skipped=$(printf '%s\n' "$lines" | grep -cE '\*\*\*Skipped|Not Run' || true)
failed=$(( total - passed - skipped ))
if [ "$total" -eq 0 ]; then
  echo "test.sh: FAILED: no test result in $log (ctest exit $rc)" >&2
  exit 1
fi
elapsed=$(( $(date +%s) - start ))
echo "test.sh: ${passed} passed, ${skipped} skipped, ${failed} failed (${total} tests, ${elapsed} s)"
# Under CAIRN_REQUIRE_DATA=1 a data test without its data fails in-process
# (tests/support/data.h), so what is still skipped here is an optional tool.
if [ "$failed" -ne 0 ] || [ "$rc" -ne 0 ]; then exit 1; fi
