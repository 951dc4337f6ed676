"""The learned path's two networks, mirrored op for op by core/learned/ in C++.

Keypoints are the occupied cells of a voxel grid (edge `voxel_m`) over a
levelled cloud. Everything local is expressed in a keypoint's *radial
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
  tokens:  x = [r / 40, z / 5, f, context]; T-Net: per-token MLP, max pool,
           MLP to a (d x d) residual T, x' = x (I + T); shared MLP with
           LayerNorm to token features.
  Perceiver: L learned latents of width D; (cross-attention, FF, then S x
           (self-attention, FF)) twice with separate weights, pre-norm
           residual blocks, one head, GELU feed-forward; flatten; Linear to
           the descriptor; L2-normalised.
"""
import math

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

    def forward(self, x, ctx, mask=None):
        """x [B, L, dq], ctx [B, N, dkv], mask [B, N] (1 = real)."""
        w = torch.einsum("bld,bnd->bln", self.q(x), self.k(ctx)) * self.scale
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

    def forward(self, x, ctx=None, mask=None):
        h = self.ln_x(x)
        x = x + (self.attn(h, self.ln_ctx(ctx), mask) if self.cross else self.attn(h, h))
        return x + self.ff2(F.gelu(self.ff1(self.ln_ff(x))))


class Retriever(nn.Module):
    def __init__(self, dc=8, ctx=32, tnet=(64, 128, 64), token=(64, 64), latents=16, width=64,
                 self_blocks=2, rounds=2, out=256):
        super().__init__()
        self.dc, self.ctx = dc, ctx
        self.din = 2 + dc + ctx
        self.c1 = nn.Linear(3 + dc, ctx)
        d = self.din
        self.t1, self.t2 = nn.Linear(d, tnet[0]), nn.Linear(tnet[0], tnet[1])
        self.t3, self.t4 = nn.Linear(tnet[1], tnet[2]), nn.Linear(tnet[2], d * d)
        nn.init.zeros_(self.t4.weight)  # T starts at zero: x' = x
        nn.init.zeros_(self.t4.bias)
        self.m1, self.m2 = nn.Linear(d, token[0]), nn.Linear(token[0], token[1])
        self.m_ln = nn.LayerNorm(token[1])
        self.latents = nn.Parameter(torch.randn(latents, width) * 0.2)
        blocks = []
        for _ in range(rounds):
            blocks.append(Block(width, token[1]))
            blocks += [Block(width) for _ in range(self_blocks)]
        self.blocks = nn.ModuleList(blocks)
        self.head = nn.Linear(latents * width, out)

    def tokens_input(self, rz, f, nb_off, nb_f, nb_mask):
        """rz [B,N,2], f [B,N,dc], nb_off [B,N,K,3], nb_f [B,N,K,dc], nb_mask [B,N,K] -> [B,N,din]."""
        c = F.relu(self.c1(torch.cat([nb_off, nb_f], -1))) * nb_mask.unsqueeze(-1)
        return torch.cat([rz, f, c.amax(dim=2)], -1)

    def forward(self, x, mask):
        """x [B, N, din] token inputs, mask [B, N] -> [B, out] unit descriptors."""
        m = mask.unsqueeze(-1)
        h = F.relu(self.t2(F.relu(self.t1(x)))) * m
        t = self.t4(F.relu(self.t3(h.amax(dim=1)))).view(-1, self.din, self.din)
        x = x + torch.bmm(x, t)  # x (I + T)
        tok = self.m_ln(self.m2(F.relu(self.m1(x))))
        lat = self.latents.unsqueeze(0).expand(x.shape[0], -1, -1)
        for blk in self.blocks:
            lat = blk(lat, tok, mask) if blk.cross else blk(lat)
        return F.normalize(self.head(lat.reshape(lat.shape[0], -1)), dim=-1)
