"""Weights out of PyTorch, in the safetensors layout that core/learned reads.

File = u64 little-endian header length N, N bytes of JSON
{"<name>": {"dtype": "F32"|"I32"|"U8", "shape": [...], "data_offsets": [b, e]}, ...,
 "__metadata__": {str: str}}, then the raw little-endian tensor bytes
(offsets relative to the end of the header). Names are PyTorch state_dict
names; Linear weights are [out, in].
"""
import json
import struct

import numpy as np
import torch

from .data import Cells, encode_cells, visible_cells
from .model import Decoder, Encoder, Retriever, dequantize, quantize

DTYPES = {np.dtype("float32"): "F32", np.dtype("int32"): "I32", np.dtype("uint8"): "U8"}


def write_safetensors(path, tensors, metadata=None):
    header, blobs, off = {}, [], 0
    for name in sorted(tensors):
        a = tensors[name]
        a = a.detach().cpu().numpy() if isinstance(a, torch.Tensor) else np.asarray(a)
        if a.dtype == np.float64:
            a = a.astype(np.float32)
        if a.dtype == np.int64:
            a = a.astype(np.int32)
        a = np.ascontiguousarray(a.astype(a.dtype.newbyteorder("<")))
        b = a.tobytes()
        header[name] = {"dtype": DTYPES[np.dtype(a.dtype.name)], "shape": list(a.shape), "data_offsets": [off, off + len(b)]}
        blobs.append(b)
        off += len(b)
    if metadata:
        header["__metadata__"] = {k: str(v) for k, v in metadata.items()}
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)  # keeps the data 8-byte aligned
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)))
        f.write(h)
        for b in blobs:
            f.write(b)


def read_safetensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        data = f.read()
    inv = {v: k for k, v in DTYPES.items()}
    out = {}
    for name, h in header.items():
        if name == "__metadata__":
            continue
        b, e = h["data_offsets"]
        out[name] = np.frombuffer(data[b:e], inv[h["dtype"]]).reshape(h["shape"])
    return out, header.get("__metadata__", {})


def load_exported(path):
    """Encoder, decoder (None for the cell_stats ablation), Retriever (eval
    mode) and metadata of an exported weights file. The export folded the
    descriptor batch norm into the head, so the norm here is the identity."""
    sd, meta = read_safetensors(path)
    dc = int(meta["dc"])
    enc = dec = None
    if meta.get("encoder", "pointnet") == "pointnet":
        enc, dec = Encoder(dc=dc), Decoder(dc=dc, fold=int(meta["fold"]))
        enc.load_state_dict({k[8:]: torch.from_numpy(v.copy()) for k, v in sd.items() if k.startswith("encoder.")})
        dec.load_state_dict({k[8:]: torch.from_numpy(v.copy()) for k, v in sd.items() if k.startswith("decoder.")},
                            strict=False)  # the fold grid is a buffer the export leaves out
        enc.eval(), dec.eval()
    rings = tuple(float(x) for x in meta.get("anchor_rings", "").split(",") if x)
    ret = Retriever(dc=dc, latents=int(meta["latents"]), width=int(meta["width"]),
                    self_blocks=int(meta["self_blocks"]), pos_freqs=int(meta.get("pos_freqs", 0)),
                    az_freqs=int(meta.get("az_freqs", 0)), anchor_rings=rings,
                    anchor_sectors=int(meta.get("anchor_sectors", 0)))
    rs = {k[10:]: torch.from_numpy(v.copy()) for k, v in sd.items() if k.startswith("retriever.")}
    if int(meta.get("whiten", 0)):  # creates the layer; load_state_dict fills it
        ret.set_whitening(rs["whiten.weight"], rs["whiten.bias"])
    ret.head_bn.eps = 0.0
    out = ret.head.out_features
    rs.update({"head_bn.running_mean": torch.zeros(out), "head_bn.running_var": torch.ones(out),
               "head_bn.num_batches_tracked": torch.tensor(0)})
    missing, unexpected = ret.load_state_dict(rs, strict=False)
    if unexpected or any(not k.startswith("freqs") for k in missing):
        raise ValueError(f"{path} does not match model.py (missing {missing}, unexpected {unexpected})")
    return enc, dec, ret.eval(), meta


# Token position scales: r / RADIUS_SCALE_M and z / Z_SCALE_M. train.py writes
# them into the weights' metadata (radius_scale, z_scale), which C++ reads.
RADIUS_SCALE_M, Z_SCALE_M = 40.0, 5.0


