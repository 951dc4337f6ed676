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

from .data import Cells, encode_cells
from .model import dequantize, quantize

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


def retriever_inputs(retriever, cells, codes, max_tokens, rng=None):
    """Token inputs [1, T, din] of one cloud from its cells and 8-bit codes, as the C++ side builds them.

    Context is computed over all cells; tokens beyond max_tokens are then
    dropped by a fixed stride (inference) or at random (training, rng given).
    """
    n = len(cells)
    keep = np.arange(n)
    if n > max_tokens:
        keep = np.sort(rng.choice(n, max_tokens, replace=False)) if rng is not None else (np.arange(max_tokens) * n) // max_tokens
    f = dequantize(torch.from_numpy(codes.astype(np.float32)))
    nb = cells.neighbours()[keep]  # [T, 26]
    valid = nb >= 0
    nbi = np.where(valid, nb, 0)
    delta = (cells.keys[nbi] - cells.keys[keep][:, None, :]).astype(np.float64)
    az = cells.azimuth[keep][:, None]
    c, s = np.cos(az), np.sin(az)
    off = np.stack([c * delta[..., 0] + s * delta[..., 1], -s * delta[..., 0] + c * delta[..., 1], delta[..., 2]], -1)
    centres = cells.centres[keep]
    rz = np.stack([np.hypot(centres[:, 0], centres[:, 1]) / 40.0, centres[:, 2] / 5.0], -1)
    x = retriever.tokens_input(torch.from_numpy(rz.astype(np.float32))[None], f[keep][None],
                               torch.from_numpy(off.astype(np.float32))[None], f[nbi][None],
                               torch.from_numpy(valid.astype(np.float32))[None])
    return x


@torch.no_grad()
def golden(path, features, decoder, retriever, xyz, voxel_m, max_tokens):
    """Inputs and outputs of all networks on one cloud, for the C++ parity test.

    features(cells) -> [N, dc] encoder outputs; decoder None for the cell-statistics ablation."""
    cells = Cells(xyz, voxel_m)
    feats = features(cells)
    codes = quantize(feats).to(torch.uint8).numpy()
    x = retriever_inputs(retriever, cells, codes, max_tokens)
    desc = retriever(x, torch.ones(x.shape[:2]))[0]
    t = {
        "input.points": xyz.astype(np.float32),
        "encoder.keys": cells.keys.astype(np.int32),
        "encoder.features": feats,
        "encoder.codes": codes,
        "retriever.tokens": x[0],
        "retriever.descriptor": desc,
    }
    if decoder is not None:
        offs = decoder(dequantize(torch.from_numpy(codes.astype(np.float32))))
        t["decoder.points"] = cells.to_world(np.arange(len(cells))[:, None], offs.numpy().astype(np.float64)).reshape(-1, 3).astype(np.float32)
    write_safetensors(path, t, {"voxel_m": voxel_m, "max_tokens": max_tokens})
