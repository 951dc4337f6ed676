#!/usr/bin/python3
"""Example Python client of cairn.v1.MapService.

Connects to a cairn-server, prints GetMapInfo, then runs one QueryPlace
with a KITTI .bin scan (packed float32 x, y, z, intensity) sent as raw
points or, with --packed, as a packed scan (docs/FORMATS.md, CRNP: 1 cm
grid, zstd; numpy and python3-zstandard), or with a camera image (--image:
a JPEG or PNG sent as it is, with its intrinsics; the server extracts the
features, so no image library is needed here). Needs Debian's
python3-grpcio and python3-protobuf, and the stubs
generated from proto/cairn/v1/cairn.proto on PYTHONPATH (the build makes
them in build/client/python/gen; see README.md next to this file).

Exit codes: 0 ok, 1 the server refused the call or the top candidate was
not the one given with --expect-top, 3 server unreachable.
"""
import argparse
import math
import struct
import sys

import grpc

from cairn.v1 import cairn_pb2, cairn_pb2_grpc


def read_kitti_bin(path):
    """Returns (point_count, packed little-endian float32 xyzi bytes)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) % 16:
        raise ValueError(f"{path}: size {len(data)} is not a multiple of 16 bytes (x, y, z, intensity float32)")
    try:
        import numpy as np

        pts = np.frombuffer(data, dtype="<f4").reshape(-1, 4)
        if not np.isfinite(pts).all():
            raise ValueError(f"{path}: non-finite coordinates")
        return pts.shape[0], pts.astype("<f4").tobytes()
    except ImportError:  # struct fallback, slower
        n = len(data) // 16
        vals = struct.unpack(f"<{4 * n}f", data)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{path}: non-finite coordinates")
        return n, data


def packed_scan(xyzi, max_error_m=0.01):
    """A CRNP blob (docs/FORMATS.md) of little-endian float32 x, y, z, intensity
    bytes: points on a grid whose step keeps every point within max_error_m,
    in the order given (any order decodes), zig-zag deltas as byte planes, zstd."""
    import zlib

    import numpy as np
    import zstandard

    pts = np.frombuffer(xyzi, dtype="<f4").reshape(-1, 4)
    xyz, inten = pts[:, :3], pts[:, 3]
    n = len(pts)
    lo = xyz.min(axis=0) if n else np.zeros(3, dtype="<f4")
    step = np.float32(2.0 * max_error_m / math.sqrt(3.0) * 0.98)
    # The grid index as the C++ encoder computes it: float32 offset, then double.
    q = np.floor((xyz - lo).astype(np.float64) / np.float64(step) + 0.5).astype(np.int64)
    if n and q.max() >= 2**31:
        raise ValueError("the scan spans too much for the packed form; crop far points")
    back = lo + q.astype(np.float32) * step  # float32, as the server decodes
    err = np.linalg.norm(back.astype(np.float64) - xyz.astype(np.float64), axis=1)
    if n and not (err <= max_error_m).all():
        raise ValueError("float32 cannot keep the error bound at these coordinates; send the sensor frame")
    d = np.diff(q, axis=0, prepend=np.zeros((1, 3), dtype=np.int64)).astype(np.int64) & 0xFFFFFFFF
    d = d.astype(np.uint32).view(np.int32).astype(np.int64)
    z = ((d << 1) ^ (d >> 31)) & 0xFFFFFFFF
    planes = [((z[:, a] >> (8 * b)) & 0xFF).astype(np.uint8).tobytes() for a in range(3) for b in range(4)]
    ilo, ihi = (float(inten.min()), float(inten.max())) if n else (0.0, 0.0)
    t = (inten - ilo) / (ihi - ilo) if ihi > ilo else np.zeros(n)
    planes.append(np.rint(np.clip(t, 0.0, 1.0) * 255.0).astype(np.uint8).tobytes())
    payload = zstandard.ZstdCompressor(level=1, write_content_size=True).compress(b"".join(planes)) if n else b""
    header = struct.pack("<4sHHIIIff3f2f", b"CRNP", 1, 1, n, len(payload), zlib.crc32(payload), max_error_m,
                         float(step), *[float(v) for v in lo], ilo, ihi)
    return header + payload


def image_size(data):
    """(width, height) of a PNG (IHDR) or JPEG (start-of-frame marker)."""
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return struct.unpack(">II", data[16:24])
    if data[:2] == b"\xff\xd8":
        i = 2
        while i + 9 < len(data) and data[i] == 0xFF:
            marker, length = data[i + 1], struct.unpack(">H", data[i + 2:i + 4])[0]
            if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
                h, w = struct.unpack(">HH", data[i + 5:i + 9])
                return w, h
            i += 2 + length
    raise ValueError("not a PNG or JPEG image (no size found)")


def camera_scan(path, fx, fy, cx, cy, top_k):
    with open(path, "rb") as f:
        data = f.read()
    w, h = image_size(data)
    image = cairn_pb2.CameraImage(
        camera_id="camera", encoding="png" if data[:4] == b"\x89PNG" else "jpeg", data=data,
        intrinsics=cairn_pb2.CameraIntrinsics(width_px=w, height_px=h, fx_px=fx, fy_px=fy, cx_px=cx, cy_px=cy))
    return cairn_pb2.Scan(sequence=1, top_k=top_k, images=[image]), f"{w}x{h} image, {len(data)} bytes"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server", default="127.0.0.1:50051", help="HOST:PORT of cairn-server")
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--scan", help="KITTI velodyne .bin scan to localize")
    what.add_argument("--image", help="JPEG or PNG camera image to localize (a camera-only query)")
    ap.add_argument("--fx", type=float, default=0.0, help="--image: focal length x, pixels")
    ap.add_argument("--fy", type=float, default=0.0, help="--image: focal length y, pixels")
    ap.add_argument("--cx", type=float, default=0.0, help="--image: principal point x, pixels")
    ap.add_argument("--cy", type=float, default=0.0, help="--image: principal point y, pixels")
    ap.add_argument("--packed", action="store_true", help="--scan: send it packed (CRNP, 1 cm) instead of raw")
    ap.add_argument("--top-k", type=int, default=0, help="candidates to return (0: server default)")
    ap.add_argument("--deadline-s", type=float, default=60.0, help="per call")
    ap.add_argument("--connect-timeout-s", type=float, default=10.0)
    ap.add_argument("--expect-top", default="", help="fail unless this submap id ranks first")
    args = ap.parse_args()

    channel = grpc.insecure_channel(
        args.server,
        options=[("grpc.max_send_message_length", 64 << 20), ("grpc.max_receive_message_length", 64 << 20)],
    )
    try:
        grpc.channel_ready_future(channel).result(timeout=args.connect_timeout_s)
    except grpc.FutureTimeoutError:
        print(f"cairn_example: server {args.server} unreachable", file=sys.stderr)
        return 3
    stub = cairn_pb2_grpc.MapServiceStub(channel)

    try:
        info = stub.GetMapInfo(cairn_pb2.GetMapInfoRequest(), timeout=args.deadline_s)
        print(f"map: {info.submap_count} committed submaps, {info.indexed_submaps} indexed, "
              f"{info.point_count} points, store {info.store_bytes} bytes")
        e = info.extent
        print(f"extent: x [{e.min_m.x:.1f}, {e.max_m.x:.1f}] y [{e.min_m.y:.1f}, {e.max_m.y:.1f}] m; "
              f"descriptors: {', '.join(info.descriptor_kinds)}")
        for s in info.sessions:
            print(f"session {s.id} ({s.name}, {s.sensor}): {cairn_pb2.SessionState.Name(s.state)}")

        if args.image:
            scan, desc = camera_scan(args.image, args.fx, args.fy, args.cx, args.cy, args.top_k)
        else:
            count, xyzi = read_kitti_bin(args.scan)
            if args.packed:
                blob = packed_scan(xyzi)
                desc = f"{count} points, packed {len(blob)} bytes"
                cloud = cairn_pb2.PointCloud(packed=cairn_pb2.PackedPoints(blob=blob))
            else:
                desc = f"{count} points"
                cloud = cairn_pb2.PointCloud(raw=cairn_pb2.RawPoints(point_count=count, xyzi_f32le=xyzi))
            scan = cairn_pb2.Scan(sequence=1, top_k=args.top_k, cloud=cloud)
        resp = stub.QueryPlace(cairn_pb2.QueryPlaceRequest(scan=scan), timeout=args.deadline_s)
    except grpc.RpcError as err:
        print(f"cairn_example: {err.code().name}: {err.details()}", file=sys.stderr)
        return 3 if err.code() in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED) else 1

    r = resp.result
    print(f"query {args.image or args.scan}: {desc}, {cairn_pb2.DescriptorKind.Name(r.descriptor_kind)}, "
          f"{len(r.candidates)} candidates, "
          f"{r.timing.server_total_ms:.1f} ms on the server")
    for c in r.candidates:
        print(f"  rank {c.rank} {c.submap_id} (session {c.session_id}) descriptor {c.descriptor_distance:.3f} "
              f"verification {c.verification_score:.3f} yaw {math.degrees(c.yaw_rad):.1f} deg")
    p = r.pose_prior
    if p.valid:
        t, q = p.pose.translation_m, p.pose.rotation
        yaw = math.degrees(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))
        print(f"pose prior vs {p.submap_id}: t = ({t.x:.3f}, {t.y:.3f}, {t.z:.3f}) m, yaw {yaw:.1f} deg, "
              f"fitness {p.fitness:.2f}, reliable {p.reliable}"
              + ("" if p.reliable else f" ({p.unreliable_reason})"))
    else:
        print("pose prior: none")
    top = r.candidates[0].submap_id if r.candidates else ""
    print(f"top {top}")
    if args.expect_top and top != args.expect_top:
        print(f"cairn_example: expected top {args.expect_top}, got {top or 'nothing'}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
