#!/usr/bin/python3
"""Trains Cairn's learned path from scratch and exports it to models/.

  /usr/bin/python3 training/train.py [--out models] [--work /tmp/cairn-train]

1. simulates three sessions in each of four generated towns (cairn-sim,
   worlds no evaluation uses; revisits in other lanes, one backwards) and
   writes their submaps and single scans as the server sees them
   (cairn-map dataset); towns a, b and c train, town v validates;
2. trains the compression autoencoder on keypoint cells of sessions 0-1 of
   the training towns (Chamfer loss, 8-bit feature noise);
3. freezes the encoder, encodes every cloud, and trains the Retriever
   descriptor with the lazy quadruplet loss on scan -> submap tuples across
   sessions, with yaw / thinning / fewer-beam / narrower-field /
   outlier augmentation and periodic hard-negative mining;
4. fits a PCA whitening of the descriptor on the training sessions'
   submaps and scans (no labels; --whiten-shrink) and installs it after
   the descriptor;
5. exports weights (safetensors), a golden parity file and manifest.json
   with the hyperparameters, data, seeds and the metrics reached on the
   validation town.
Deterministic for a given seed and thread count. Needs the C++ tools built
(scripts/build.sh --target cairn-sim cairn-map).

  --whiten-only MODEL  takes MODEL's trained networks instead of training
                       (steps 2-3), then fits and installs the whitening
                       (step 4) and exports: how the committed weights got
                       their whitening (README)
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cairn_learned.data import Cells, cell_batches, cell_stats, encode_cells, read_dataset  # noqa: E402
from cairn_learned.export import (RADIUS_SCALE_M, Z_SCALE_M, TokenSource, batch_tokens_pairs, golden,  # noqa: E402
                                  load_exported, write_safetensors, yaw_hypothesis)
from cairn_learned.model import Decoder, Encoder, Retriever, dequantize, fit_whitening, quantize  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
T0 = time.time()


def log(msg):
    print(f"[{time.time() - T0:7.1f} s] {msg}", flush=True)


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.exit(f"train.py: `{' '.join(cmd)}` failed:\n{r.stdout[-2000:]}")


# (name, world, preset, start offset along the route [m], lateral offset [m], reverse).
# Revisits drive other lanes (+ left) and one drives the
# route backwards, as real revisits do: with every session on the same line,
# queries sat exactly where the database scans were, and the Retriever learnt
# a match that did not carry over to another drive (a training-free shell
# histogram drops from 0.77 to 0.63 Recall@1 at a 1 m offset; README).
# Within a world the index is the session index: 0 base world, >0 revisits with changes.
# Three training towns of 1 km with 12 block layouts each, not two of
# 1.5 km with 6: the same simulated distance, with 36 distinct layouts
# instead of 12. The previous weights reached 0.91 on the validation town
# and 0.505 on sim-boreas (mostly residential blocks); they had seen 12
# layouts, so they could learn those streets rather than what tells
# streets apart.
# The third session of towns a and c is driven with a 32-beam XT32: a fleet
# mixes sensors, and weights that saw only 64 beams lost 10-20 points on
# 16-beam revisits (docs/RESULTS.md, the suite). The VLP-16 and the OS2-128
# stay out of training, so the suite keeps sensors never trained on.
TRAIN_SESSIONS = [("a0", 0, "hdl64", 0.0, 0.0, False), ("a1", 0, "os1-64", 1.3, 1.2, False),
                  ("a2", 0, "xt32", 0.7, -0.9, False),
                  ("b0", 1, "os1-64", 0.0, 0.0, False), ("b1", 1, "hdl64", 0.6, -1.1, False),
                  ("b2", 1, "hdl64", 1.5, 0.7, True),
                  ("c0", 3, "hdl64", 0.0, 0.0, False), ("c1", 3, "os1-64", 0.9, -1.0, False),
                  ("c2", 3, "xt32", 1.1, 0.8, True)]
# A town never trained on, laid out like the sim-boreas benchmark (an
# HDL-64 database, OS1-64 and HDL-64 revisits): the held-out probe, and where
# the fusion weight is chosen (cairn-eval --database v0 --query v1 --query v2).
VALIDATION_SESSIONS = [("v0", 2, "hdl64", 0.0, 0.0, False), ("v1", 2, "os1-64", 1.1, 0.8, False),
                       ("v2", 2, "hdl64", 0.4, -0.6, False)]
WORLD_STRIDE_M = 100000.0  # every town starts at the origin; positions are moved apart so towns never match
TOWNS = 4  # world index 2 is the validation town, as before


def town_seed(a, world):
    return a.world_seed + 101 * world


def session_index(name):
    """The session index within its town, from the name: 0 base world, >0 revisits with changes."""
    return int(name[1:])


def make_data(a):
    """Simulates the sessions and writes submap and scan datasets; reuses files already there."""
    sim, cmap = os.path.join(a.build, "tools/cairn-sim"), os.path.join(a.build, "tools/cairn-map")
    for t in (sim, cmap):
        if not os.path.exists(t):
            sys.exit(f"train.py: {t} is missing; run scripts/build.sh --target cairn-sim cairn-map first")
    os.makedirs(a.work, exist_ok=True)
    files = {}
    train_names = {n for n, *_ in TRAIN_SESSIONS}
    for name, world, preset, start, lateral, reverse in TRAIN_SESSIONS + VALIDATION_SESSIONS:
        d = os.path.join(a.work, name)
        training = name in train_names
        route_m = a.train_route_m if training else a.route_m
        # The validation town keeps the simulator's 6 layouts, as sim-boreas.
        town_args = ["--block-templates", str(a.train_block_templates)] if training else []
        if not os.path.exists(os.path.join(d, "poses.txt")):
            log(f"simulating session {name} (town {world}, {preset}, {route_m:.0f} m, lane {lateral:+.1f} m"
                f"{', reversed' if reverse else ''})")
            run([sim, "generate", "--generate-route", str(route_m), "--seed", str(town_seed(a, world))] + town_args + [
                 "--session-index", str(session_index(name)), "--preset", preset, "--every-m", "2", "--start-m", str(start),
                 "--lateral-offset-m", str(lateral), "--threads", str(a.threads), "--out", d]
                + (["--reverse"] if reverse else []))
        sub, scan = os.path.join(a.work, f"{name}_submaps.bin"), os.path.join(a.work, f"{name}_scans.bin")
        if not os.path.exists(sub):
            run([cmap, "dataset", "--kitti", d, "--out", sub])
        if not os.path.exists(scan):
            run([cmap, "dataset", "--kitti", d, "--out", scan, "--window", "0"])
        files[name] = (sub, scan, world)
    anchor = os.path.join(a.work, "a0_anchor.bin")  # the compression anchor's protocol: 0.1 m voxels, 40 m across
    if not os.path.exists(anchor):
        run([cmap, "dataset", "--kitti", os.path.join(a.work, "a0"), "--out", anchor, "--voxel", "0.1",
             "--radius", "20", "--spacing", "20"])
    return files, anchor


def read_session(path, session_id, world, limit):
    clouds = read_dataset(path, session_id)
    clouds = clouds[:limit] if limit else clouds
    for c in clouds:
        c.pose[0, 3] += WORLD_STRIDE_M * world
    return clouds


# ---------------------------------------------------------------- autoencoder

def chamfer_cells(rec, pts, mask):
    """Mean symmetric Chamfer per cell (voxel units): 0.5 (mean gt->rec + mean rec->gt)."""
    d = torch.cdist(rec, pts)  # [B, M, P]
    gt_to_rec = (d.min(dim=1).values * mask).sum(1) / mask.sum(1).clamp(min=1)
    rec_to_gt = d.masked_fill(mask.unsqueeze(1) == 0, 1e9).min(dim=2).values.mean(1)
    return 0.5 * (gt_to_rec + rec_to_gt)


def cell_pool(clouds, voxel_m, max_points, rng, per_cloud):
    pts, masks = [], []
    for c in clouds:
        cells = Cells(c.xyz, voxel_m)
        p, m = cell_batches(cells, max_points, rng)
        keep = rng.choice(len(cells), min(per_cloud, len(cells)), replace=False)
        pts.append(p[keep])
        masks.append(m[keep])
    return torch.from_numpy(np.concatenate(pts)), torch.from_numpy(np.concatenate(masks))


def train_autoencoder(a, train_clouds, rng):
    enc, dec = Encoder(dc=a.dc), Decoder(dc=a.dc, fold=a.fold)
    pts, mask = cell_pool(train_clouds, a.voxel, 128, rng, a.cells_per_cloud)
    log(f"autoencoder: {len(pts)} training cells from {len(train_clouds)} clouds")
    opt = torch.optim.Adam(list(enc.parameters()) + list(dec.parameters()), lr=a.ae_lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, a.ae_lr, total_steps=max(a.ae_steps, 1))
    g = torch.Generator().manual_seed(a.seed)
    for step in range(a.ae_steps):
        idx = torch.randint(0, len(pts), (a.ae_batch,), generator=g)
        f = enc(pts[idx], mask[idx])
        f = f + (torch.rand(f.shape, generator=g) - 0.5) / 127.5  # one 8-bit step of noise
        loss = chamfer_cells(dec(f), pts[idx], mask[idx]).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 200 == 0 or step == a.ae_steps - 1:
            log(f"autoencoder step {step + 1}/{a.ae_steps}: Chamfer {loss.item() * a.voxel:.4f} m (per cell)")
    return enc.eval(), dec.eval()


@torch.no_grad()
def cloud_chamfer(enc, dec, xyz, voxel_m, rng):
    """Per-cell Chamfer (m, 8-bit codes) and p95 original->reconstruction distance of a cloud.

    Nearest neighbours are searched within each cell only, so both are upper
    bounds of the whole-cloud figures that cairn-eval measures in C++."""
    cells = Cells(xyz, voxel_m)
    pts, mask = cell_batches(cells, 256, rng)
    sample = rng.choice(len(cells), min(len(cells), 500), replace=False)  # a random subset of cells keeps this quick
    pts, mask = torch.from_numpy(pts[sample]), torch.from_numpy(mask[sample])
    f = dequantize(quantize(encode_cells(enc, cells)))[sample]
    rec = dec(f)
    d = torch.cdist(rec, pts)
    gt = d.min(dim=1).values[mask > 0] * voxel_m
    rg = d.masked_fill(mask.unsqueeze(1) == 0, 1e9).min(dim=2).values.reshape(-1) * voxel_m
    return 0.5 * (gt.mean().item() + rg.mean().item()), float(np.percentile(gt.numpy(), 95)), len(cells)


# ---------------------------------------------------------------- retriever

def yaw_of(pose):
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


def perturb(xyz, rng):
    """Robustness augmentation of a query: any yaw; then one of: random
    thinning to 15-80% of the points (as down80 and sparse units leave),
    every second or third band of elevation kept (a unit with fewer beams),
    or the elevation cut to +-15 degrees (a narrower vertical field); then,
    half the time, 256 outliers near structure.
    Returns the cloud and the yaw [rad] it was rotated by."""
    t = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(t), np.sin(t)
    rotated = xyz @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32).T
    elevation_deg = lambda p: np.degrees(np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1])))  # noqa: E731
    out, kind = rotated, rng.random()
    if kind < 0.35:
        out = rotated[rng.random(len(rotated)) < rng.uniform(0.15, 0.8)]
    elif kind < 0.6:
        band = np.floor((elevation_deg(rotated) + rng.uniform(0, 2)) / rng.uniform(0.6, 1.6)).astype(np.int64)
        out = rotated[band % rng.integers(2, 4) == 0]
    elif kind < 0.75:
        out = rotated[np.abs(elevation_deg(rotated)) <= 15.0]
    if len(out) < 64:  # too little left to describe: keep the rotated cloud
        out = rotated
    if rng.random() < 0.5:
        base = out[rng.choice(len(out), 256)]
        out = np.concatenate([out, base + rng.normal(0, 0.05, base.shape).astype(np.float32)])
    return out, t


def encoded(features, xyz, voxel_m, visible_bin_deg):
    """A cloud as the Retriever sees it: the token parts of its cells' 8-bit codes."""
    cells = Cells(xyz, voxel_m)
    return TokenSource(cells, quantize(features(cells)).to(torch.uint8).numpy(), visible_bin_deg)


