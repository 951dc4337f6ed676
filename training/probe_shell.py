#!/usr/bin/python3
"""Training-free probe of the scan-vs-submap gap behind the visible shell.

  /usr/bin/python3 training/probe_shell.py [--work /tmp/cairn-train] [--bins 2 ...]
  /usr/bin/python3 training/probe_shell.py --database DB.bin [--database DB2.bin] --query Q.bin [--query Q2.bin]

Describes every cloud by an L2-normalised histogram of its 1 m cells over
(r, z) (2 m x 1 m bins) and prints Recall@1 at 25 m and the mean cell count
of every 4th query cloud against the database: with all cells, and with only
the visible shell (data.py visible_cells) for each bin size given. With
--polar, also a histogram over (r, sector, z) with 12 sectors of 30 degrees
and a rotation search over the 12 sector shifts (the query's best): the same
cells with their layout kept, which is what the Retriever's anchored latents
learn from (a ring histogram cannot tell apart two streets that differ only
in where things stand around the sensor).
Default: the datasets train.py wrote in --work, the validation town's
revisits (v1, v2: scans and submaps) against its base session v0. With
--database / --query: any `cairn-map dataset` files, for example the
sim-boreas sessions (cairn-map dataset --kitti OUT/sim/db --out db.bin;
--kitti OUT/sim/q1 --window 0 --out q1.bin).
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


SECTORS = 12


def polar_histograms(centres, shifts=SECTORS):
    """[shifts, 240 * SECTORS]: the (r, z, sector) histogram at the first `shifts` sector shifts
    (a database cloud needs only shift 0; a query every shift, for the rotation search)."""
    r = np.clip((np.hypot(centres[:, 0], centres[:, 1]) / 2.0).astype(int), 0, 19)
    z = np.clip((centres[:, 2] + 3.0).astype(int), 0, 11)
    sector = np.floor((np.arctan2(centres[:, 1], centres[:, 0]) + np.pi) / (2 * np.pi / SECTORS)).astype(int)
    out = np.zeros((shifts, 240 * SECTORS))
    for j in range(shifts):
        h = np.bincount((r * 12 + z) * SECTORS + (sector + j) % SECTORS, minlength=240 * SECTORS).astype(float)
        out[j] = h / max(1.0, np.linalg.norm(h))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--work", default="/tmp/cairn-train")
    p.add_argument("--bins", nargs="*", default=["2"], help="visible-shell bin sizes [deg]")
    p.add_argument("--database", action="append", default=[],
                   help="`cairn-map dataset` file of database submaps (repeatable; instead of --work)")
    p.add_argument("--query", action="append", default=[], help="`cairn-map dataset` file of queries (repeatable)")
    p.add_argument("--polar", action="store_true", help="also the (r, sector, z) histogram with a rotation search")
    a = p.parse_args()
    if a.database:
        if not a.query:
            sys.exit("probe_shell.py: --database needs at least one --query file")
        db_clouds = [c for d in a.database for c in read_dataset(d, 0)]
        queries = {os.path.basename(q): read_dataset(q, 1)[::4] for q in a.query}
    else:
        path = lambda name, kind: os.path.join(a.work, f"{name}_{kind}.bin")  # noqa: E731
        if not os.path.exists(path("v2", "scans")):
            sys.exit(f"probe_shell.py: {path('v2', 'scans')} is missing; run training/train.py --work {a.work} first")
        db_clouds = read_dataset(path("v0", "submaps"), 0)
        queries = {f"{n} {kind}": read_dataset(path(n, kind), 1)[::4] for n in ("v1", "v2") for kind in ("scans", "submaps")}
    db = [Cells(s.xyz, 1.0) for s in db_clouds]
    dpos = np.array([s.position for s in db_clouds])
    del db_clouds
    queries = {k: ([Cells(s.xyz, 1.0) for s in v], np.array([s.position for s in v])) for k, v in queries.items()}
    for bin_deg in [0.0] + [float(b) for b in a.bins]:
        pick = (lambda c: c.centres) if bin_deg == 0 else (lambda c: c.centres[visible_cells(c, bin_deg)])  # noqa: E731
        d = np.array([histogram(pick(c)) for c in db])
        for kind, (cells, qpos) in queries.items():
            q = np.array([histogram(pick(c)) for c in cells])
            top = ((q[:, None] - d[None]) ** 2).sum(-1).argmin(1)
            ok = np.linalg.norm(qpos[:, :2] - dpos[top, :2], axis=1) <= 25
            has = (np.linalg.norm(qpos[:, None, :2] - dpos[None, :, :2], axis=2) <= 25).any(1)
            ok = ok[has]  # queries with a true match in the database
            label = "all cells" if bin_deg == 0 else f"visible shell, {bin_deg:g} deg bins"
            size = np.mean([len(pick(c)) for c in cells])
            print(f"{label:28s} {kind:14s} Recall@1 (25 m) {ok.mean():.3f} ({len(ok)} queries, "
                  f"{size:.0f} cells each)", flush=True)
        if not a.polar:
            continue
        dp = np.array([polar_histograms(pick(c), 1)[0] for c in db])
        for kind, (cells, qpos) in queries.items():
            qp = [polar_histograms(pick(c)) for c in cells]
            dist = np.min([np.linalg.norm(np.array([h[j] for h in qp])[:, None] - dp[None], axis=2)
                           for j in range(SECTORS)], axis=0)
            true = np.linalg.norm(qpos[:, None, :2] - dpos[None, :, :2], axis=2) <= 25
            has = true.any(1)
            ok = true[np.arange(len(dist)), dist.argmin(1)][has]
            label = "polar, all cells" if bin_deg == 0 else f"polar, shell {bin_deg:g} deg"
            print(f"{label:28s} {kind:14s} Recall@1 (25 m) {ok.mean():.3f} ({len(ok)} queries, "
                  f"rotation search over {SECTORS} shifts)", flush=True)


if __name__ == "__main__":
    main()
