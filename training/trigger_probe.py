#!/usr/bin/python3
"""Recall@1 of trigger gates, from cairn-eval runs that verified every
candidate: the analysis behind the trigger's settings (TriggerConfig).

  build/tools/cairn-eval ... --variants always --dump-candidates C.csv
  /usr/bin/python3 training/trigger_probe.py C1.csv [C2.csv ...] [--keypoints 0,64] [--margins 0,0.01]
      [--separations 0,1.5,2]

Each CSV is one run (one validation combination). With --variants always
every top-k candidate carries its full-strength spectral score, so the
descriptor order (by descriptor distance) and the trigger's decision can be
replayed: places within 12 m, a place scores its best member's
score - 0.1 x descriptor distance, and a gate (query keypoints >= K,
another place ahead of the top-1's by more than the margin m, and that
place's best spectral score at least S times the median of the top-k:
the features single it out) decides whether the best place goes first. The cheap 64-correspondence pass of the
real trigger is not replayed, so cairn-eval has the last word.
Also sweeps the descriptor weight of the rerank score (--descriptor-weights).
Prints, per gate, the mean Recall@1 at 25 m over every run, descriptor
and condition, its gain over the descriptor order, and the cells
(run x descriptor x condition) where the gate lowers Recall@1.
"""
import argparse
import csv
from collections import defaultdict

PLACE_RADIUS_M = 12.0
DESCRIPTOR_WEIGHT = 0.1


def load(path):
    """{(descriptor, condition): [query candidates in descriptor order]}"""
    per_query = defaultdict(list)
    for r in csv.DictReader(open(path)):
        variant = r["variant"]
        if not variant.endswith("always"):
            continue
        desc = variant.split("/")[0] if "/" in variant else "scan_context"
        per_query[(desc, r["condition"], int(r["query"]))].append(
            (float(r["descriptor_distance"]), float(r["verification"]), float(r["distance_m"]),
             float(r["x"]), float(r["y"]), int(r["query_keypoints"])))
    cells = defaultdict(list)
    for (desc, cond, _), cands in per_query.items():
        cands.sort(key=lambda c: c[0])
        cells[(desc, cond)].append(cands)
    return cells


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def top_distance(cands, min_kp, margin, separation=0.0, weight=DESCRIPTOR_WEIGHT):
    """Distance to the truth of the top-1 after the gated rerank."""
    if not cands:
        return float("inf")
    seeds, place = [], []
    for c in cands:
        p = next((s for s, (x, y) in enumerate(seeds)
                  if (c[3] - x) ** 2 + (c[4] - y) ** 2 <= PLACE_RADIUS_M ** 2), None)
        if p is None:
            p = len(seeds)
            seeds.append((c[3], c[4]))
        place.append(p)
    score, raw = [-1e30] * len(seeds), [0.0] * len(seeds)
    for c, p in zip(cands, place):
        if c[1] - weight * c[0] > score[p]:
            score[p], raw[p] = c[1] - weight * c[0], c[1]
    if cands[0][5] < min_kp or len(seeds) < 2:
        return cands[0][2]
    best = max(range(1, len(seeds)), key=lambda s: score[s])
    if score[best] <= score[0] + margin:
        return cands[0][2]
    if raw[best] < separation * median(c[1] for c in cands):
        return cands[0][2]
    return next(c[2] for c, p in zip(cands, place) if p == best)


def recall(queries, min_kp, margin, separation=0.0, weight=DESCRIPTOR_WEIGHT):
    return sum(top_distance(q, min_kp, margin, separation, weight) <= 25.0 for q in queries) / len(queries)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("candidates", nargs="+")
    p.add_argument("--keypoints", default="0,64,96,128")
    p.add_argument("--margins", default="0,0.005,0.01,0.02,0.05")
    p.add_argument("--separations", default="0,1.5,1.75,2,2.25,2.5,3")
    p.add_argument("--descriptor-weights", default="0.1", help="LocalizerConfig::descriptor_weight values")
    a = p.parse_args()
    runs = {path: load(path) for path in a.candidates}
    kps = [int(k) for k in a.keypoints.split(",")]
    margins = [float(m) for m in a.margins.split(",")]
    separations = [float(x) for x in a.separations.split(",")]
    weights = [float(x) for x in a.descriptor_weights.split(",")]
    # Distribution of what the gate looks at.
    for path, cells in runs.items():
        kp = sorted(q[0][5] for qs in cells.values() for q in qs if q)
        print(f"{path}: {sum(len(v) for v in cells.values())} queries x descriptors x conditions; "
              f"query keypoints p10 {kp[len(kp) // 10]} median {kp[len(kp) // 2]} p90 {kp[9 * len(kp) // 10]}")
    base = {(path, cell): recall(qs, 10 ** 9, 0) for path, cells in runs.items() for cell, qs in cells.items()}
    print(f"\ndescriptor order: mean Recall@1 {sum(base.values()) / len(base):.4f} over {len(base)} cells\n")
    print("| descriptor weight | min keypoints | margin | separation | mean R@1 | gain (points) | cells lowered | "
          "worst drop (points) |")
    print("|---|---|---|---|---|---|---|---|")
    results = []
    mean_base = sum(base.values()) / len(base)
    for w in weights:
        for k in kps:
            for m in margins:
                for sep in separations:
                    vals, lowered, worst = [], 0, 0.0
                    for (path, cell), b in base.items():
                        r = recall(runs[path][cell], k, m, sep, w)
                        vals.append(r)
                        if r < b - 1e-9:
                            lowered += 1
                            worst = max(worst, b - r)
                    mean = sum(vals) / len(vals)
                    results.append((lowered, -mean, w, k, m, sep, worst))
                    print(f"| {w:g} | {k} | {m:g} | {sep:g} | {mean:.4f} | {100 * (mean - mean_base):+.2f} | "
                          f"{lowered} | {100 * worst:.1f} |")
    lowered, neg_mean, w, k, m, sep, worst = min(results)
    print(f"\nfewest cells lowered, then highest mean: descriptor weight {w:g}, min keypoints {k}, margin {m:g}, "
          f"separation {sep:g} "
          f"(mean {-neg_mean:.4f}, {lowered} cells lowered, worst drop {100 * worst:.1f} points)")


if __name__ == "__main__":
    main()
