#!/usr/bin/env bash
# Chooses the fusion weight (Scan Context distance + w x Retriever distance)
# on the validation town that training/train.py simulates and never trains
# on, so that the weight is not tuned on any benchmark's queries:
#   scripts/tune_fusion.sh WORK OUTDIR [weights...]
# WORK: train.py's --work folder (holds v0, v1, v2). Prints Recall@1 at 25 m
# per weight, clean, yaw180 and down80 (cairn-eval, queries every 10 m of v1
# and v2 against a map of v0), and clean max F1, then the best weight by
# the mean Recall@1 of the three conditions (ties: max F1). Clean alone
# cannot tell the weights apart once both descriptors are strong: a
# weight must hold up under turned and sparse queries too.
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:?usage: scripts/tune_fusion.sh WORK OUTDIR [weights...]}
OUT=${2:?usage: scripts/tune_fusion.sh WORK OUTDIR [weights...]}
shift 2
WEIGHTS=("$@")
[ ${#WEIGHTS[@]} -gt 0 ] || WEIGHTS=(0 0.25 0.5 1 2 4)  # the grid the README reports
MODEL=${CAIRN_LEARNED_MODEL:-models/cairn-learned.safetensors}
for s in v0 v1 v2; do
  [ -f "$WORK/$s/poses.txt" ] || { echo "tune_fusion.sh: $WORK/$s is missing; run training/train.py --work $WORK first" >&2; exit 1; }
done
[ -f "$MODEL" ] || { echo "tune_fusion.sh: $MODEL is missing; set CAIRN_LEARNED_MODEL or run training/train.py" >&2; exit 1; }
scripts/build.sh --target cairn-eval >/dev/null
mkdir -p "$OUT"
DESCRIPTORS=scan_context,fusion  # Scan Context does not depend on the weight: the first run only
for w in "${WEIGHTS[@]}"; do
  echo "tune_fusion.sh: fusion weight $w" >&2
  # The map (built once, then reused from --map) holds both descriptors.
  build/tools/cairn-eval --benchmark "validation-w$w" --database "$WORK/v0" --map "$OUT/validation-map.db" \
    --query "$WORK/v1" --query "$WORK/v2" --query-every-m 10 --conditions clean,yaw180,down80 --out "$OUT" \
    --learned-model "$MODEL" --descriptors "$DESCRIPTORS" --variants none --fusion-weight "$w" \
    > "$OUT/validation-w$w.md"
  DESCRIPTORS=fusion
done
/usr/bin/python3 - "$OUT" "${WEIGHTS[@]}" <<'PY'
import json, sys
out, weights = sys.argv[1], sys.argv[2:]
rows = []
for w in weights:
    for r in json.load(open(f"{out}/validation-w{w}.json")):
        m = r["results"]["25m"]
        if r["rerank"] == "none":
            r1 = [m[c]["recall_at_1"] for c in ("clean", "yaw180", "down80")]
            rows.append((r["descriptor"], w, r1, sum(r1) / 3, m["clean"]["max_f1"], r["queries"]))
sc = next(r for r in rows if r[0] == "scan_context")
print(f"validation town, {sc[5]} queries: Scan Context Recall@1 (25 m) {sc[2][0]:.3f} / {sc[2][1]:.3f} / {sc[2][2]:.3f}"
      f" (clean / yaw180 / down80), max F1 {sc[4]:.3f}")
print("| fusion weight | Recall@1 clean | yaw180 | down80 | mean | max F1 (clean) |")
print("|---|---|---|---|---|---|")
fusion = [r for r in rows if r[0] == "fusion"]
for _, w, r1, mean, f1, _ in fusion:
    print(f"| {w} | {r1[0]:.3f} | {r1[1]:.3f} | {r1[2]:.3f} | {mean:.3f} | {f1:.3f} |")
best = max(fusion, key=lambda r: (r[3], r[4]))
print(f"best fusion weight: {best[1]} (mean Recall@1 {best[3]:.3f}, max F1 {best[4]:.3f})")
PY
