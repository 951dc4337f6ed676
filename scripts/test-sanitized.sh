#!/usr/bin/env bash
# The whole test suite under AddressSanitizer and UndefinedBehaviorSanitizer:
# configures build-asan/ (CAIRN_SANITIZE=ON, clang where installed, so the
# RPC handler fuzz target builds too) and runs scripts/test.sh on it. Every
# binary a test starts (cairn-server, the CLI, the tools) is instrumented; a
# sanitizer report aborts that process, which fails its test. Takes the same
# environment as test.sh (CAIRN_REQUIRE_DATA, ...); run it under
# scripts/with-postgres.sh for the PostgreSQL cases. --configure: only
# configure build-asan/ (scripts/fuzz.sh builds fuzz_handlers there).
set -euo pipefail
cd "$(dirname "$0")/.."
export CAIRN_BUILD_DIR=${CAIRN_BUILD_DIR:-build-asan}
if [ ! -f "$CAIRN_BUILD_DIR/build.ninja" ]; then
  scripts/setup.sh
  CXX=$(command -v clang++-14 || command -v clang++ || command -v g++)
  CXX=$CXX cmake -S . -B "$CAIRN_BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCAIRN_SANITIZE=ON
fi
[ "${1:-}" = --configure ] && exit 0
# Leaks are checked (LeakSanitizer) except in the libraries Cairn does not
# build (tests/sanitizer/lsan.supp); UBSan prints a stack and stops.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:detect_stack_use_after_return=0:strict_string_checks=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitizer/lsan.supp:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export CAIRN_CTEST_TIMEOUT=${CAIRN_CTEST_TIMEOUT:-2400}  # tests without their own limit
exec scripts/test.sh