@torch.no_grad()
def describe(ret, items, max_tokens, chunk=32, yaws=None):
    out = []
    for i in range(0, len(items), chunk):
        x, m, xy = batch_tokens_pairs(ret, items[i:i + chunk], max_tokens, yaws=None if yaws is None else yaws[i:i + chunk])
        out.append(ret(x, m, xy))
    return torch.cat(out)


@torch.no_grad()
def yaw_descriptors(ret, queries, max_tokens, hypotheses):
    """[hypotheses, Q, out]: each query described at each yaw of the rotation search."""
    return torch.stack([describe(ret, queries, max_tokens, yaws=[yaw_hypothesis(j, hypotheses)] * len(queries))
                        for j in range(hypotheses)])


def rotation_search(qdesc, ddesc):
    """[Q, D] distances: per database entry the smallest over the yaw hypotheses of qdesc [H, Q, out] (as Localize)."""
    return torch.stack([torch.cdist(q, ddesc) for q in qdesc]).amin(0)


@torch.no_grad()
def query_distances(ret, queries, ddesc, max_tokens, hypotheses):
    return rotation_search(yaw_descriptors(ret, queries, max_tokens, hypotheses), ddesc)


def lazy_quadruplet(q, pos, neg, other, m1, m2):
    """Uy et al.: best positive vs every negative (m1), and vs the distance of a far "other" sample to each negative (m2)."""
    dp = (q.unsqueeze(1) - pos).norm(dim=-1).min(dim=1).values
    dn = (q.unsqueeze(1) - neg).norm(dim=-1)
    do = (other.unsqueeze(1) - neg).norm(dim=-1)
    return (torch.relu(m1 + dp.unsqueeze(1) - dn).max(1).values + torch.relu(m2 + dp.unsqueeze(1) - do).max(1).values).mean()


