#!/usr/bin/python3
"""Summarizes a scripts/fault-test.sh run: per fault, the status codes the
clients saw from the fault's start to the end of its watch window, the
seconds from the fault's end until each RPC succeeded again for good, the
Localize latency during the fault, and the acknowledged submaps lost.
Writes OUT/fault-report.json and OUT/fault-timeline.png; exit status 1 when
a submap was lost or an RPC had not recovered by the end of its window.

  fault_report.py OUT_DIR [--streams BEFORE,DURING,AFTER]
"""
import argparse
import csv
import json
import os
import statistics
import sys
from collections import Counter, defaultdict


def read_events(path):
    out = []
    if not os.path.exists(path):
        return out
    with open(path) as f:
        for row in csv.reader(f):
            if len(row) >= 4:
                out.append((int(row[0]), row[1], row[2], float(row[3])))
    return out


def analyse(name, start, end, window, events):
    if window < 0:
        return {"fault": name, "skipped": True, "recovered": True, "codes": {}, "recovery_s": {},
                "slowest_ok_ms": {}, "fault_s": 0, "window_s": 0, "localize_ok": 0, "localize_p50_ms": None}
    span = [e for e in events if start <= e[0] <= end + window]
    codes = defaultdict(Counter)
    for t, rpc, code, _ in span:
        codes[rpc][code] += 1
    recovery = {}
    recovered = True
    for rpc in sorted(codes):
        mine = [e for e in span if e[1] == rpc]
        bad = [e for e in mine if e[2] != "OK"]
        if not bad:
            recovery[rpc] = 0.0  # unaffected
            continue
        last_bad = max(e[0] for e in bad)
        good_after = [e[0] for e in mine if e[2] == "OK" and e[0] > last_bad]
        if good_after:
            recovery[rpc] = max(0.0, (min(good_after) - end) / 1000.0)
        else:
            recovery[rpc] = None
            recovered = False
    loc = [e[3] for e in events if e[1] == "Localize" and e[2] == "OK" and start <= e[0] <= end]
    slowest = {}
    for t, rpc, code, ms in span:
        if code == "OK":
            slowest[rpc] = max(slowest.get(rpc, 0.0), ms)
    return {
        "fault": name,
        "fault_s": round((end - start) / 1000.0, 1),
        "window_s": round(window / 1000.0, 1),
        "codes": {rpc: dict(c) for rpc, c in codes.items()},
        "recovery_s": recovery,
        "recovered": recovered,
        "slowest_ok_ms": {rpc: round(ms, 1) for rpc, ms in slowest.items()},
        "localize_ok": len(loc),
        "localize_p50_ms": round(statistics.median(loc), 1) if loc else None,
    }


