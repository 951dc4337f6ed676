#!/usr/bin/env bash
# tools/plot_eval.py on the committed curve data in tests/data/: every
# expected figure is written, printed, and is a PNG; a folder without curve
# data and a file of the wrong kind fail with a message.
#   tests/plot_eval_smoke.sh [SOURCE_DIR]
# Exit 77 (skipped) when matplotlib is missing (scripts/setup.sh installs it).
set -euo pipefail
SRC=${1:-$(cd "$(dirname "$0")/.." && pwd)}
PY=/usr/bin/python3
if ! "$PY" -c 'import matplotlib' 2>/dev/null; then
  echo "plot_eval_smoke: matplotlib missing (apt-get install python3-matplotlib); skipped"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() { echo "plot_eval_smoke: FAIL: $*" >&2; fails=$((fails + 1)); }

# is_png FILE: non-empty and starts with the 8-byte PNG signature.
is_png() { [ -s "$1" ] && [ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ]; }

# check_pngs LISTING FILE...: each FILE exists, is a PNG and is in LISTING (the script's stdout).
check_pngs() {
  local listing=$1; shift
  for f in "$@"; do
    is_png "$f" || fail "$f missing or not a PNG"
    grep -qxF "$f" "$listing" || fail "$f not printed by plot_eval.py"
  done
}

# Eval curves: the script finds *-curves.json in the folder it is given.
mkdir -p "$tmp/eval"
cp "$SRC/tests/data/sample-curves.json" "$tmp/eval/"
if "$PY" "$SRC/tools/plot_eval.py" "$tmp/eval" --out "$tmp/png" >"$tmp/eval.out"; then
  expected=()
  for v in scan_context-none retriever-trigger; do
    for kind in pr recall-at-n route; do expected+=("$tmp/png/sample-$v-$kind.png"); done
  done
  expected+=("$tmp/png/sample-pr.png" "$tmp/png/sample-recall-at-n.png")  # two variants compared
  check_pngs "$tmp/eval.out" "${expected[@]}"
  n=$(find "$tmp/png" -name '*.png' 2>/dev/null | wc -l || true)
  [ "$n" -eq "${#expected[@]}" ] || fail "expected ${#expected[@]} PNGs, found $n"
else
  fail "plot_eval.py on $tmp/eval exited non-zero"
fi

# The 4 m threshold of the same file: an entry with an empty PR curve still plots.
if "$PY" "$SRC/tools/plot_eval.py" "$tmp/eval/sample-curves.json" --threshold 4m --condition yaw180 \
    --out "$tmp/png4" >"$tmp/eval4.out"; then
  check_pngs "$tmp/eval4.out" "$tmp/png4/sample-pr.png" "$tmp/png4/sample-retriever-trigger-route.png"
else
  fail "plot_eval.py --threshold 4m exited non-zero"
fi

# bench_compression --curves output.
if "$PY" "$SRC/tools/plot_eval.py" --compression "$SRC/tests/data/compression-curves-sample.json" \
    --out "$tmp/cpng" >"$tmp/comp.out"; then
  check_pngs "$tmp/comp.out" "$tmp/cpng/compression-curves-sample.png"
else
  fail "plot_eval.py --compression exited non-zero"
fi

# Errors: non-zero exit and a message naming the problem.
mkdir -p "$tmp/none"
if "$PY" "$SRC/tools/plot_eval.py" "$tmp/none" 2>"$tmp/none.err"; then
  fail "plot_eval.py on a folder without curve data exited 0"
elif ! grep -q "no curve data" "$tmp/none.err"; then
  fail "no 'no curve data' message: $(cat "$tmp/none.err")"
fi
if "$PY" "$SRC/tools/plot_eval.py" --compression "$SRC/tests/data/sample-curves.json" --out "$tmp/x" 2>"$tmp/kind.err"; then
  fail "plot_eval.py --compression on eval curves exited 0"
elif ! grep -q "cairn-compression-curves" "$tmp/kind.err"; then
  fail "no format message: $(cat "$tmp/kind.err")"
fi

if [ "$fails" -ne 0 ]; then
  echo "plot_eval_smoke: $fails check(s) failed" >&2
  exit 1
fi
echo "plot_eval_smoke: ok"
