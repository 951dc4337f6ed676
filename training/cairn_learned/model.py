"""The learned path's two networks, mirrored op for op by core/learned/ in C++.

Keypoints are the occupied cells of a voxel grid (edge `voxel_m`) over a
leveled cloud. Everything local is expressed in a keypoint's *radial
frame*: offsets from the cell centre, divided by voxel_m, rotated by minus
the azimuth of the cell centre about the sensor. A yaw of the whole cloud
about the sensor then leaves local inputs unchanged (up to re-gridding),
which is what gives the descriptor its yaw robustness by construction.

Compression autoencoder (per keypoint, independent):
  encoder: PointNet over the cell's points: Linear(3,h1) ReLU Linear(h1,h2)
           ReLU, max over points, Linear(h2,h2) ReLU Linear(h2,dc), tanh.
           Stored at 8 bits per feature (uniform noise of one quantization
           step in training keeps the decoder robust to it).
  decoder: folding: a fixed grid g (fold x fold in [-0.4, 0.4]^2);
           q1 = MLP([f, g]) -> 3, q = q1 + MLP([f, q1]) -> 3, radial frame.
Retriever descriptor (per cloud):
  context: for every keypoint, max over the other occupied cells of its
           3x3x3 neighbourhood of ReLU(Linear([offset_radial, f_j])).
  tokens:  x = [r / 40, z / 5, sin/cos(pi 2^j (r / 40, z / 5)) for j < pos_freqs,
           sin/cos(k (azimuth + yaw)) for k = 1..az_freqs, f, context];
           the azimuth terms give the descriptor the scene's layout (a
           bag of rings cannot tell two streets apart that Scan Context
           can); yaw robustness then comes from a rotation search: the query
           is described at yaw_hypotheses yaws, each compared (training
           aligns query and positive to within half a step); T-Net: per-token MLP, max pool,
           MLP to a (d x d) residual T, x' = x (I + T); shared MLP with
           LayerNorm to token features.
  Perceiver: L learned latents of width D (anchored: each on a polar grid,
           attending to the tokens near it, see Retriever.__init__);
           (cross-attention, FF, then S x
           (self-attention, FF)) twice with separate weights, pre-norm
           residual blocks, one head, GELU feed-forward; flatten; Linear to
           the descriptor (batch-normalised in training, folded at export);
           L2-normalised.
"""
import math
import numpy as np

import torch
import torch.nn as nn
import torch.nn.functional as F


class Encoder(nn.Module):
    def __init__(self, h1=32, h2=64, dc=8):
        super().__init__()
        self.l1, self.l2 = nn.Linear(3, h1), nn.Linear(h1, h2)
        self.l3, self.l4 = nn.Linear(h2, h2), nn.Linear(h2, dc)

    def forward(self, pts, mask):
        """pts [B, P, 3] radial-frame offsets, mask [B, P] (1 = real) -> [B, dc] in (-1, 1)."""
        h = F.relu(self.l2(F.relu(self.l1(pts))))
        h = (h * mask.unsqueeze(-1)).amax(dim=1)  # ReLU outputs are >= 0, so masked zeros never win
        return torch.tanh(self.l4(F.relu(self.l3(h))))


def fold_grid(fold):
    s = torch.linspace(-0.4, 0.4, fold)
    gy, gx = torch.meshgrid(s, s, indexing="ij")
    return torch.stack([gx.reshape(-1), gy.reshape(-1)], dim=1)  # [fold^2, 2], x fastest


class Decoder(nn.Module):
    def __init__(self, dc=8, hidden=128, fold=8):
        super().__init__()
        self.register_buffer("grid", fold_grid(fold))
        self.a1, self.a2, self.a3 = nn.Linear(dc + 2, hidden), nn.Linear(hidden, hidden), nn.Linear(hidden, 3)
        self.b1, self.b2 = nn.Linear(dc + 3, hidden), nn.Linear(hidden, 3)

    def forward(self, f):
        """f [B, dc] -> [B, fold^2, 3] radial-frame offsets (voxel units)."""
        b, m = f.shape[0], self.grid.shape[0]
        fe = f.unsqueeze(1).expand(b, m, f.shape[1])
        g = self.grid.unsqueeze(0).expand(b, m, 2)
        q1 = self.a3(F.relu(self.a2(F.relu(self.a1(torch.cat([fe, g], -1))))))
        return q1 + self.b2(F.relu(self.b1(torch.cat([fe, q1], -1))))


