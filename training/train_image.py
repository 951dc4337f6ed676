#!/usr/bin/python3
"""Trains the camera path's learned global image descriptor (models/cairn-image.safetensors).

    training/train_image.py --sessions S1 S2 ... --out models/cairn-image.safetensors
        [--validate MAP Q1 Q2] [--epochs 40]

Sessions are simulated drives in KITTI layout (image_2/ and optionally image_rear/,
poses.txt, calib.txt), the same towns under other light. A training pair is one
view and a view of the same place from another session (within 6 m, facing within
30 degrees); the other views of the batch farther than 25 m are its negatives
(InfoNCE). Exposure, white balance, gamma, noise and a small shift are randomised, and
with --roll-deg / --zoom the camera's roll and zoom (the training towns are level; real
drives roll and pitch by a degree or two).
The network is what core/camera/image_descriptor.cpp runs: by default four 3x3
stride-2 convolutions with ReLU on a 128 x 96 RGB thumbnail standardised per channel,
an average pool onto 2 x 3 cells, a linear layer to 256, unit length (--thumbnail,
--channels and --pool change the shape; the C++ side reads it from the file).

--validate prints Recall@1/5/10/25 at 25 m of the query sessions' views against the
map session's (front and rear) every 10 epochs; --golden writes one image's
descriptor for the C++ parity test. --seeds 1,2 trains one network per seed, each as
--seed would, and writes them as an ensemble. Deterministic on the same machine: seeds
fixed, two threads.
"""
import argparse
import hashlib
import json
import os
import sys
import time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cairn_learned.export import write_safetensors  # noqa: E402



def thumbnail(path, size):
    """size: (width, height) of the network's input."""
    im = cv2.imread(path, cv2.IMREAD_COLOR)
    if im is None:
        sys.exit(f"train_image.py: cannot read {path}")
    return cv2.resize(im, size, interpolation=cv2.INTER_AREA)[:, :, ::-1].copy()  # RGB, as the server decodes


def calib_tr(session):
    """KITTI's Tr of calib.txt: LiDAR frame -> camera frame, 4 x 4."""
    with open(os.path.join(session, "calib.txt")) as f:
        for line in f:
            if line.startswith(("Tr:", "Tr_velo_cam:")):
                m = np.eye(4)
                m[:3] = np.array(line.split(":", 1)[1].split(), dtype=float).reshape(3, 4)
                return m
    sys.exit(f"train_image.py: {session}/calib.txt has no Tr")


def load_views(session, size):
    """Thumbnails, positions and viewing headings of a session's front and rear views.

    KITTI's poses.txt holds camera poses (Tr P_lidar Tr^-1): positions and headings are
    taken from the LiDAR poses, whose z is up."""
    rows = np.loadtxt(os.path.join(session, "poses.txt")).reshape(-1, 3, 4)
    cam = np.concatenate([rows, np.tile([[[0, 0, 0, 1.0]]], (len(rows), 1, 1))], axis=1)
    tr = calib_tr(session)
    lidar = np.linalg.inv(tr) @ cam @ tr
    ims, pos, heading = [], [], []
    for sub, turn in (("image_2", 0.0), ("image_rear", np.pi)):
        d = os.path.join(session, sub)
        if not os.path.isdir(d):
            continue
        for name in sorted(f for f in os.listdir(d) if f.endswith((".png", ".jpg"))):
            i = int(name[:-4])
            ims.append(thumbnail(os.path.join(d, name), size))
            pos.append(lidar[i][:2, 3])
            heading.append(np.arctan2(lidar[i][1, 0], lidar[i][0, 0]) + turn)
    return np.stack(ims), np.array(pos), np.array(heading)


def standardise(x):
    m = x.mean((2, 3), keepdim=True)
    s = x.std((2, 3), keepdim=True) + 1
    return (x - m) / s


def as_input(ims):
    return standardise(torch.from_numpy(ims).float().permute(0, 3, 1, 2))