def plot(out, phases, events, disk_events):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=False)
    for ax, evs, title in ((axes[0], events, "PostgreSQL server"), (axes[1], disk_events, "SQLite server (disk full)")):
        if not evs:
            continue
        t0 = evs[0][0]
        for rpc, color in (("Localize", "tab:blue"), ("IngestSubmaps(4)", "tab:green")):
            ok = [((e[0] - t0) / 1000.0, e[3]) for e in evs if e[1] == rpc and e[2] == "OK"]
            bad = [(e[0] - t0) / 1000.0 for e in evs if e[1] == rpc and e[2] != "OK"]
            if ok:
                ax.scatter([x for x, _ in ok], [y for _, y in ok], s=3, color=color, label=f"{rpc} OK (ms)")
            if bad:
                ax.scatter(bad, [1] * len(bad), s=12, marker="x", color="tab:red" if rpc == "Localize" else "tab:orange",
                           label=f"{rpc} failed")
        for name, start, end, _ in phases:
            if name == "baseline":
                continue
            if (ax is axes[1]) != (name == "disk_full"):
                continue
            ax.axvspan((start - t0) / 1000.0, (end - t0) / 1000.0, color="grey", alpha=0.2)
            ax.text((start - t0) / 1000.0, ax.get_ylim()[1] if ax.get_ylim()[1] > 1 else 1, name, fontsize=8,
                    va="top")
        ax.set_yscale("log")
        ax.set_ylabel("latency ms")
        ax.set_title(title)
        ax.legend(fontsize=7, loc="upper right")
    axes[1].set_xlabel("seconds since the load started")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fault-timeline.png"), dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--streams", default="")
    ap.add_argument("--require-all", action="store_true", help="a skipped fault fails the run")
    args = ap.parse_args()
    events = read_events(os.path.join(args.out, "events.csv"))
    disk_events = read_events(os.path.join(args.out, "events-disk.csv"))
    phases = []
    with open(os.path.join(args.out, "phases.csv")) as f:
        for row in csv.DictReader(f):
            phases.append((row["name"], int(row["start_ms"]), int(row["end_ms"]), int(row["window_ms"])))
    results = []
    for name, start, end, window in phases:
        results.append(analyse(name, start, end, window, disk_events if name == "disk_full" else events))
    with open(os.path.join(args.out, "lost.txt")) as f:
        lost = [l.strip() for l in f if l.strip()]
    acked = 0
    for n in ("acked-all.txt", "acked-disk-all.txt"):
        p = os.path.join(args.out, n)
        if os.path.exists(p):
            with open(p) as f:
                acked += sum(1 for l in f if l.strip())
    streams = [int(x) if x.strip().lstrip("-").isdigit() else None for x in args.streams.split(",")] if args.streams else []
    report = {"faults": results, "acked_submaps": acked, "lost_submaps": len(lost), "lost_ids": lost[:20],
              "open_streams_before_during_after_vanishing": streams}
    ok = not lost and all(r["recovered"] for r in results)
    skipped = [r["fault"] for r in results if r.get("skipped")]
    report["skipped_faults"] = skipped
    if args.require_all and skipped:
        ok = False
    if len(streams) == 3 and None not in streams:
        # Every stream of the SIGKILLed process is released (the main load's
        # own stream count moves by its mappers' ingest streams).
        report["vanished_streams_released"] = streams[2] <= streams[0] + 4 and streams[1] > streams[0]
        ok = ok and report["vanished_streams_released"]
    report["passed"] = ok
    with open(os.path.join(args.out, "fault-report.json"), "w") as f:
        json.dump(report, f, indent=1)
    print("| fault | s | status codes seen (fault + window), by RPC | recovery s after the fault ended | "
          "slowest OK call s | Localize OK / p50 ms during |")
    print("|---|---|---|---|---|---|")
    for r in results:
        if r.get("skipped"):
            print(f"| {r['fault']} | SKIPPED (this machine cannot make the fault) | | | | |")
            continue
        codes = "; ".join(f"{rpc}: " + ", ".join(f"{c} {n}" for c, n in sorted(cs.items())) for rpc, cs in
                          sorted(r["codes"].items()))
        rec = ", ".join(f"{rpc} {'NOT RECOVERED' if v is None else ('-' if v == 0 else f'{v:.1f}')}"
                        for rpc, v in sorted(r["recovery_s"].items()))
        p50 = r["localize_p50_ms"]
        slow = ", ".join(f"{rpc} {ms / 1000:.1f}" for rpc, ms in sorted(r["slowest_ok_ms"].items()))
        print(f"| {r['fault']} | {r['fault_s']} | {codes} | {rec} | {slow} | {r['localize_ok']} / "
              f"{'-' if p50 is None else p50} |")
    if streams:
        print(f"open streams around the vanishing clients: before {streams[0]}, during {streams[1]}, after {streams[2]}")
    print(f"acknowledged submaps: {acked}; lost: {len(lost)}")
    if skipped:
        print("skipped faults: " + ", ".join(skipped))
    plot(args.out, phases, events, disk_events)
    print("fault-test: " + ("PASSED" if ok else "FAILED") + f" (report {os.path.join(args.out, 'fault-report.json')})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
