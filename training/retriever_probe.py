#!/usr/bin/python3
"""Retriever-only Recall@1 on any database and query sets, in Python: the
analysis behind the README's diagnosis of the sim-boreas gap. It is not the
benchmark (cairn-eval is); it follows cairn-eval's Retriever/none closely
(rotation search, best yaw per submap) and is quick to vary.

  /usr/bin/python3 training/retriever_probe.py --model models/cairn-learned.safetensors \
      --database DB.bin --query Q1.bin --query Q2.bin [--db-extent N] [--db-yaw DEG] [--yaws N] [--level]

DB.bin / Q.bin are `cairn-map dataset` files: for sim-boreas, `cairn-map
dataset --kitti OUT/sim/db --out DB.bin` (submaps) and `cairn-map dataset
--kitti OUT/sim/q1 --out Q1.bin --window 0` (single scans) after
scripts/eval.sh OUT. Every --query-every-th scan is a query (4: one per 40 m,
as eval.sh). Encodings are cached next to --cache (per model and --level).
  --db-extent N  keeps the first N submaps and the queries within 25 m of them
                 (does the size of the map matter?)
  --db-yaw DEG   describes the submaps turned by DEG (does the sensor's
                 mounting yaw matter? Boreas' LiDAR x axis is ~47 degrees off
                 the direction of travel; the training towns' is along it)
  --level        removes each cloud's roll and pitch (from its pose) first
  --travel-frame describes each submap turned so that its direction of travel
                 (the chord between its neighbours' positions) points along x,
                 as the server does (BuiltSubmap::travel_yaw_rad)
  --reference-scans FILE
                 the same submaps' reference scans (`cairn-map dataset --kitti
                 OUT/sim/db --window 0`), described too: a query's distance to a
                 submap is the smaller of the two, as the server does with
                 retriever_scan descriptors
"""
import argparse
import hashlib
import os
import pickle
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import train as T  # noqa: E402
from cairn_learned.data import encode_cells, read_dataset  # noqa: E402
from cairn_learned.export import load_exported  # noqa: E402


def load(path):
    try:
        enc, _, ret, meta = load_exported(path)
    except ValueError as e:
        sys.exit(f"retriever_probe: {e}")
    return enc, ret, meta


def leveled(s):
    """The cloud with its pose's roll and pitch removed (yaw kept)."""
    r = s.pose[:3, :3].astype(np.float64)
    y = np.arctan2(r[1, 0], r[0, 0])
    c, si = np.cos(y), np.sin(y)
    lev = np.array([[c, si, 0], [-si, c, 0], [0, 0, 1]]) @ r
    return (s.xyz.astype(np.float64) @ lev.T).astype(np.float32)


def travel_yaws(poses):
    """Direction of travel in each submap's frame [rad]: the chord between its neighbours, 0 under 1 m."""
    out = []
    for i in range(len(poses)):
        a, b = poses[max(i - 1, 0)], poses[min(i + 1, len(poses) - 1)]
        d = poses[i][:3, :3].T @ (b[:3, 3] - a[:3, 3])
        out.append(float(np.arctan2(d[1], d[0])) if np.hypot(d[0], d[1]) >= 1.0 else 0.0)
    return np.array(out)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True)
    p.add_argument("--database", required=True)
    p.add_argument("--query", action="append", required=True)
    p.add_argument("--query-every", type=int, default=4)
    p.add_argument("--cache", default="/tmp/cairn-retriever-probe")
    p.add_argument("--db-extent", type=int, default=0)
    p.add_argument("--db-yaw", type=float, default=0.0)
    p.add_argument("--yaws", type=int, default=0, help="query yaws (0: the weights' yaw_hypotheses)")
    p.add_argument("--level", action="store_true")
    p.add_argument("--travel-frame", action="store_true")
    p.add_argument("--reference-scans", default="")
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    enc, ret, meta = load(a.model)
    yaws = a.yaws or int(meta.get("yaw_hypotheses", 1))
    vb = float(meta.get("visible_bin_deg", 0))
    key = hashlib.sha1(open(a.model, "rb").read()).hexdigest()[:12] + ("-level" if a.level else "")
    os.makedirs(a.cache, exist_ok=True)

    def encoded(path, session, every):
        f = os.path.join(a.cache, f"{os.path.basename(path)}-{every}-{key}-v2.pkl")  # v2: with travel yaws
        if os.path.exists(f):
            return pickle.load(open(f, "rb"))
        clouds = read_dataset(path, session)[::every]
        with torch.no_grad():
            out = (np.array([s.position for s in clouds]),
                   [T.encoded(lambda c: encode_cells(enc, c), leveled(s) if a.level else s.xyz, 1.0, vb) for s in clouds],
                   travel_yaws([s.pose for s in clouds]))
        pickle.dump(out, open(f, "wb"), protocol=4)
        return out

    dpos, db, dtravel = encoded(a.database, 0, 1)
    if a.db_extent:
        dpos, db, dtravel = dpos[:a.db_extent], db[:a.db_extent], dtravel[:a.db_extent]
    turn = np.radians(a.db_yaw) - (dtravel if a.travel_frame else 0.0)
    with torch.no_grad():
        ddesc = T.describe(ret, db, int(meta["max_tokens"]), yaws=list(np.broadcast_to(turn, (len(db),))))
        rdesc = None
        if a.reference_scans:
            rpos, rdb, _ = encoded(a.reference_scans, 0, 1)
            rpos, rdb = rpos[:len(db)], rdb[:len(db)]
            if len(rdb) != len(db) or not np.allclose(rpos[:, :2], dpos[:, :2], atol=1e-3):
                sys.exit("retriever_probe: --reference-scans must hold one scan per submap, at the submaps' origins")
            rdesc = T.describe(ret, rdb, int(meta["max_tokens"]), yaws=list(np.broadcast_to(turn, (len(db),))))
        print(f"{len(db)} submaps, {yaws} query yaws, submaps turned by {a.db_yaw:g} deg"
              f"{' from their travel frame' if a.travel_frame else ''}{', leveled' if a.level else ''}"
              f"{', and their reference scans' if rdesc is not None else ''}"
              f"; travel yaw median {np.degrees(np.median(dtravel)):.1f} deg")
        for qf in a.query:
            qpos, qs, _ = encoded(qf, 1, a.query_every)
            near = np.linalg.norm(qpos[:, None, :2] - dpos[None, :, :2], axis=2) <= 25
            keep = np.flatnonzero(near.any(1))
            d = T.query_distances(ret, [qs[i] for i in keep], ddesc, int(meta["max_tokens"]), yaws).numpy()
            if rdesc is not None:
                d = np.minimum(d, T.query_distances(ret, [qs[i] for i in keep], rdesc, int(meta["max_tokens"]), yaws).numpy())
            order = np.argsort(d, axis=1)
            hit = near[keep][np.arange(len(keep))[:, None], order[:, :5]]
            err = np.linalg.norm(qpos[keep, :2] - dpos[order[:, 0], :2], axis=1)
            print(f"{os.path.basename(qf)}: {len(keep)} queries, Recall@1 (25 m) {hit[:, 0].mean():.3f}, "
                  f"Recall@5 {hit.any(1).mean():.3f}; top-1 error median {np.median(err):.1f} m, "
                  f"wrong within 100 m {int(((err > 25) & (err < 100)).sum())}, beyond {int((err >= 100).sum())}")


if __name__ == "__main__":
    main()