class ImageNet(nn.Module):
    def __init__(self, channels, pool, out=256):
        """channels: the convolutions' outputs (the input is RGB); pool: the pooling grid (rows, cols)."""
        super().__init__()
        c = [3] + list(channels)
        self.pool = tuple(pool)
        self.convs = nn.ModuleList([nn.Conv2d(c[i], c[i + 1], 3, 2, 1) for i in range(len(c) - 1)])
        self.fc = nn.Linear(c[-1] * self.pool[0] * self.pool[1], out)

    def forward(self, x):
        for conv in self.convs:
            x = F.relu(conv(x))
        x = F.adaptive_avg_pool2d(x, self.pool).flatten(1)
        return F.normalize(self.fc(x), dim=1)


class Ensemble(nn.Module):
    """Networks of one recipe trained from other seeds: their unit descriptors side by side over sqrt(n),
    unit length, so that dot products average theirs (core/camera/image_descriptor.h)."""

    def __init__(self, nets):
        super().__init__()
        self.nets = nn.ModuleList(nets)

    def forward(self, x):
        return torch.cat([n(x) for n in self.nets], 1) / len(self.nets) ** 0.5


def augment(x, gen, roll_deg=0.0, zoom=0.0):
    b, h, w = x.shape[0], x.shape[2], x.shape[3]
    u = lambda lo, hi, *shape: torch.rand(*shape, generator=gen) * (hi - lo) + lo  # noqa: E731
    if roll_deg > 0 or zoom > 0:  # a camera rolled and zoomed a little, as a tilted or other mount sees
        a = torch.deg2rad(u(-roll_deg, roll_deg, b))
        k = 1.0 / u(1.0, 1.0 + zoom, b)
        theta = torch.stack([torch.stack([k * torch.cos(a), -k * torch.sin(a) * h / w, torch.zeros(b)], 1),
                             torch.stack([k * torch.sin(a) * w / h, k * torch.cos(a), torch.zeros(b)], 1)], 1)
        grid = F.affine_grid(theta, list(x.shape), align_corners=False)
        x = F.grid_sample(x, grid, padding_mode="border", align_corners=False)
    x = (x * u(0.6, 1.4, b, 3, 1, 1) + u(-60, 60, b, 3, 1, 1)).clamp(0, 255)
    x = 255 * (x / 255) ** u(0.6, 1.6, b, 1, 1, 1)
    dy, dx = (int(v) for v in torch.randint(-4, 5, (2,), generator=gen))
    x = torch.roll(x, (dy, int(dx * 1.5)), (2, 3))
    x = x + torch.randn(x.shape, generator=gen) * 4
    return standardise(x)


def mine_hardest(net, x_all, anchors, far):
    """Per anchor, the anchor of another place (far) whose descriptor is most alike."""
    net.eval()
    with torch.no_grad():
        z = torch.cat([net(standardise(x_all[anchors[k:k + 256]])) for k in range(0, len(anchors), 256)])
    net.train()
    sim = (z @ z.T).masked_fill(~far, -2.0)
    return sim.argmax(1).numpy()  # indices into anchors


def hard_batches(rng, anchors, hardest):
    """Anchors in an order where each view is followed by its hardest other place, so that both mostly
    land in one batch, each the other's in-batch negative."""
    order, used = [], np.zeros(len(anchors), bool)
    for i in rng.permutation(len(anchors)):
        for j in (i, hardest[i]):
            if not used[j]:
                used[j] = True
                order.append(j)
    return anchors[np.array(order)]