def recall_at_1(d, qpos, dpos, radius=25.0):
    top = d.argmin(1).numpy()
    true = np.linalg.norm(qpos[:, None, :2] - dpos[None, :, :2], axis=2) <= radius
    has = true.any(1)
    return float(true[np.arange(len(top)), top][has].mean()), int(has.sum())


def train_retriever(a, db, queries, rng, probe=None):
    """db: (Submap, TokenSource) of every session's submaps; queries: (Submap, clean, augmented TokenSource,
    the augmentation's yaw) of training sessions."""
    ret = Retriever(dc=a.dc, latents=a.latents, width=a.width, self_blocks=a.self_blocks, pos_freqs=a.pos_freqs,
                    az_freqs=a.az_freqs, anchor_rings=a.anchor_rings, anchor_sectors=a.anchor_sectors)
    db_pos = np.array([s.position for s, _ in db])
    db_sess = np.array([s.session for s, _ in db])
    q_pos = np.array([s.position for s, *_ in queries])
    q_sess = np.array([s.session for s, *_ in queries])
    db_yaw = np.array([yaw_of(s.pose) for s, _ in db])
    q_yaw = np.array([yaw_of(s.pose) for s, *_ in queries])
    dist = np.linalg.norm(q_pos[:, None, :2] - db_pos[None, :, :2], axis=2)
    positives = [np.flatnonzero((dist[i] <= a.pos_m) & (db_sess != q_sess[i])) for i in range(len(queries))]
    negatives = [np.flatnonzero(dist[i] > a.neg_m) for i in range(len(queries))]
    usable = [i for i in range(len(queries)) if len(positives[i]) >= 1 and len(negatives[i]) >= a.n_neg + 1]
    # The rotation search finds the query yaw that matches a submap's frame to
    # within half a hypothesis step; training shows the query at the yaw that
    # aligns it with its nearest positive, off by up to that much.
    half_step = np.pi / a.yaw_hypotheses
    nearest_pos = {i: positives[i][dist[i, positives[i]].argmin()] for i in usable}
    align = lambda i, aug: (q_yaw[i] - db_yaw[nearest_pos[i]] - (queries[i][3] if aug else 0.0))  # noqa: E731
    if len(usable) < a.ret_batch:
        sys.exit(f"train.py: only {len(usable)} queries have a positive within {a.pos_m} m and {a.n_neg + 1} "
                 f"negatives beyond {a.neg_m} m; simulate a longer route (--route-m)")
    log(f"retriever: {len(usable)} training queries, {len(db)} submaps; {sum(p.numel() for p in ret.parameters())} parameters")
    opt = torch.optim.AdamW(ret.parameters(), lr=a.ret_lr, weight_decay=0.01)
    # Linear warm-up, then cosine to 10%. Without the descriptor batch norm
    # (model.py head_bn) the descriptors collapsed to one point at 1e-3 (loss
    # stuck at m1 + m2 = 0.7) and learnt slowly at 1e-4; with it 5e-4 learns.
    warm = max(1, a.ret_steps // 20)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, (s + 1) / warm) * (
        0.1 + 0.45 * (1 + np.cos(np.pi * min(1.0, s / max(1, a.ret_steps))))))
    hard = None
    db_items = [e for _, e in db]
    for step in range(a.ret_steps):
        if a.mine_every and step % a.mine_every == 0 and step > 0:
            ret.eval()  # the probe and mining use running statistics, as deployed
            if probe is not None and a.probe_every and step % a.probe_every == 0:
                log(f"retriever step {step}: {probe(ret)}")
            log(f"retriever: mining hard negatives with the current model")
            ddesc = describe(ret, db_items, a.train_tokens)
            qdesc = describe(ret, [queries[i][2] for i in usable], a.train_tokens, yaws=[align(i, True) for i in usable])
            ret.train()
            hard = {i: negatives[i][torch.cdist(qdesc[j:j + 1], ddesc[negatives[i]]).argsort(dim=1)[0].numpy()[:a.n_neg]]
                    for j, i in enumerate(usable)}
        qi = rng.choice(usable, a.ret_batch, replace=False)
        items, yaws = [], []
        for i in qi:
            pos = rng.choice(positives[i], a.n_pos, replace=len(positives[i]) < a.n_pos)
            negs = negatives[i]
            if hard is not None:  # half of the negatives are among the hardest at the last mining
                neg = np.concatenate([rng.choice(hard[i], a.n_neg // 2, replace=False),
                                      rng.choice(negs, a.n_neg - a.n_neg // 2, replace=False)])
            else:
                neg = rng.choice(negs, a.n_neg, replace=False)
            # "other": far from the query and from every chosen negative
            far = negs[np.linalg.norm(db_pos[negs][:, None, :2] - db_pos[neg][None, :, :2], axis=2).min(1) > a.neg_m]
            other = rng.choice(far if len(far) else negs)
            aug = rng.random() < 0.5
            q = queries[i][2] if aug else queries[i][1]
            items += [q] + [db_items[j] for j in pos] + [db_items[j] for j in neg] + [db_items[other]]
            yaws += [align(i, aug) + rng.uniform(-half_step, half_step)] + [0.0] * (a.n_pos + a.n_neg + 1)
        x, m, xy = batch_tokens_pairs(ret, items, a.train_tokens, rng, yaws)
        d = ret(x, m, xy)
        k = 1 + a.n_pos + a.n_neg + 1
        d = d.view(a.ret_batch, k, -1)
        loss = lazy_quadruplet(d[:, 0], d[:, 1:1 + a.n_pos], d[:, 1 + a.n_pos:1 + a.n_pos + a.n_neg], d[:, -1],
                               a.margin1, a.margin2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 20 == 0 or step == a.ret_steps - 1:
            log(f"retriever step {step + 1}/{a.ret_steps}: loss {loss.item():.3f}")
    return ret.eval()


@torch.no_grad()
def whitening_samples(a, ret, submaps, scans):
    """The descriptors the whitening is fitted on: every training submap as
    the database stores it, and the training scans at each of the
    --query-yaws yaws, as queries are searched (the rotation search compares
    every hypothesis, so the directions that change with yaw are noise too)."""
    at_yaws = yaw_descriptors(ret, scans, a.max_tokens, a.query_yaws)
    return torch.cat([describe(ret, submaps, a.max_tokens), at_yaws.reshape(-1, at_yaws.shape[-1])]).double().numpy()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=os.path.join(ROOT, "models"))
    p.add_argument("--work", default="/tmp/cairn-train")
    p.add_argument("--build", default=os.path.join(ROOT, "build"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--world-seed", type=int, default=101)
    p.add_argument("--route-m", type=float, default=1500, help="length of the validation town's generated route")
    p.add_argument("--train-route-m", type=float, default=1000, help="length of each training town's generated route")
    p.add_argument("--train-block-templates", type=int, default=12,
                   help="distinct block layouts of each training town (the simulator's default is 6)")
    p.add_argument("--voxel", type=float, default=1.0, help="keypoint cell size [m]")
    p.add_argument("--dc", type=int, default=8)
    p.add_argument("--fold", type=int, default=8)
    p.add_argument("--cells-per-cloud", type=int, default=400)
    p.add_argument("--ae-steps", type=int, default=2500)
    p.add_argument("--ae-batch", type=int, default=256)
    p.add_argument("--ae-lr", type=float, default=3e-3)
    p.add_argument("--latents", type=int, default=16)
    p.add_argument("--width", type=int, default=64)
    p.add_argument("--self-blocks", type=int, default=2)
    p.add_argument("--max-tokens", type=int, default=1024)
    p.add_argument("--train-tokens", type=int, default=384)
    p.add_argument("--ret-steps", type=int, default=1800)
    p.add_argument("--ret-batch", type=int, default=8)
    p.add_argument("--ret-lr", type=float, default=5e-4)
    p.add_argument("--n-pos", type=int, default=2)
    p.add_argument("--n-neg", type=int, default=4)
    p.add_argument("--pos-m", type=float, default=10.0)
    p.add_argument("--neg-m", type=float, default=50.0)
    p.add_argument("--margin1", type=float, default=0.5)
    p.add_argument("--margin2", type=float, default=0.2)
    p.add_argument("--mine-every", type=int, default=250)
    p.add_argument("--probe-every", type=int, default=750,
                   help="log the validation town's clean Recall@1 every this many steps (a multiple of --mine-every; 0: never)")
    p.add_argument("--pos-freqs", type=int, default=4, help="Retriever tokens: sin/cos frequencies of r and z")
    p.add_argument("--az-freqs", type=int, default=0,
                   help="Retriever tokens: azimuth harmonics sin/cos(k a), k = 1..az_freqs (0: a yaw-invariant bag of rings)")
    p.add_argument("--anchor-sectors", type=int, default=8,
                   help="anchored latents: sectors of the polar grid (0: free latents, --latents of them)")
    p.add_argument("--anchor-rings", type=lambda v: tuple(float(x) for x in v.split(",")), default=(2.5, 7.5, 13.0, 20.0, 30.0),
                   help="anchored latents: ring radii [m], comma-separated")
    p.add_argument("--yaw-hypotheses", type=int, default=12,
                   help="training: queries are shown aligned to within half of 360 / this many degrees; the probes search this many yaws")
    p.add_argument("--query-yaws", type=int, default=24,
                   help="the exported rotation search: query yaws C++ tries (weights metadata yaw_hypotheses); the final "
                        "validation figures use it. More than --yaw-hypotheses leaves a query at most half a step from the "
                        "yaws it was trained at")
    p.add_argument("--visible-bin-deg", type=float, default=2.0,
                   help="Retriever tokens: the cells seen first from the origin per bin of this many degrees (0: all cells)")
    p.add_argument("--retriever-input", choices=("codes", "cell_stats"), default="codes",
                   help="codes: the trained encoder's features; cell_stats: the ablation on raw cell statistics")
    p.add_argument("--whiten-shrink", type=float, default=0.03,
                   help="whitening shrinkage: eigenvalues + this x their mean (0: no whitening). Chosen on the validation town")
    p.add_argument("--whiten-scan-every", type=int, default=8,
                   help="the whitening sees every this-many-th training scan (at every query yaw) and every training submap")
    p.add_argument("--whiten-only", default="", metavar="MODEL",
                   help="take MODEL's trained autoencoder and Retriever instead of training them; fit the whitening and export")
    p.add_argument("--name", default="cairn-learned", help="output file stem in --out")
    p.add_argument("--limit-clouds", type=int, default=0, help="use at most this many clouds per file (tests)")
    a = p.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    files, anchor_file = make_data(a)
    # Session ids are unique across towns (positives must come from another session).
    sid = {name: i for i, (name, *_rest) in enumerate(TRAIN_SESSIONS + VALIDATION_SESSIONS)}
    data = {n: (read_session(sub, sid[n], w, a.limit_clouds), read_session(scan, sid[n], w, a.limit_clouds))
            for n, (sub, scan, w) in files.items()}
    anchor = read_session(anchor_file, sid["a0"], 0, a.limit_clouds)
    train_names = [n for n, *_ in TRAIN_SESSIONS]
    log(f"data: {' '.join(f'{n}: {len(s)}/{len(q)}' for n, (s, q) in data.items())} submaps/scans, "
        f"{len(anchor)} anchor-protocol submaps")

    loaded = load_exported(a.whiten_only) if a.whiten_only else None
    if loaded and int(loaded[3].get("whiten", 0)):
        sys.exit(f"train.py: {a.whiten_only} is whitened already; give the weights before whitening")
    if loaded and (loaded[0] is None) != (a.retriever_input == "cell_stats"):
        sys.exit(f"train.py: {a.whiten_only} has encoder {loaded[3].get('encoder')}; --retriever-input must match")
    if a.retriever_input == "codes":
        # 1. autoencoder on each training town's sessions 0-1: submaps, scans and the 0.1 m anchor-protocol submaps
        ae_train = [c for n in train_names if session_index(n) < 2 for c in data[n][0][::2] + data[n][1][::4]] + anchor[::2]
        key = f"ae-{a.seed}-{a.voxel}-{a.dc}-{a.fold}-{a.ae_steps}-{a.ae_batch}-{a.ae_lr}-{a.cells_per_cloud}-{a.limit_clouds}.pt"
        ckpt = os.path.join(a.work, key)
        if loaded:
            enc, dec = loaded[0], loaded[1]
            log(f"autoencoder: taken from {a.whiten_only}")
        elif os.path.exists(ckpt):  # a rerun in the same work folder reuses the trained autoencoder
            enc, dec = Encoder(dc=a.dc), Decoder(dc=a.dc, fold=a.fold)
            state = torch.load(ckpt)
            enc.load_state_dict(state["encoder"])
            dec.load_state_dict(state["decoder"])
            enc.eval(), dec.eval()
            cell_pool(ae_train, a.voxel, 128, rng, a.cells_per_cloud)  # keeps the random stream as in a fresh run
            log(f"autoencoder: reused {ckpt}")
        else:
            enc, dec = train_autoencoder(a, ae_train, rng)
            torch.save({"encoder": enc.state_dict(), "decoder": dec.state_dict()}, ckpt)
        held = data["v0"][0][::max(1, len(data["v0"][0]) // 20)]  # the town never trained on
        ch = [cloud_chamfer(enc, dec, c.xyz, a.voxel, rng) for c in held]
        ch_anchor = [cloud_chamfer(enc, dec, c.xyz, a.voxel, rng) for c in anchor[1::2][:20]]
        ae_metrics = {"validation_town_submaps": {"chamfer_m": float(np.mean([c[0] for c in ch])),
                                                   "p95_m": float(np.mean([c[1] for c in ch])),
                                                   "points_per_cell": float(np.mean([len(c.xyz) for c in held]) / np.mean([c[2] for c in ch]))},
                      "anchor_protocol_0.1m_submaps": {"chamfer_m": float(np.mean([c[0] for c in ch_anchor])),
                                                       "p95_m": float(np.mean([c[1] for c in ch_anchor]))}}
        log(f"autoencoder metrics: {json.dumps(ae_metrics)}")
        features = lambda cells: encode_cells(enc, cells)  # noqa: E731
    else:
        # The ablation: no learned compression, each cell's raw point statistics.
        enc = dec = None
        ae_metrics = None
        features = lambda cells: cell_stats(cells, a.dc)  # noqa: E731

    # 2. encode everything once with the frozen encoder
    log("encoding clouds with the frozen encoder")
    enc_cloud = lambda xyz: encoded(features, xyz, a.voxel, a.visible_bin_deg)  # noqa: E731
    db = [(s, enc_cloud(s.xyz)) for n in train_names for s in data[n][0]]
    queries, whiten_scans = [], []
    for n in train_names:  # single scans (as vehicles query) and submaps, against the other sessions' database entries
        sess, scans = data[n]
        for k, s in enumerate(scans[::2] + sess[::4]):
            xyz_aug, yaw_aug = perturb(s.xyz, rng)
            clean = enc_cloud(s.xyz)
            queries.append((s, clean, enc_cloud(xyz_aug), yaw_aug))
            if k < len(scans[::2]) and k % max(1, a.whiten_scan_every // 2) == 0:
                whiten_scans.append(clean)
    # held-out: the validation town's revisits (scans) against its base session's submaps
    vdb_clouds = data["v0"][0]
    vdb = [enc_cloud(s.xyz) for s in vdb_clouds]
    dpos = np.array([s.position for s in vdb_clouds])
    vq = [s for n in ("v1", "v2") for s in data[n][1][::2]]
    vpos = np.array([s.position for s in vq])
    v_clean = [enc_cloud(s.xyz) for s in vq]
    v_pert = [enc_cloud(perturb(s.xyz, rng)[0]) for s in vq]
    log(f"encoded {len(db)} database submaps, {len(queries)} "
        f"training queries (clean + augmented); validation town: {len(vdb)} database entries, {len(vq)} query scans")

    def heldout(ret, perturbed=True, yaws=None):  # ret in eval mode
        yaws = yaws or a.yaw_hypotheses
        ddesc = describe(ret, vdb, a.max_tokens)
        r_clean, n_q = recall_at_1(query_distances(ret, v_clean, ddesc, a.max_tokens, yaws), vpos, dpos)
        r_pert = recall_at_1(query_distances(ret, v_pert, ddesc, a.max_tokens, yaws), vpos, dpos)[0] if perturbed else None
        return r_clean, r_pert, n_q

    # Probes only watch (eval mode, no random draws): their schedule does not change the weights.
    if loaded:
        ret = loaded[2]
        log(f"retriever: taken from {a.whiten_only}")
    else:
        ret = train_retriever(a, db, queries, rng, probe=lambda r: "held-out Recall@1 (25 m) %.3f clean" % heldout(r, False)[0])
    # The final validation figures, at the exported rotation search. The
    # descriptors are kept: the whitening is a map of them, so its figures
    # need no second pass through the network.
    with torch.no_grad():
        v_desc = (describe(ret, vdb, a.max_tokens), yaw_descriptors(ret, v_clean, a.max_tokens, a.query_yaws),
                  yaw_descriptors(ret, v_pert, a.max_tokens, a.query_yaws))

    def v_recall(t=lambda d: d):
        r = [recall_at_1(rotation_search(t(q), t(v_desc[0])), vpos, dpos) for q in v_desc[1:]]
        return r[0][0], r[1][0], r[0][1]
    r_clean, r_pert, n_q = v_recall()
    log(f"retriever on the validation town: Recall@1 (25 m) {r_clean:.3f} clean, {r_pert:.3f} perturbed, {n_q} queries")

    # 4. whitening: fitted, not trained; the validation town shows its effect
    whitening = None
    if a.whiten_shrink > 0:
        t = time.time()
        samples = whitening_samples(a, ret, [e for _, e in db], whiten_scans)
        weight, bias, eig = fit_whitening(samples, a.whiten_shrink)
        ret.set_whitening(weight, bias)
        with torch.no_grad():
            w_clean, w_pert, _ = v_recall(ret.whitened)
        share = np.cumsum(eig) / eig.sum()  # why whiten: how few directions carry the raw descriptors' variance
        whitening = {"samples": len(samples), "submaps": len(db), "scans": len(whiten_scans), "yaws": a.query_yaws,
                     "shrink": a.whiten_shrink, "heldout_before": {"clean": r_clean, "perturbed": r_pert},
                     "variance_share_top5": float(share[4]), "directions_for_90pct_variance": int(np.searchsorted(share, 0.9) + 1),
                     "duration_s": round(time.time() - t, 1)}
        r_clean, r_pert = w_clean, w_pert
        log(f"whitening fitted on {len(samples)} descriptors ({len(db)} submaps, {len(whiten_scans)} scans x "
            f"{a.query_yaws} yaws) in {time.time() - t:.0f} s; before it 5 directions held {share[4]:.0%} of their variance; "
            f"validation town: Recall@1 (25 m) {r_clean:.3f} clean, {r_pert:.3f} perturbed")

    # 5. export
    os.makedirs(a.out, exist_ok=True)
    meta = dict(format="cairn-learned-1", encoder="pointnet" if enc else "cell_stats", voxel_m=a.voxel, dc=a.dc, enc_h1=32, enc_h2=64, dec_hidden=128, fold=a.fold,
                ctx=32, tnet="64,128,64", token="64,64", latents=ret.latents.shape[0], width=a.width, self_blocks=a.self_blocks,
                rounds=2, out=256, ff=2, max_tokens=a.max_tokens, radius_scale=RADIUS_SCALE_M, z_scale=Z_SCALE_M,
                visible_bin_deg=a.visible_bin_deg, pos_freqs=a.pos_freqs, az_freqs=a.az_freqs,
                yaw_hypotheses=a.query_yaws, anchor_sectors=a.anchor_sectors,
                anchor_rings=",".join(f"{r:g}" for r in a.anchor_rings) if a.anchor_sectors else "")
    if loaded:  # the arguments must describe the networks taken
        diff = {k: (loaded[3].get(k), str(v)) for k, v in meta.items() if loaded[3].get(k) != str(v)}
        if diff:
            sys.exit(f"train.py: {a.whiten_only} was made with other settings (metadata, arguments): {diff}")
    meta["whiten"] = int(ret.whiten is not None)
    sd = {"retriever." + k: v for k, v in ret.folded_state_dict().items()}
    if enc is not None:
        sd.update({"encoder." + k: v for k, v in enc.state_dict().items()})
        sd.update({"decoder." + k: v for k, v in dec.state_dict().items() if k != "grid"})
    write_safetensors(os.path.join(a.out, a.name + ".safetensors"), sd, meta)
    g = vq[0].xyz
    g = g[np.hypot(g[:, 0], g[:, 1]) < 25]  # a small golden cloud keeps models/ small
    golden(os.path.join(a.out, a.name + "-golden.safetensors"), features, dec, ret, g, a.voxel, a.max_tokens,
           a.visible_bin_deg, a.query_yaws)
    manifest = {
        "format": "cairn-learned-1: safetensors (u64 LE header length, JSON header, raw LE tensors); "
                  "names are PyTorch state_dict names with encoder./decoder./retriever. prefixes; "
                  "hyperparameters in __metadata__; see training/cairn_learned/model.py",
        "architecture": meta,
        "parameters": {k: sum(v.numel() for v in m.parameters()) for k, m in
                       (("encoder", enc), ("decoder", dec), ("retriever", ret)) if m is not None},
        "training": {k: v for k, v in vars(a).items() if k not in ("out", "work", "build")},
        "data": {"simulator": "cairn-sim generate --generate-route", "world_seeds": [town_seed(a, w) for w in range(TOWNS)],
                 "route_m": {"train": a.train_route_m, "validation": a.route_m},
                 "block_templates": {"train": a.train_block_templates, "validation": 6},
                 "sessions": [{"name": n, "town": w, "preset": pr, "start_m": st, "lateral_offset_m": lat, "reverse": rev,
                               "role": role, "submaps": len(data[n][0]), "scans": len(data[n][1])}
                              for sessions, role in ((TRAIN_SESSIONS, "train"), (VALIDATION_SESSIONS, "validation"))
                              for n, w, pr, st, lat, rev in sessions],
                 "heldout": "validation town: every 2nd scan of v1 and v2 against the submaps of v0"},
        "metrics": {"autoencoder": ae_metrics,
                    "retriever_heldout_recall_at_1_25m": {"clean": r_clean, "perturbed": r_pert, "queries": n_q}},
        "whitening": whitening,
        "torch": torch.__version__, "threads": a.threads,
        "duration_s": round(time.time() - T0, 1),
    }
    if loaded:  # this run only whitened: say where the networks came from and what training them took
        prev = os.path.join(os.path.dirname(a.whiten_only), "manifest.json" if a.name == "cairn-learned" else f"manifest-{a.name}.json")
        prev = json.load(open(prev)) if os.path.exists(prev) else {}
        manifest["networks_from"] = {"weights": os.path.basename(a.whiten_only),
                                     "training_duration_s": prev.get("duration_s"),
                                     "heldout_before_whitening": prev.get("metrics", {}).get("retriever_heldout_recall_at_1_25m")}
    with open(os.path.join(a.out, "manifest.json" if a.name == "cairn-learned" else f"manifest-{a.name}.json"), "w") as f:
        json.dump(manifest, f, indent=2)
    log(f"exported to {a.out} in {time.time() - T0:.0f} s")


if __name__ == "__main__":
    main()
