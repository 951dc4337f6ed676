#!/usr/bin/python3
"""Training-free probe of the scan-vs-submap gap behind the visible shell.

  /usr/bin/python3 training/probe_shell.py [--work /tmp/cairn-train] [--bins 2,2 ...]

Reads the datasets train.py wrote in --work, describes every cloud by an
L2-normalised histogram of its 1 m cells over (r, z) (2 m x 1 m bins), and
prints Recall@1 at 25 m and the mean cell count of held-out session 2 (every 4th scan, and every 4th
submap) against the submaps of sessions 0-1: with all cells, and with only the
visible shell (data.py visible_cells) for each bin size given.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cairn_learned.data import Cells, read_dataset, visible_cells  # noqa: E402


def histogram(centres):
    r = np.clip((np.hypot(centres[:, 0], centres[:, 1]) / 2.0).astype(int), 0, 19)
    z = np.clip((centres[:, 2] + 3.0).astype(int), 0, 11)
    h = np.bincount(r * 12 + z, minlength=240).astype(float)
    return h / max(1.0, np.linalg.norm(h))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--work", default="/tmp/cairn-train")
    p.add_argument("--bins", nargs="*", default=["2"], help="visible-shell bin sizes [deg]")
    a = p.parse_args()
    path = lambda i, kind: os.path.join(a.work, f"s{i}_{kind}.bin")  # noqa: E731
    if not os.path.exists(path(2, "scans")):
        sys.exit(f"probe_shell.py: {path(2, 'scans')} is missing; run training/train.py --work {a.work} first")
    db = [Cells(s.xyz, 1.0) for i in (0, 1) for s in read_dataset(path(i, "submaps"), i)]
    dpos = np.array([s.position for i in (0, 1) for s in read_dataset(path(i, "submaps"), i)])
    queries = {"scans": read_dataset(path(2, "scans"), 2)[::4], "submaps": read_dataset(path(2, "submaps"), 2)[::4]}
    queries = {k: ([Cells(s.xyz, 1.0) for s in v], np.array([s.position for s in v])) for k, v in queries.items()}
    for bin_deg in [0.0] + [float(b) for b in a.bins]:
        pick = (lambda c: c.centres) if bin_deg == 0 else (lambda c: c.centres[visible_cells(c, bin_deg)])  # noqa: E731
        d = np.array([histogram(pick(c)) for c in db])
        for kind, (cells, qpos) in queries.items():
            q = np.array([histogram(pick(c)) for c in cells])
            top = ((q[:, None] - d[None]) ** 2).sum(-1).argmin(1)
            ok = np.linalg.norm(qpos[:, :2] - dpos[top, :2], axis=1) <= 25
            label = "all cells" if bin_deg == 0 else f"visible shell, {bin_deg:g} deg bins"
            size = np.mean([len(pick(c)) for c in cells])
            print(f"{label:28s} held-out {kind:8s} Recall@1 (25 m) {ok.mean():.3f} ({len(ok)} queries, "
                  f"{size:.0f} cells each)", flush=True)


if __name__ == "__main__":
    main()