def recall(net, map_views, queries):
    with torch.no_grad():
        md = net(as_input(map_views[0]))
        out = []
        for q in queries:
            order = (net(as_input(q[0])) @ md.T).argsort(1, descending=True).numpy()
            d = np.linalg.norm(q[1][:, None] - map_views[1][None], axis=2)
            ok = np.take_along_axis(d, order, 1) < 25
            out.append([float(ok[:, :n].any(1).mean()) for n in (1, 5, 10, 25)])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sessions", nargs="+", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--manifest")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--temperature", type=float, default=0.07)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--seeds", help="comma-separated seeds: one network each, written as an ensemble (the file's "
                    "metadata 'networks'); --seed is then unused")
    ap.add_argument("--hard-from", type=int, default=0,
                    help="from this epoch on (0: never), batches pair each view with the view of another place "
                         "(beyond 25 m) the network finds most alike, re-mined every --hard-every epochs")
    ap.add_argument("--hard-every", type=int, default=5)
    ap.add_argument("--roll-deg", type=float, default=0.0, help="augmentation: roll within +-this many degrees")
    ap.add_argument("--zoom", type=float, default=0.0, help="augmentation: zoom in by up to this fraction")
    ap.add_argument("--thumbnail", default="128x96", help="network input, WIDTHxHEIGHT pixels")
    ap.add_argument("--channels", default="32,64,96,128", help="output channels of the stride-2 convolutions")
    ap.add_argument("--pool", default="2x3", help="average-pooling grid, ROWSxCOLS")
    ap.add_argument("--validate", nargs=3, metavar=("MAP", "Q1", "Q2"))
    ap.add_argument("--golden", nargs=2, metavar=("IMAGE", "JSON"), help="write this image's descriptor")
    a = ap.parse_args()
    try:
        size = tuple(int(v) for v in a.thumbnail.split("x"))
        channels = [int(v) for v in a.channels.split(",")]
        pool = tuple(int(v) for v in a.pool.split("x"))
    except ValueError:
        sys.exit(f"train_image.py: --thumbnail {a.thumbnail}, --channels {a.channels} or --pool {a.pool} "
                 "is not WxH, c1,c2,... or RxC integers")
    if len(size) != 2 or len(pool) != 2 or min(*size, *channels, *pool) < 1:
        sys.exit("train_image.py: --thumbnail WxH, --channels c1,c2,... and --pool RxC need positive integers")
    last = size
    for _ in channels:  # what each 3x3 stride-2 convolution (padding 1) leaves
        last = tuple((v - 1) // 2 + 1 for v in last)
    if last[1] < pool[0] or last[0] < pool[1]:
        sys.exit(f"train_image.py: {len(channels)} stride-2 convolutions leave {last[0]}x{last[1]} of a "
                 f"{a.thumbnail} thumbnail, less than the {a.pool} pooling grid (core/camera reads no such file)")
    try:
        seeds = [int(v) for v in a.seeds.split(",")] if a.seeds else [a.seed]
    except ValueError:
        sys.exit(f"train_image.py: --seeds {a.seeds} is not a comma-separated list of integers")
    if len(set(seeds)) != len(seeds) or not 1 <= len(seeds) <= 8:
        sys.exit("train_image.py: --seeds needs 1 to 8 different seeds (core/camera reads at most 8 networks)")
    torch.set_num_threads(2)
    torch.use_deterministic_algorithms(True)
    t0 = time.time()

    views = [load_views(s, size) for s in a.sessions]
    ims = np.concatenate([v[0] for v in views])
    pos = np.concatenate([v[1] for v in views])
    heading = np.concatenate([v[2] for v in views])
    session = np.concatenate([np.full(len(v[0]), i) for i, v in enumerate(views)])
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    turn = np.abs(np.angle(np.exp(1j * (heading[:, None] - heading[None]))))
    positive = (dist < 6) & (turn < np.radians(30)) & (session[:, None] != session[None])
    near = dist < 25
    anchors = np.where(positive.any(1))[0]
    print(f"train_image.py: {len(ims)} views from {len(views)} sessions, {len(anchors)} with a view of the same "
          f"place from another session ({time.time() - t0:.0f} s)", flush=True)
    val = None
    if a.validate:
        m, *qs = a.validate
        val = (load_views(m, size), [load_views(q, size) for q in qs])

    x_all = torch.from_numpy(ims).float().permute(0, 3, 1, 2)

    def train(seed):
        # Seeded here as a one-network run is (nothing before draws from these generators),
        # so the first network of an ensemble is the one --seed would train.
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        gen = torch.Generator().manual_seed(seed)
        net = ImageNet(channels, pool)
        opt = torch.optim.Adam(net.parameters(), a.lr)
        steps = a.epochs * (len(anchors) // a.batch)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, a.lr, total_steps=max(1, steps), pct_start=0.1)
        far_anchors = torch.from_numpy(~near[np.ix_(anchors, anchors)])
        hardest = None
        for ep in range(a.epochs):
            if a.hard_from and ep + 1 >= a.hard_from and (ep + 1 - a.hard_from) % a.hard_every == 0:
                hardest = mine_hardest(net, x_all, anchors, far_anchors)
            perm = rng.permutation(anchors) if hardest is None else hard_batches(rng, anchors, hardest)
            total = 0.0
            for k in range(0, len(perm) - a.batch + 1, a.batch):
                anc = perm[k:k + a.batch]
                pos_i = np.array([rng.choice(np.where(positive[i])[0]) for i in anc])
                za = net(augment(x_all[anc], gen, a.roll_deg, a.zoom))
                zp = net(augment(x_all[pos_i], gen, a.roll_deg, a.zoom))
                logits = za @ zp.T / a.temperature
                same = torch.from_numpy(near[anc][:, pos_i]) & ~torch.eye(len(anc), dtype=torch.bool)
                loss = F.cross_entropy(logits.masked_fill(same, -1e4), torch.arange(len(anc)))
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
                total += loss.item()
            line = f"epoch {ep + 1}/{a.epochs} loss {total:.2f} ({time.time() - t0:.0f} s)"
            if val and ((ep + 1) % 10 == 0 or ep + 1 == a.epochs):
                net.eval()
                r = recall(net, *val)
                net.train()
                line += "  validation R@1/5/10/25 " + "  ".join(" ".join(f"{v:.3f}" for v in q) for q in r)
            print(line, flush=True)
        net.eval()
        return net

    nets = []
    for seed in seeds:
        if len(seeds) > 1:
            print(f"train_image.py: network {len(nets) + 1}/{len(seeds)}, seed {seed}", flush=True)
        nets.append(train(seed))
    net = nets[0] if len(nets) == 1 else Ensemble(nets)
    tensors = {}
    for k, n in enumerate(nets):
        prefix = f"n{k}." if len(nets) > 1 else ""
        tensors.update({f"{prefix}conv{i}.weight": c.weight for i, c in enumerate(n.convs)})
        tensors.update({f"{prefix}conv{i}.bias": c.bias for i, c in enumerate(n.convs)})
        tensors.update({f"{prefix}fc.weight": n.fc.weight, f"{prefix}fc.bias": n.fc.bias})
    trained_on = f"{len(ims)} views from " + " ".join(os.path.basename(os.path.normpath(s)) for s in a.sessions)
    meta = {"format": "cairn-image-1", "width": size[0], "height": size[1], "pool_rows": pool[0], "pool_cols": pool[1],
            "convs": len(channels), "trained_on": trained_on}
    if len(nets) > 1:
        meta["networks"] = len(nets)
    write_safetensors(a.out, tensors, meta)
    if a.manifest:
        with open(a.out, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()
        manifest = dict(meta, format="cairn-image-1: safetensors, conv<i>.weight [out, in, 3, 3], conv<i>.bias, "
                        "fc.weight [256, in], fc.bias" + (", each prefixed n<k>. per network" if len(nets) > 1 else ""), sha256=digest, epochs=a.epochs, batch=a.batch, lr=a.lr,
                        temperature=a.temperature, seed=seeds[0], roll_deg=a.roll_deg, zoom=a.zoom, channels=channels,
                        hard_from=a.hard_from, views=len(ims),
                        sessions=[os.path.basename(os.path.normpath(s)) for s in a.sessions])
        if len(seeds) > 1:
            manifest.pop("seed")
            manifest["seeds"] = seeds
        if val:
            manifest["validation_recall_at_1_5_10_25"] = recall(net, *val)
        with open(a.manifest, "w") as f:
            json.dump(manifest, f, indent=2)
            f.write("\n")
    if a.golden:
        with torch.no_grad():
            d = net(as_input(thumbnail(a.golden[0], size)[None]))[0]
        with open(a.golden[1], "w") as f:
            json.dump({"image": os.path.basename(a.golden[0]), "descriptor": [round(float(v), 7) for v in d]}, f)
            f.write("\n")
    print(f"train_image.py: wrote {a.out} in {time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
