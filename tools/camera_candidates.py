#!/usr/bin/python3
"""What the camera rerank had to choose from: reads cairn-eval --dump-candidates
CSVs (rows of the `image` variant, camera-only queries) and prints, per file:

  verified   PnP inliers (the `verification` column) of the candidates PnP
             verified (rank < --verified): right ones (within --right-m of the
             query) against wrong ones (beyond --wrong-m): median, share with
             none, share with at least --strong
  ranks      Recall@1 / @verified / @25 of the candidate list as answered
  lost       queries whose right place was among the verified but not first,
             by whether the winner and the best right candidate reached --strong

  tools/camera_candidates.py CANDIDATES.csv [...] [--verified 8] [--strong 15]
"""
import argparse
import collections
import csv
import statistics


def by_query(path):
    queries = collections.defaultdict(list)
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r["variant"] == "image":
                queries[r["query"]].append(r)
    for c in queries.values():
        c.sort(key=lambda r: int(r["rank"]))
    return queries


def share(values, test):
    return sum(1 for v in values if test(v)) / len(values) if values else float("nan")


def report(path, a):
    queries = by_query(path)
    if not queries:
        print(f"{path}: no rows of the image variant")
        return
    right, wrong = [], []
    for c in queries.values():
        for r in c[: a.verified]:
            d, v = float(r["distance_m"]), float(r["verification"])
            if d <= a.right_m:
                right.append(v)
            elif d > a.wrong_m:
                wrong.append(v)
    print(f"{path}: {len(queries)} queries")
    for name, vals in (("right", right), ("wrong", wrong)):
        med = statistics.median(vals) if vals else float("nan")
        print(f"  verified {name}: {len(vals)} candidates, median inliers {med:g}, "
              f"none {share(vals, lambda v: v == 0):.3f}, >= {a.strong} {share(vals, lambda v: v >= a.strong):.3f}")
    first = []
    lost = collections.Counter()
    for c in queries.values():
        ranks = [int(r["rank"]) for r in c if float(r["distance_m"]) <= 25]
        first.append(ranks[0] if ranks else None)
        top = c[: a.verified]
        hits = [float(r["verification"]) for r in top if float(r["distance_m"]) <= 25]
        if hits and float(c[0]["distance_m"]) > 25:
            w = float(c[0]["verification"])
            lost[(w >= a.strong, max(hits) >= a.strong)] += 1
    n = len(first)
    at = lambda k: sum(1 for f in first if f is not None and f < k) / n
    print(f"  ranks: R@1 {at(1):.3f}, R@{a.verified} {at(a.verified):.3f}, R@25 {at(25):.3f} (25 m)")
    print(f"  lost among the verified: {sum(lost.values())}; winner / right >= {a.strong} inliers:",
          ", ".join(f"{'yes' if w else 'no'}/{'yes' if r else 'no'} {k}" for (w, r), k in sorted(lost.items())))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("csv", nargs="+")
    p.add_argument("--verified", type=int, default=8, help="candidates PnP verified (cairn-eval --camera-verify)")
    p.add_argument("--strong", type=int, default=15, help="inliers that move a candidate ahead")
    p.add_argument("--right-m", type=float, default=10.0)
    p.add_argument("--wrong-m", type=float, default=50.0)
    a = p.parse_args()
    for path in a.csv:
        report(path, a)


if __name__ == "__main__":
    main()
