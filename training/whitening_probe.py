#!/usr/bin/python3
"""What whitening does to the Retriever's Recall@1, from descriptors cairn-eval
dumped (`cairn-eval ... --learned-model W --dump-descriptors PREFIX`, with the
unwhitened weights): the analysis behind the README's Whitening section.

  /usr/bin/python3 training/whitening_probe.py --benchmark PREFIX [--validation PREFIX] \
      [--fit PREFIX ...] [--shrink 0.03,0.1,0.3,1]

Recall@1 at 25 m of the clean queries is a brute-force search as Localize
does it: per submap the smallest distance over the query's yaw hypotheses,
to the submap's descriptor or its reference scan's. Printed:
  - the raw descriptors (it reproduces cairn-eval's retriever/none figure);
  - whitening fitted on the benchmark map's own descriptors (transductive:
    shows the effect, chooses nothing);
  - whitening fitted on the --fit dumps (towns the benchmark never sees),
    on their submaps and reference scans ("map"), and with their query scans
    at every yaw too ("map+scans", what train.py fits on), per shrinkage.
fit_whitening is train.py's own (cairn_learned/model.py).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cairn_learned.model import fit_whitening  # noqa: E402


def load(prefix, dim):
    sub = np.fromfile(prefix + "-submaps.f32", dtype=np.float32).reshape(-1, 3 + 2 * dim).astype(np.float64)
    q = np.fromfile(prefix + "-queries.f32", dtype=np.float32).reshape(-1, 6 + dim).astype(np.float64)
    return sub, q[q[:, 0] == 0]  # condition 0: clean


def dist(q, d):
    return np.sqrt(np.maximum(0.0, (q * q).sum(1)[:, None] + (d * d).sum(1)[None] - 2 * q @ d.T))


def recall(data, dim, t=lambda x: x):
    sub, q = data
    pos, ds, dc = sub[:, :2], t(sub[:, 3:3 + dim]), sub[:, 3 + dim:]
    has_scan = np.abs(dc).sum(1) > 0
    dc = t(dc)
    ok, sess = [], []
    for qi in np.unique(q[:, 1]):
        rows = q[q[:, 1] == qi]
        qd = t(rows[:, 6:])
        best = np.minimum(dist(qd, ds).min(0), np.where(has_scan, dist(qd, dc).min(0), np.inf))
        ok.append(np.linalg.norm(pos[np.argmin(best)] - rows[0, 3:5]) <= 25.0)
        sess.append(rows[0, 2])
    ok, sess = np.array(ok), np.array(sess)
    return f"{ok.mean():.3f} (" + " / ".join(f"{ok[sess == s].mean():.3f}" for s in np.unique(sess)) + ")"


def samples(data, dim, with_scans):
    sub, q = data
    parts = [sub[:, 3:3 + dim], sub[np.abs(sub[:, 3 + dim:]).sum(1) > 0, 3 + dim:]]
    if with_scans:
        parts.append(q[:, 6:])  # every yaw hypothesis of every query scan
    return np.vstack(parts)


def whitener(x, shrink):
    w, b, _ = fit_whitening(x, shrink)
    return lambda d: (lambda y: y / np.linalg.norm(y, axis=1, keepdims=True))(d @ w.T + b)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--benchmark", required=True, help="dump prefix of the benchmark's map and queries")
    p.add_argument("--validation", default="", help="dump prefix of the validation town (where choices are made)")
    p.add_argument("--fit", action="append", default=[], help="dump prefix to fit on (repeat)")
    p.add_argument("--shrink", default="0.03,0.1,0.3,1")
    p.add_argument("--dim", type=int, default=256)
    a = p.parse_args()
    shrinks = [float(s) for s in a.shrink.split(",")]
    bench = load(a.benchmark, a.dim)
    val = load(a.validation, a.dim) if a.validation else None
    show = lambda t=lambda x: x: f"benchmark {recall(bench, a.dim, t)}" + (  # noqa: E731
        f"  validation {recall(val, a.dim, t)}" if val else "")
    print("Recall@1 at 25 m, all (per query session)")
    print(f"raw descriptors: {show()}")
    for s in shrinks:
        print(f"fitted on the benchmark map itself, shrink {s}: benchmark {recall(bench, a.dim, whitener(samples(bench, a.dim, False), s))}")
    if a.fit:
        fits = [load(f, a.dim) for f in a.fit]
        for with_scans in (False, True):
            x = np.vstack([samples(f, a.dim, with_scans) for f in fits])
            for s in shrinks:
                print(f"fitted on {'+'.join(os.path.basename(f) for f in a.fit)} {'map+scans' if with_scans else 'map'} "
                      f"({len(x)} descriptors), shrink {s}: {show(whitener(x, s))}")


if __name__ == "__main__":
    main()
