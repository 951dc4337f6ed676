"""Reading `cairn-map dataset` files and turning clouds into keypoint cells.

The keypoint grid and the radial frame must match core/learned/ exactly:
cell key = floor(p / voxel_m) per axis, cells sorted lexicographically by
(kx, ky, kz), centre = (key + 0.5) * voxel_m, azimuth = atan2(cy, cx).
"""
import struct

import numpy as np
import torch

MAGIC = b"CRNDSET1"
NEIGHBOUR_OFFSETS = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                              if (dx, dy, dz) != (0, 0, 0)], dtype=np.int64)  # 26, same order as C++


class Submap:
    __slots__ = ("pose", "travel", "xyz", "session")

    def __init__(self, pose, travel, xyz, session):
        self.pose, self.travel, self.xyz, self.session = pose, travel, xyz, session

    @property
    def position(self):
        return self.pose[:, 3]


def read_dataset(path, session=0):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != MAGIC:
        raise ValueError(f"{path}: not a cairn-map dataset file (bad magic); write it with `cairn-map dataset`")
    (count,) = struct.unpack_from("<I", data, 8)
    off, out = 12, []
    for _ in range(count):
        vals = np.frombuffer(data, "<f8", 13, off)
        off += 104
        (n,) = struct.unpack_from("<I", data, off)
        off += 4
        xyz = np.frombuffer(data, "<f4", 3 * n, off).reshape(n, 3).copy()
        off += 12 * n
        out.append(Submap(vals[:12].reshape(3, 4).copy(), float(vals[12]), xyz, session))
    if off != len(data):
        raise ValueError(f"{path}: {len(data) - off} trailing bytes; the file is truncated or corrupt")
    return out


class Cells:
    """A cloud cut into keypoint cells."""

    def __init__(self, xyz, voxel_m):
        keys = np.floor(xyz / voxel_m).astype(np.int64)
        self.keys, self.inverse = np.unique(keys, axis=0, return_inverse=True)
        self.inverse = self.inverse.reshape(-1)
        self.voxel_m = voxel_m
        centres = (self.keys + 0.5) * voxel_m
        self.centres = centres
        self.azimuth = np.arctan2(centres[:, 1], centres[:, 0])
        # Per-point offsets in the point's cell radial frame (voxel units).
        d = (xyz - centres[self.inverse]) / voxel_m
        c, s = np.cos(self.azimuth[self.inverse]), np.sin(self.azimuth[self.inverse])
        self.offsets = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], 1).astype(np.float32)

    def __len__(self):
        return len(self.keys)

    def subset(self, idx):
        """The cells idx (ascending, so keys stay sorted), without per-point data."""
        out = object.__new__(Cells)
        out.keys, out.centres, out.azimuth, out.voxel_m = self.keys[idx], self.centres[idx], self.azimuth[idx], self.voxel_m
        out.inverse = out.offsets = None
        return out

    def to_world(self, cell, q):
        """Radial-frame offsets q [..., 3] of cells `cell` back to cloud coordinates."""
        c, s = np.cos(self.azimuth[cell]), np.sin(self.azimuth[cell])
        x = c * q[..., 0] - s * q[..., 1]
        y = s * q[..., 0] + c * q[..., 1]
        return self.centres[cell] + self.voxel_m * np.stack([x, y, q[..., 2]], -1)

    def neighbours(self):
        """[N, 26] index of the occupied neighbour cell per offset, -1 where empty (cached)."""
        if getattr(self, "_nb", None) is None:
            self._nb = self._neighbours()
        return self._nb

    def _neighbours(self):
        k = self.keys
        base = 1 << 20
        code = lambda a: ((a[..., 0] + base) << 42) | ((a[..., 1] + base) << 21) | (a[..., 2] + base)
        own = code(k)
        order = np.argsort(own)
        sorted_codes = own[order]
        out = np.full((len(k), 26), -1, dtype=np.int64)
        for j, o in enumerate(NEIGHBOUR_OFFSETS):
            c = code(k + o)
            pos = np.clip(np.searchsorted(sorted_codes, c), 0, len(k) - 1)
            hit = sorted_codes[pos] == c
            out[hit, j] = order[pos[hit]]
        return out