def quantize(f):
    """8-bit code of a feature in [-1, 1], as stored."""
    return torch.clamp(torch.round((f + 1.0) * 127.5), 0, 255)


def dequantize(q):
    return q / 127.5 - 1.0


class Attention(nn.Module):
    def __init__(self, dq, dkv, d):
        super().__init__()
        self.q, self.k, self.v, self.o = nn.Linear(dq, d), nn.Linear(dkv, d), nn.Linear(dkv, d), nn.Linear(d, d)
        self.scale = 1.0 / math.sqrt(d)

    def forward(self, x, ctx, mask=None, bias=None):
        """x [B, L, dq], ctx [B, N, dkv], mask [B, N] (1 = real), bias [B, L, N] added to the logits."""
        w = torch.einsum("bld,bnd->bln", self.q(x), self.k(ctx)) * self.scale
        if bias is not None:
            w = w + bias
        if mask is not None:
            w = w.masked_fill(mask.unsqueeze(1) == 0, float("-inf"))
        return self.o(torch.einsum("bln,bnd->bld", torch.softmax(w, dim=-1), self.v(ctx)))


class Block(nn.Module):
    """Pre-norm residual attention + GELU feed-forward on the latents."""

    def __init__(self, d, dkv=None, ff=2):
        super().__init__()
        self.cross = dkv is not None
        self.ln_x = nn.LayerNorm(d)
        if self.cross:
            self.ln_ctx = nn.LayerNorm(dkv)
        self.attn = Attention(d, dkv if self.cross else d, d)
        self.ln_ff = nn.LayerNorm(d)
        self.ff1, self.ff2 = nn.Linear(d, ff * d), nn.Linear(ff * d, d)

    def forward(self, x, ctx=None, mask=None, bias=None):
        h = self.ln_x(x)
        x = x + (self.attn(h, self.ln_ctx(ctx), mask, bias) if self.cross else self.attn(h, h))
        return x + self.ff2(F.gelu(self.ff1(self.ln_ff(x))))


