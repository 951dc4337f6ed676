#!/usr/bin/python3
"""ctest for cairn_example.py: starts the real cairn-server on a free
loopback port with a temporary store, ingests the KITTI 08 scan 000720 at
the map origin plus a mirrored decoy 500 m away with the C++ `cairn` CLI,
then runs the Python example client with scan 001500 (the loop closure of
000720) and checks that it ranks kitti/000000 first with a pose prior
~2.6 m from the origin (the documented geometry of the pair), sent raw and
packed by the example's own encoder.

usage: test_example.py SERVER_BIN CLI_BIN DATA_DIR EXAMPLE_PY
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np


def main():
    server_bin, cli_bin, data, example = sys.argv[1:5]
    pair = os.path.join(data, "kitti08_loop_pair")
    if not os.path.exists(os.path.join(pair, "000720.bin")):
        print(f"no {pair}/000720.bin: skipped")
        if os.environ.get("CAIRN_REQUIRE_DATA") == "1":
            print("CAIRN_REQUIRE_DATA=1: failing")
            return 1
        return 77  # ctest: skipped
    tmp = tempfile.mkdtemp(prefix="cairn-pytest-")
    server = None
    try:
        port_file = os.path.join(tmp, "port")
        server = subprocess.Popen([server_bin, "--listen", "127.0.0.1:0", "--store", os.path.join(tmp, "map.db"),
                                   "--port-file", port_file, "--log-level", "warn", "--shutdown-grace-s", "2"])
        port = 0
        until = time.time() + 30
        while time.time() < until and not port:
            if server.poll() is not None:
                raise SystemExit(f"cairn-server exited early with {server.returncode}")
            try:
                with open(port_file) as f:
                    port = int(f.read().strip() or 0)
            except (OSError, ValueError):
                pass
            time.sleep(0.02)
        if not port:
            raise SystemExit("cairn-server reported no port in 30 s")
        target = f"127.0.0.1:{port}"

        # KITTI layout: the real scan at the identity, its mirror image 500 m away.
        kitti = os.path.join(tmp, "map")
        os.makedirs(os.path.join(kitti, "velodyne"))
        shutil.copy(os.path.join(pair, "000720.bin"), os.path.join(kitti, "velodyne", "000000.bin"))
        mirror = np.fromfile(os.path.join(pair, "000720.bin"), dtype="<f4").reshape(-1, 4).copy()
        mirror[:, 1] *= -1
        mirror.tofile(os.path.join(kitti, "velodyne", "000001.bin"))
        with open(os.path.join(kitti, "poses.txt"), "w") as f:
            f.write("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 500 0 1 0 0 0 0 1 0\n")
        ingest = subprocess.run([cli_bin, "--server", target, "ingest", kitti, "--session", "kitti",
                                 "--sensor", "HDL-64E"], capture_output=True, text=True, timeout=120)
        print(ingest.stdout + ingest.stderr)
        if ingest.returncode != 0:
            raise SystemExit(f"cairn ingest failed with {ingest.returncode}")

        run = subprocess.run([sys.executable, example, "--server", target, "--scan", os.path.join(pair, "001500.bin"),
                              "--expect-top", "kitti/000000"], capture_output=True, text=True, timeout=120)
        print(run.stdout + run.stderr)
        failures = []
        if run.returncode != 0:
            failures.append(f"cairn_example.py exited with {run.returncode}")
        if not re.search(r"map: 2 committed submaps, 2 indexed", run.stdout):
            failures.append("GetMapInfo does not report the 2 ingested submaps")
        if "session kitti (kitti, HDL-64E): SESSION_STATE_COMMITTED" not in run.stdout:
            failures.append("GetMapInfo does not list the committed session")
        m = re.search(r"pose prior vs kitti/000000: t = \(([-\d.]+), ([-\d.]+), ([-\d.]+)\) m", run.stdout)
        if not m:
            failures.append("no pose prior against kitti/000000")
        else:
            dist = (float(m.group(1)) ** 2 + float(m.group(2)) ** 2) ** 0.5
            if abs(dist - 2.6) > 0.5:
                failures.append(f"pose prior {dist:.2f} m from the origin, expected ~2.6 m")
        if not re.search(r"^  rank 1 kitti/000001", run.stdout, re.M):
            failures.append("the decoy is not ranked second")
        # The same scan packed by the example's own encoder (docs/FORMATS.md):
        # the server decodes it to the same answer.
        packed = subprocess.run([sys.executable, example, "--server", target, "--scan",
                                 os.path.join(pair, "001500.bin"), "--packed", "--expect-top", "kitti/000000"],
                                capture_output=True, text=True, timeout=120)
        print(packed.stdout + packed.stderr)
        if packed.returncode != 0:
            failures.append(f"cairn_example.py --packed exited with {packed.returncode}")
        size = re.search(r"126\d+ points, packed (\d+) bytes", packed.stdout)
        if not size or not 0 < int(size.group(1)) < 126458 * 16 // 4:
            failures.append("the packed scan is missing or not 4x smaller than raw float32")
        mp = re.search(r"pose prior vs kitti/000000: t = \(([-\d.]+), ([-\d.]+), ([-\d.]+)\) m", packed.stdout)
        if not mp or not m:
            failures.append("no pose prior against kitti/000000 for the packed scan")
        elif max(abs(float(mp.group(k)) - float(m.group(k))) for k in (1, 2, 3)) > 0.1:
            failures.append("the packed scan's pose prior differs from the raw scan's by more than 0.1 m")
        # The exit code for an unreachable server.
        bad = subprocess.run([sys.executable, example, "--server", "127.0.0.1:1", "--scan",
                              os.path.join(pair, "001500.bin"), "--connect-timeout-s", "1"], capture_output=True, text=True, timeout=60)
        if bad.returncode != 3:
            failures.append(f"unreachable server gave exit code {bad.returncode}, expected 3")
        for f in failures:
            print("FAIL:", f)
        return 1 if failures else 0
    finally:
        if server and server.poll() is None:
            server.send_signal(signal.SIGTERM)
            try:
                server.wait(15)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