def visible_cells(cells, bin_deg):
    """Ascending indices of the cells seen first from the cloud origin: per
    bin of azimuth x elevation (bin_deg each), the occupied cell nearest the
    origin (ties: the smaller key; cells are in key order).

    A submap aggregates scans from many positions and sees behind what a
    single scan sees; its visible shell from the submap centre is what a scan
    taken there sees, so the Retriever compares like with like. Mirrored in
    core/learned/retriever.cpp (float64, the same libm calls)."""
    c = cells.centres.astype(np.float64)
    step = bin_deg * (np.pi / 180.0)
    az = np.arctan2(c[:, 1], c[:, 0])
    el = np.arctan2(c[:, 2], np.hypot(c[:, 0], c[:, 1]))
    n_el = int(np.ceil(np.pi / step)) + 1
    b = np.floor((az + np.pi) / step).astype(np.int64) * n_el + np.floor((el + np.pi / 2) / step).astype(np.int64)
    r2 = (c * c).sum(1)
    order = np.lexsort((np.arange(len(c)), r2, b))
    bs = b[order]
    first = np.ones(len(c), bool)
    first[1:] = bs[1:] != bs[:-1]
    return np.sort(order[first])


def cell_stats(cells, dc=8):
    """The ablation without learned features: each cell's raw point statistics
    as codes in [-1, 1] (centroid x1.4, spread x4-1, log count), zero-padded to dc."""
    off = cells.offsets.astype(np.float64)
    n = np.bincount(cells.inverse, minlength=len(cells)).astype(np.float64)
    s = np.zeros((len(cells), 3))
    np.add.at(s, cells.inverse, off)
    mean = s / n[:, None]
    sq = np.zeros((len(cells), 3))
    np.add.at(sq, cells.inverse, (off - mean[cells.inverse]) ** 2)
    std = np.sqrt(sq / n[:, None])
    f = np.zeros((len(cells), dc))
    f[:, :3] = np.clip(mean * 1.4, -1, 1)
    f[:, 3:6] = np.clip(std * 4 - 1, -1, 1)
    f[:, 6] = np.clip(np.log(n) / np.log(256) * 2 - 1, -1, 1)
    return torch.from_numpy(f.astype(np.float32))


@torch.no_grad()
def encode_cells(encoder, cells):
    """Encoder features [N, dc] of every cell (float, before quantization)."""
    pts = torch.from_numpy(cells.offsets)
    h = torch.relu(encoder.l2(torch.relu(encoder.l1(pts))))
    idx = torch.from_numpy(cells.inverse).unsqueeze(-1).expand(-1, h.shape[1])
    pooled = torch.zeros(len(cells), h.shape[1]).scatter_reduce(0, idx, h, "amax", include_self=True)
    return torch.tanh(encoder.l4(torch.relu(encoder.l3(pooled))))


def cell_batches(cells, max_points, rng):
    """Padded per-cell point sets [N, max_points, 3] and masks; larger cells keep a random subset."""
    n = len(cells.inverse)
    perm = rng.permutation(n)
    inv = cells.inverse[perm]
    order = np.argsort(inv, kind="stable")
    inv_sorted = inv[order]
    counts = np.bincount(inv_sorted, minlength=len(cells))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(n) - starts[inv_sorted]
    keep = rank < max_points
    pts = np.zeros((len(cells), max_points, 3), np.float32)
    mask = np.zeros((len(cells), max_points), np.float32)
    pts[inv_sorted[keep], rank[keep]] = cells.offsets[perm[order[keep]]]
    mask[inv_sorted[keep], rank[keep]] = 1
    return pts, mask
