#!/usr/bin/env bash
# Keeps training/train.py working without training for real: a 150 m town,
# a few steps of each model, then the C++ parity test against what this very
# run exported (weights, golden tensors) and a check of the manifest.
#   tests/training_smoke.sh BUILD_DIR
set -euo pipefail
BUILD=${1:?usage: training_smoke.sh BUILD_DIR}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
/usr/bin/python3 "$ROOT/training/train.py" --build "$BUILD" --work "$WORK" --out "$WORK/models" --threads 1 \
  --route-m 240 --train-route-m 240 --limit-clouds 30 --cells-per-cloud 40 --ae-steps 3 --ae-batch 32 \
  --ret-steps 3 --ret-batch 2 --n-neg 4 --mine-every 2 --probe-every 2 --train-tokens 128 --max-tokens 256
for f in cairn-learned.safetensors cairn-learned-golden.safetensors manifest.json; do
  [ -s "$WORK/models/$f" ] || { echo "training_smoke: $f was not exported"; exit 1; }
done
/usr/bin/python3 - "$WORK/models/manifest.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
for k in ("architecture", "training", "data", "metrics", "duration_s"):
    assert k in m, f"manifest lacks {k}"
assert m["architecture"]["format"] == "cairn-learned-1"
assert 0.0 <= m["metrics"]["retriever_heldout_recall_at_1_25m"]["clean"] <= 1.0
assert m["architecture"]["whiten"] == 1, "the whitening was not fitted"
assert m["whitening"]["samples"] > 0 and 0.0 <= m["whitening"]["heldout_before"]["clean"] <= 1.0
assert 1 <= m["whitening"]["directions_for_90pct_variance"] <= 256 and 0.0 < m["whitening"]["variance_share_top5"] <= 1.0
print("manifest ok:", json.dumps(m["metrics"]))
PY
CAIRN_LEARNED_MODEL="$WORK/models/cairn-learned.safetensors" \
CAIRN_LEARNED_GOLDEN="$WORK/models/cairn-learned-golden.safetensors" \
  "$BUILD/tests/test_learned" --gtest_filter='*Parity*:*parity*'
