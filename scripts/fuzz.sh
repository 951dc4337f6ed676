#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang, -fsanitize=fuzzer,
# address,undefined) into build-fuzz/, the RPC handler target fuzz_handlers
# into the sanitizer build build-asan/ (scripts/test-sanitized.sh; it needs
# the whole server), and runs each for SECONDS (default 60)
# from the committed seed corpus (tests/fuzz/corpus/TARGET; new inputs go to
# build-fuzz/corpus/TARGET). Prints executions per second per target; a
# crash stops the run with the reproducer's path and exit status 1.
#   scripts/fuzz.sh [SECONDS] [TARGET...]
#   scripts/fuzz.sh --seeds        rewrite the committed seed corpus
# Exit status 77 (skipped) where clang with libFuzzer is missing, unless
# CAIRN_REQUIRE_FUZZ=1.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
B=${CAIRN_FUZZ_BUILD_DIR:-build-fuzz}
SEEDS=0
if [ "${1:-}" = --seeds ]; then SEEDS=1; shift; fi
SECONDS_EACH=${1:-60}
[ $# -gt 0 ] && shift
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(fuzz_draco fuzz_packed fuzz_latent fuzz_safetensors fuzz_cloud_files fuzz_requests fuzz_images fuzz_handlers)
SAN_B=${CAIRN_SANITIZE_BUILD_DIR:-build-asan}
bin() { if [ "$1" = fuzz_handlers ]; then echo "$SAN_B/tests/$1"; else echo "$B/$1"; fi; }
DECODERS=() HANDLERS=0
for t in "${TARGETS[@]}"; do if [ "$t" = fuzz_handlers ]; then HANDLERS=1; else DECODERS+=("$t"); fi; done

CLANG=$(command -v clang++-14 || command -v clang++ || true)
if [ -z "$CLANG" ] || [ ! -e "$(dirname "$(readlink -f "$CLANG")")/../lib/clang" ]; then
  if [ "${CAIRN_REQUIRE_FUZZ:-0}" = 1 ]; then echo "fuzz: FAILED: clang++ with libFuzzer is not installed" >&2; exit 1; fi
  echo "fuzz: SKIPPED: clang++ with libFuzzer is not installed (apt-get install clang)" >&2
  exit 77
fi
if [ ! -f "$B/build.ninja" ]; then
  CXX=$CLANG cmake -S tests/fuzz -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_COMPILER_LAUNCHER="$(command -v ccache || true)" > "$B.configure.log" 2>&1 ||
    { cat "$B.configure.log" >&2; exit 1; }
  rm -f "$B.configure.log"
fi
echo "fuzz: building ${DECODERS[*]} make_seeds in $B"
cmake --build "$B" -j "${CAIRN_JOBS:-$(nproc)}" --target "${DECODERS[@]}" make_seeds | grep -E "error|FAILED" -A5 || true
if [ "$HANDLERS" = 1 ] && [ "$SEEDS" = 0 ]; then
  CAIRN_BUILD_DIR=$SAN_B scripts/test-sanitized.sh --configure
  echo "fuzz: building fuzz_handlers in $SAN_B"
  cmake --build "$SAN_B" -j "${CAIRN_JOBS:-$(nproc)}" --target fuzz_handlers | grep -E "error|FAILED" -A5 || true
fi
for t in "${DECODERS[@]}" make_seeds $([ "$HANDLERS" = 1 ] && [ "$SEEDS" = 0 ] && echo fuzz_handlers); do
  [ -x "$(bin "$t")" ] || { echo "fuzz: $(bin "$t") did not build" >&2; exit 1; }
done
if [ "$SEEDS" = 1 ]; then
  rm -rf tests/fuzz/corpus
  ASAN_OPTIONS=detect_leaks=0 "$B/make_seeds" tests/fuzz/corpus
  exit 0
fi

fail=0
printf "%-18s %10s %12s %8s %s\n" target seconds "execs/s" corpus result
for t in "${TARGETS[@]}"; do
  work="$B/corpus/$t"
  mkdir -p "$work" "$B/crashes/$t"
  log="$B/$t.log"
  set +e
  ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
    "$(bin "$t")" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -print_final_stats=1 -artifact_prefix="$B/crashes/$t/" "$work" "tests/fuzz/corpus/$t" > "$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  units=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  size=$(ls "$work" | wc -l)
  if [ $rc -eq 0 ]; then
    result="ok (${units:-0} runs)"
  else
    result="CRASH (exit $rc): $(ls -t "$B/crashes/$t" | head -1 | sed "s|^|$B/crashes/$t/|"), log $log"
    fail=1
  fi
  printf "%-18s %10s %12s %8s %s\n" "$t" "$SECONDS_EACH" "${execs:-?}" "$size" "$result"
done
exit $fail