class Retriever(nn.Module):
    def __init__(self, dc=8, ctx=32, tnet=(64, 128, 64), token=(64, 64), latents=16, width=64,
                 self_blocks=2, rounds=2, out=256, pos_freqs=0, az_freqs=0, anchor_rings=(), anchor_sectors=0):
        super().__init__()
        self.dc, self.ctx, self.pos_freqs, self.az_freqs = dc, ctx, pos_freqs, az_freqs
        self.din = 2 + 4 * pos_freqs + 2 * az_freqs + dc + ctx
        # float32 pi * 2^j, as C++ rounds them
        self.register_buffer("freqs", torch.tensor([math.pi * 2 ** j for j in range(pos_freqs)], dtype=torch.float32),
                             persistent=False)
        self.c1 = nn.Linear(3 + dc, ctx)
        d = self.din
        self.t1, self.t2 = nn.Linear(d, tnet[0]), nn.Linear(tnet[0], tnet[1])
        self.t3, self.t4 = nn.Linear(tnet[1], tnet[2]), nn.Linear(tnet[2], d * d)
        nn.init.zeros_(self.t4.weight)  # T starts at zero: x' = x
        nn.init.zeros_(self.t4.bias)
        self.m1, self.m2 = nn.Linear(d, token[0]), nn.Linear(token[0], token[1])
        self.m_ln = nn.LayerNorm(token[1])
        # Anchored latents: latent l has a fixed place a_l on a polar grid
        # (anchor_rings radii x anchor_sectors azimuths) and attends to the
        # tokens near it (logit bias -|xy - a_l|^2 / (2 sigma_l^2), sigma_l
        # half the arc between anchors of its ring, at least 2 m); it also
        # starts from how much is there (log1p of the summed bias weights,
        # times a learned vector). The flattened latents are then a learned
        # polar grid of the scene: its layout survives (a bag of rings loses
        # it: 0.17 against 0.86 Recall@1 training-free on Boreas OS1-64 scans,
        # README), and a query yaw turns the token positions.
        if anchor_sectors:
            ring = torch.tensor(anchor_rings, dtype=torch.float64).repeat_interleave(anchor_sectors)
            az = (torch.arange(anchor_sectors, dtype=torch.float64) * (2 * math.pi / anchor_sectors)).repeat(len(anchor_rings))
            sigma = torch.clamp(ring * (math.pi / anchor_sectors), min=2.0)
            self.register_buffer("anchors", torch.stack([ring * az.cos(), ring * az.sin()], 1).float())
            self.register_buffer("anchor_inv2s2", (1.0 / (2.0 * sigma * sigma)).float())
            self.mass = nn.Parameter(torch.randn(width) * 0.2)
            latents = len(anchor_rings) * anchor_sectors
        self.anchored = bool(anchor_sectors)
        self.latents = nn.Parameter(torch.randn(latents, width) * 0.2)
        blocks = []
        for _ in range(rounds):
            blocks.append(Block(width, token[1]))
            blocks += [Block(width) for _ in range(self_blocks)]
        self.blocks = nn.ModuleList(blocks)
        self.head = nn.Linear(latents * width, out)
        # Batch statistics before the L2 norm: the shared learned latents make
        # every cloud's raw output nearly the same vector at the start, so all
        # distances are ~0 and the quadruplet hinge is stuck at m1 + m2 (the
        # collapse seen without it). Centred and scaled per dimension, the
        # descriptors start spread over the sphere. In eval mode this is a
        # fixed affine map, folded into `head` at export (folded_state_dict).
        self.head_bn = nn.BatchNorm1d(out, affine=False)
        self.whiten = None  # set_whitening: fitted after training, never trained

    @torch.no_grad()
    def set_whitening(self, weight, bias):
        """Installs x -> normalize(weight x + bias) after the unit descriptor
        (fit_whitening's output); C++ reads it as retriever.whiten."""
        out = self.head.out_features
        self.whiten = nn.Linear(out, out)
        self.whiten.weight.copy_(torch.as_tensor(weight, dtype=torch.float32))
        self.whiten.bias.copy_(torch.as_tensor(bias, dtype=torch.float32))
        self.whiten.requires_grad_(False)

    def whitened(self, d):
        """Unit descriptors d [B, out] after the whitening (d itself without one)."""
        return F.normalize(self.whiten(d), dim=-1) if self.whiten is not None else d

    def position(self, rz, az):
        """[r, z] and, with pos_freqs, sin and cos of pi 2^j r and of pi 2^j z
        (r: sin j.., cos j..; then z): attention can pick out rings and heights;
        then, with az_freqs, sin k a.. and cos k a.. (k = 1..az_freqs) of the
        azimuth a (float64 [..], rotated by the yaw hypothesis; computed in
        float64 and rounded, as C++ does)."""
        out = [rz]
        if self.pos_freqs:
            a = rz.unsqueeze(-1) * self.freqs  # [..., 2, F]
            out.append(torch.cat([a.sin(), a.cos()], -1).flatten(-2))
        if self.az_freqs:
            k = torch.arange(1, self.az_freqs + 1, dtype=torch.float64)
            a = az.to(torch.float64).unsqueeze(-1) * k
            out += [a.sin().float(), a.cos().float()]
        return torch.cat(out, -1) if len(out) > 1 else rz

    def tokens_input(self, rz, az, f, nb_off, nb_f, nb_mask):
        """rz [B,N,2], az [B,N] (float64), f [B,N,dc], nb_off [B,N,K,3], nb_f [B,N,K,dc], nb_mask [B,N,K] -> [B,N,din]."""
        c = F.relu(self.c1(torch.cat([nb_off, nb_f], -1))) * nb_mask.unsqueeze(-1)
        return torch.cat([self.position(rz, az), f, c.amax(dim=2)], -1)

    def tokens_input_pairs(self, rz, az, f, pair_token, pair_off, pair_f):
        """tokens_input on the occupied (token, neighbour) pairs only: the same
        values (ReLU >= 0, so an empty neighbourhood gives 0 either way) with
        a fifth of the memory, as a shell cell has ~5 of 26 neighbours.
        rz [B,N,2], az [B,N], f [B,N,dc], pair_token [P] flat index into B*N, pair_off [P,3], pair_f [P,dc]."""
        b, n = rz.shape[:2]
        c = F.relu(self.c1(torch.cat([pair_off, pair_f], -1)))
        idx = pair_token.unsqueeze(-1).expand(-1, c.shape[1])
        ctx = torch.zeros(b * n, c.shape[1]).scatter_reduce(0, idx, c, "amax", include_self=True)
        return torch.cat([self.position(rz, az), f, ctx.view(b, n, -1)], -1)

    def anchor_bias(self, xy, mask):
        """xy [B, N, 2] token positions (at the query yaw) -> logit bias [B, L, N], mass [B, L]."""
        d = xy.unsqueeze(1) - self.anchors[None, :, None, :]
        bias = -(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) * self.anchor_inv2s2[None, :, None]
        mass = torch.log1p((bias.exp() * mask.unsqueeze(1)).sum(-1))
        return bias, mass

    def forward(self, x, mask, xy=None):
        """x [B, N, din] token inputs, mask [B, N], xy [B, N, 2] token positions
        (anchored latents only) -> [B, out] unit descriptors."""
        m = mask.unsqueeze(-1)
        h = F.relu(self.t2(F.relu(self.t1(x)))) * m
        t = self.t4(F.relu(self.t3(h.amax(dim=1)))).view(-1, self.din, self.din)
        x = x + torch.bmm(x, t)  # x (I + T)
        tok = self.m_ln(self.m2(F.relu(self.m1(x))))
        lat = self.latents.unsqueeze(0).expand(x.shape[0], -1, -1)
        bias = None
        if self.anchored:
            bias, mass = self.anchor_bias(xy, mask)
            lat = lat + mass.unsqueeze(-1) * self.mass
        for blk in self.blocks:
            lat = blk(lat, tok, mask, bias) if blk.cross else blk(lat)
        return self.whitened(F.normalize(self.head_bn(self.head(lat.reshape(lat.shape[0], -1))), dim=-1))

    @torch.no_grad()
    def folded_state_dict(self):
        """state_dict with head_bn's running statistics folded into head (what C++ runs)."""
        sd = {k: v.clone() for k, v in self.state_dict().items() if not k.startswith("head_bn.")}
        inv = 1.0 / torch.sqrt(self.head_bn.running_var + self.head_bn.eps)
        sd["head.weight"] = self.head.weight * inv[:, None]
        sd["head.bias"] = (self.head.bias - self.head_bn.running_mean) * inv
        return sd


def fit_whitening(desc, shrink):
    """PCA whitening of unit descriptors desc [N, out] (float64 numpy): the
    weight and bias of x -> V^T (x - mean) / sqrt(eigenvalue + shrink x mean
    eigenvalue). The shrinkage keeps the smallest directions (noise in a
    few thousand samples) from being blown up. Why whiten: the raw
    descriptors share a few dominant directions (the look of any street,
    the sensor) that swamp what tells places apart (README)."""
    x = np.asarray(desc, dtype=np.float64)
    mu = x.mean(0)
    e, v = np.linalg.eigh(np.cov((x - mu).T))
    e = np.maximum(e, 0.0)
    w = (v / np.sqrt(e + shrink * e.mean())).T  # rows: eigenvectors scaled
    return w, -w @ mu, e[::-1]  # and the eigenvalues, largest first
