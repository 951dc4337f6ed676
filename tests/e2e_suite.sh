#!/usr/bin/env bash
# The benchmark suite end to end on short drives (scripts/eval-suite.sh
# --quick, two combinations: a 64-beam and a 16-beam map): each
# combination's report is written, and suite.json's mean and worst are the
# mean and minimum of the combinations' own Recall@1 (tools/suite_report.py).
set -euo pipefail
ROOT=$1  # the source tree
if [ ! -d "$ROOT/../shared/data/boreas_2session_poses" ]; then
  echo "shared data not found: $ROOT/../shared/data/boreas_2session_poses"
  if [ "${CAIRN_REQUIRE_DATA:-0}" = 1 ]; then echo "CAIRN_REQUIRE_DATA=1: failing"; exit 1; fi
  exit 77  # ctest: skipped
fi
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
CAIRN_SUITE_ONLY=b2-hdl64-map,b4-vlp16-map "$ROOT/scripts/eval-suite.sh" "$WORK" --quick > "$WORK/log" 2>&1 ||
  { tail -n 40 "$WORK/log"; exit 1; }
/usr/bin/python3 - "$WORK" <<'PY'
import json, math, os, sys
out = sys.argv[1]
s = json.load(open(os.path.join(out, "suite.json")))
fails = []
def check(name, ok):
    print(f"{name}: {'ok' if ok else 'FAIL'}")
    if not ok: fails.append(name)
check("two combinations", s["combinations"] == ["b2-hdl64-map", "b4-vlp16-map"])
check("figure written", os.path.getsize(os.path.join(out, "suite.png")) > 1000)
for row in ("scan_context / none", "scan_context / trigger", "fusion / trigger"):
    if row not in s["rows"]:
        continue  # fusion rows need the committed model
    for cond, cell in s["rows"][row].items():
        own = {}
        for n in s["combinations"]:
            rep = {f"{r['descriptor']} / {r['rerank']}": r for r in json.load(open(os.path.join(out, f"{n}.json")))}
            own[n] = rep[row]["results"]["25m"][cond]["recall_at_1"]
        check(f"{row} {cond} mean", math.isclose(cell["mean"], sum(own.values()) / len(own)))
        check(f"{row} {cond} worst", math.isclose(cell["worst"], min(own.values()))
              and own[cell["worst_combination"]] == cell["worst"])
        check(f"{row} {cond} recall in [0, 1] and above chance", all(0.3 <= v <= 1 for v in own.values()))
check("scan context rows present", "scan_context / none" in s["rows"] and "scan_context / trigger" in s["rows"])
check("lowered cells listed", isinstance(s["verification_lowered"], list))
sys.exit(1 if fails else 0)
PY