class TokenSource:
    """A cloud's Retriever token parts, before the learned context layer:
    every token cell's (r, z), features, and its 26 neighbours' radial-frame
    offsets and feature indices. Built once per cloud; training draws token
    subsets from it."""

    def __init__(self, cells, codes, visible_bin_deg=0.0):
        if visible_bin_deg > 0:
            idx = visible_cells(cells, visible_bin_deg)
            cells, codes = cells.subset(idx), codes[idx]
        self.n = len(cells)
        self.f = dequantize(torch.from_numpy(codes.astype(np.float32)))
        nb = cells.neighbours()  # [N, 26], over the token cells only
        valid = nb >= 0
        self.nbi = torch.from_numpy(np.where(valid, nb, 0))
        self.valid = torch.from_numpy(valid.astype(np.float32))
        delta = (cells.keys[self.nbi.numpy()] - cells.keys[:, None, :]).astype(np.float64)
        az = cells.azimuth[:, None]
        c, s = np.cos(az), np.sin(az)
        self.off = torch.from_numpy(np.stack([c * delta[..., 0] + s * delta[..., 1], -s * delta[..., 0] + c * delta[..., 1],
                                              delta[..., 2]], -1).astype(np.float32))
        centres = cells.centres
        self.rz = torch.from_numpy(np.stack([np.hypot(centres[:, 0], centres[:, 1]) / RADIUS_SCALE_M, centres[:, 2] / Z_SCALE_M], -1).astype(np.float32))
        self.az = torch.from_numpy(cells.azimuth.astype(np.float64))  # float64: rotated by yaw hypotheses before sin/cos
        self.xy = centres[:, :2].astype(np.float64)  # anchored latents: positions, turned by the yaw in float64

    def pick(self, max_tokens, rng=None):
        """Token indices: all, or max_tokens by a fixed stride (inference) or at random (training, rng given)."""
        n = self.n
        if n <= max_tokens:
            return np.arange(n)
        return np.sort(rng.choice(n, max_tokens, replace=False)) if rng is not None else (np.arange(max_tokens) * n) // max_tokens

    def parts(self, keep, yaw=0.0):
        return self.rz[keep], self.az[keep] + yaw, self.f[keep], self.off[keep], self.f[self.nbi[keep]], self.valid[keep]

    def positions(self, keep, yaw=0.0):
        """Token (x, y) turned by yaw [float32, N x 2], as C++ computes them (float64, rounded)."""
        c, s = np.cos(yaw), np.sin(yaw)
        x, y = self.xy[keep, 0], self.xy[keep, 1]
        return torch.from_numpy(np.stack([c * x - s * y, s * x + c * y], -1).astype(np.float32))


def yaw_hypothesis(j, count):
    """The j-th of `count` query yaws [rad], as C++ computes them (float64)."""
    return 2.0 * np.pi * j / count


def batch_tokens_pairs(retriever, sources, max_tokens, rng=None, yaws=None):
    """Padded token inputs [B, T, din], mask [B, T] and token positions [B, T, 2] of
    several clouds, through Retriever.tokens_input_pairs (the values of
    tokens_input, a fifth of the memory).
    yaws: per cloud, the yaw [rad] the cloud is turned by (default 0)."""
    picks = [s.pick(max_tokens, rng) for s in sources]
    t = max(max(len(k) for k in picks), 1)
    b = len(sources)
    dc = sources[0].f.shape[-1]
    rz, f, mask = torch.zeros(b, t, 2), torch.zeros(b, t, dc), torch.zeros(b, t)
    az = torch.zeros(b, t, dtype=torch.float64)
    xy = torch.zeros(b, t, 2)
    ptok, poff, pf = [], [], []
    for i, (s, keep) in enumerate(zip(sources, picks)):
        k = len(keep)
        rz[i, :k], f[i, :k] = s.rz[keep], s.f[keep]
        yaw = 0.0 if yaws is None else float(yaws[i])
        az[i, :k] = s.az[keep] + yaw
        xy[i, :k] = s.positions(keep, yaw)
        mask[i, :k] = 1
        tok, j = torch.nonzero(s.valid[keep] > 0, as_tuple=True)
        ptok.append(i * t + tok)
        poff.append(s.off[keep][tok, j])
        pf.append(s.f[s.nbi[keep][tok, j]])
    return retriever.tokens_input_pairs(rz, az, f, torch.cat(ptok), torch.cat(poff), torch.cat(pf)), mask, xy


def retriever_inputs(retriever, cells, codes, max_tokens, rng=None, visible_bin_deg=0.0, yaw=0.0):
    """Token inputs [1, T, din] and positions [1, T, 2] of one cloud from its cells and 8-bit codes, as the C++ side builds them.

    Token cells are the visible shell (visible_bin_deg > 0) or all cells;
    context is over the token cells; beyond max_tokens they are dropped by a
    fixed stride (inference) or at random (training, rng given).
    """
    src = TokenSource(cells, codes, visible_bin_deg)
    keep = src.pick(max_tokens, rng)
    return retriever.tokens_input(*[p[None] for p in src.parts(keep, yaw)]), src.positions(keep, yaw)[None]


@torch.no_grad()
def golden(path, features, decoder, retriever, xyz, voxel_m, max_tokens, visible_bin_deg=0.0, yaw_hypotheses=1):
    """Inputs and outputs of all networks on one cloud, for the C++ parity test
    (with yaw hypotheses, also the descriptor at the second query yaw).

    features(cells) -> [N, dc] encoder outputs; decoder None for the cell-statistics ablation."""
    cells = Cells(xyz, voxel_m)
    feats = features(cells)
    codes = quantize(feats).to(torch.uint8).numpy()
    x, xy = retriever_inputs(retriever, cells, codes, max_tokens, visible_bin_deg=visible_bin_deg)
    desc = retriever(x, torch.ones(x.shape[:2]), xy)[0]
    t = {
        "input.points": xyz.astype(np.float32),
        "encoder.keys": cells.keys.astype(np.int32),
        "encoder.features": feats,
        "encoder.codes": codes,
        "retriever.tokens": x[0],
        "retriever.descriptor": desc,
    }
    if yaw_hypotheses > 1:
        xr, xyr = retriever_inputs(retriever, cells, codes, max_tokens, visible_bin_deg=visible_bin_deg,
                                   yaw=yaw_hypothesis(1, yaw_hypotheses))
        t["retriever.descriptor_yaw1"] = retriever(xr, torch.ones(xr.shape[:2]), xyr)[0]
    if decoder is not None:
        offs = decoder(dequantize(torch.from_numpy(codes.astype(np.float32))))
        t["decoder.points"] = cells.to_world(np.arange(len(cells))[:, None], offs.numpy().astype(np.float64)).reshape(-1, 3).astype(np.float32)
    write_safetensors(path, t, {"voxel_m": voxel_m, "max_tokens": max_tokens, "visible_bin_deg": visible_bin_deg,
                                "yaw_hypotheses": yaw_hypotheses})
