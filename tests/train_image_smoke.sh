#!/usr/bin/env bash
# Keeps training/train_image.py working without training for real: three
# 60 m drives of one small town under day, dusk and overcast light, two
# epochs, then the C++ parity test against what this very run exported
# (weights, golden descriptor) and a check of the manifest; then one epoch
# of another network shape (thumbnail, channels, pooling grid), which the C++
# side must read from the file alone; then an ensemble of two seeds.
#   tests/train_image_smoke.sh BUILD_DIR
set -euo pipefail
BUILD=${1:?usage: train_image_smoke.sh BUILD_DIR}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
TUM="$ROOT/../shared/data/tum_fr2_5frames/rgb/1311878194.338155.png"
if [ ! -f "$TUM" ]; then
  [ "${CAIRN_REQUIRE_DATA:-0}" = 1 ] && { echo "train_image_smoke: $TUM is missing"; exit 1; }
  echo "train_image_smoke: skipped, no $TUM"; exit 77
fi
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
T=(--generate-route 60 --seed 5 --preset vlp16 --every-m 10 --camera --camera-width 320 --camera-height 240 --threads 1)
"$BUILD/tools/cairn-sim" generate --out "$WORK/s0" "${T[@]}" --session-index 0 --lighting day --camera-rear >/dev/null
"$BUILD/tools/cairn-sim" generate --out "$WORK/s1" "${T[@]}" --session-index 1 --lighting dusk --start-m 3 >/dev/null
"$BUILD/tools/cairn-sim" generate --out "$WORK/s2" "${T[@]}" --session-index 2 --lighting overcast --start-m 2 >/dev/null
/usr/bin/python3 "$ROOT/training/train_image.py" --sessions "$WORK/s0" "$WORK/s1" "$WORK/s2" --epochs 2 --batch 4 \
  --out "$WORK/image.safetensors" --manifest "$WORK/manifest.json" --validate "$WORK/s0" "$WORK/s1" "$WORK/s2" \
  --golden "$TUM" "$WORK/golden.json"
/usr/bin/python3 - "$WORK/manifest.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
assert m["format"].startswith("cairn-image-1"), m["format"]
assert m["epochs"] == 2 and m["views"] > 0 and len(m["sessions"]) == 3
for q in m["validation_recall_at_1_5_10_25"]:
    assert all(0.0 <= r <= 1.0 for r in q) and q == sorted(q), q
print("manifest ok:", m["trained_on"])
PY
CAIRN_IMAGE_MODEL="$WORK/image.safetensors" CAIRN_IMAGE_GOLDEN="$WORK/golden.json" \
  "$BUILD/tests/test_image_descriptor" --gtest_filter='*MatchesPyTorch*'
/usr/bin/python3 "$ROOT/training/train_image.py" --sessions "$WORK/s0" "$WORK/s1" "$WORK/s2" --epochs 1 --batch 4 \
  --thumbnail 96x72 --channels 16,24,32 --pool 3x4 --out "$WORK/shape.safetensors" --manifest "$WORK/shape.json" \
  --golden "$TUM" "$WORK/shape-golden.json"
/usr/bin/python3 -c 'import json, sys; m = json.load(open(sys.argv[1])); assert (m["width"], m["height"], m["pool_rows"], m["pool_cols"], m["convs"], m["channels"]) == (96, 72, 3, 4, 3, [16, 24, 32]), m' "$WORK/shape.json"
CAIRN_IMAGE_MODEL="$WORK/shape.safetensors" CAIRN_IMAGE_GOLDEN="$WORK/shape-golden.json" \
  "$BUILD/tests/test_image_descriptor" --gtest_filter='*MatchesPyTorch*'
# An ensemble of two seeds: its first network is the one-network run's
# (seed 1, the same epochs) tensor for tensor, and the C++ side reads both.
/usr/bin/python3 "$ROOT/training/train_image.py" --sessions "$WORK/s0" "$WORK/s1" "$WORK/s2" --epochs 2 --batch 4 \
  --seeds 1,2 --out "$WORK/ensemble.safetensors" --manifest "$WORK/ensemble.json" --golden "$TUM" "$WORK/ensemble-golden.json"
/usr/bin/python3 - "$WORK/image.safetensors" "$WORK/ensemble.safetensors" "$WORK/ensemble.json" <<'PY'
import json, struct, sys
def tensors(path):
    b = open(path, "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    h = json.loads(b[8:8 + n])
    meta = h.pop("__metadata__")
    return meta, {k: b[8 + n + v["data_offsets"][0]:8 + n + v["data_offsets"][1]] for k, v in h.items()}
_, one = tensors(sys.argv[1])
meta, ens = tensors(sys.argv[2])
assert meta["networks"] == "2", meta
assert sorted(ens) == sorted([f"n{k}.{t}" for k in (0, 1) for t in one]), sorted(ens)
assert all(ens["n0." + t] == one[t] for t in one), "the ensemble's seed-1 network differs from the one-network run"
assert any(ens["n1." + t] != one[t] for t in one), "seed 2 trained the same network"
assert json.load(open(sys.argv[3]))["seeds"] == [1, 2]
print("ensemble ok: network 1 is the --seed 1 run's")
PY
CAIRN_IMAGE_MODEL="$WORK/ensemble.safetensors" CAIRN_IMAGE_GOLDEN="$WORK/ensemble-golden.json" \
  "$BUILD/tests/test_image_descriptor" --gtest_filter='*MatchesPyTorch*:*NotAModel*'
