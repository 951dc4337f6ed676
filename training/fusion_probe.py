#!/usr/bin/python3
"""Recall@1 of fusion rules, from one cairn-eval run that kept every
candidate: the analysis behind the README's fusion-weight table.

  build/tools/cairn-eval ... --descriptors fusion --variants none --top-k 300 --dump-candidates C.csv
  /usr/bin/python3 training/fusion_probe.py C.csv [--weights 0.25,0.5,1,2,4]

With --top-k above the shortlists (200 Scan Context + 50 Retriever) every
candidate of the union is in C.csv with both distances. The union does not
depend on the weight, so ranking it by Scan Context distance + w x
Retriever distance gives what cairn-eval gives at --fusion-weight w. Also
printed: each descriptor alone within the union, and two scale-free rules
(z-scored distances, reciprocal-rank fusion with k = 60).
"""
import argparse
import csv
from collections import defaultdict

import numpy as np

CONDITIONS = ["clean", "yaw30", "yaw180", "down50", "down80", "outliers256"]


def ranks(x):
    return np.argsort(np.argsort(x))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("candidates")
    p.add_argument("--weights", default="0.25,0.5,1,2,4")
    a = p.parse_args()
    per_query = defaultdict(list)
    for r in csv.DictReader(open(a.candidates)):
        per_query[(r["condition"], int(r["query"]))].append(
            (float(r["scan_context_distance"]), float(r["retriever_distance"]), float(r["distance_m"])))
    conditions = [c for c in CONDITIONS if any(k[0] == c for k in per_query)]
    rules = {f"SC + {w} x Retriever": (lambda s, r, w=float(w): s + w * r) for w in a.weights.split(",")}
    rules.update({
        "Scan Context alone": lambda s, r: s,
        "Retriever alone": lambda s, r: r,
        "z-scored sum": lambda s, r: (s - s.mean()) / s.std() + (r - r.mean()) / r.std(),
        "reciprocal rank (k 60)": lambda s, r: -(1 / (60 + ranks(s)) + 1 / (60 + ranks(r))),
    })
    print("| rule | " + " | ".join(conditions) + " |")
    print("|---|" + "---|" * len(conditions))
    for name, score in rules.items():
        cells = []
        for c in conditions:
            hits = [rows[np.argmin(score(rows[:, 0], rows[:, 1])), 2] <= 25.0
                    for rows in (np.array(v) for k, v in per_query.items() if k[0] == c)]
            cells.append(f"{np.mean(hits):.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
