#!/usr/bin/python3
"""Draws the figures of cairn-eval and bench_compression from their curve data.

  tools/plot_eval.py EVAL_OUT_DIR [--out PNG_DIR] [--threshold 25m] [--condition clean]
  tools/plot_eval.py --compression CURVES.json [--out PNG_DIR]

EVAL_OUT_DIR is a cairn-eval --out folder (or one <benchmark>-curves.json in
it). For each benchmark and variant (a '/' in its name becomes '-'):
  <benchmark>-<variant>-pr.png           precision-recall, one line per condition
  <benchmark>-<variant>-recall-at-n.png  Recall@N, one line per condition
  <benchmark>-<variant>-route.png        route map of --condition's query outcomes
and, with two or more variants, <benchmark>-pr.png and
<benchmark>-recall-at-n.png comparing them under --condition.
--compression draws bench_compression --curves output as <file stem>.png.
Every PNG written is printed, one path a line. PNG_DIR defaults to the
folder of the data. The file formats are documented in
tools/eval/report.h (CurvesToJson) and bench/bench_compression.cpp.

Runs with Debian's matplotlib: /usr/bin/python3 (scripts/setup.sh installs
python3-matplotlib).
"""
import argparse
import json
import math
import os
import re
import sys

EVAL_FORMAT = "cairn-eval-curves"
COMPRESSION_FORMAT = "cairn-compression-curves"
# Route-map colours: the ones the old C++ plots used, so figures look alike.
OUTCOME_STYLE = {  # outcome -> (colour, legend, draw order: later on top)
    "rejected": ("#969696", "rejected (no reliable prior)", 1),
    "wrong": ("#d62728", "wrong top-1", 2),
    "correct": ("#2ca02c", "correct top-1", 3),
}
DATABASE_COLOR = "#96c8f0"


class DataError(Exception):
    """Curve data that cannot be drawn; the message names file and key."""


def fail(msg):
    sys.exit("plot_eval.py: " + msg)


def load_pyplot():
    # Imported late so that --help and data errors need no matplotlib.
    try:
        import matplotlib
    except ImportError:
        fail("matplotlib is missing: install python3-matplotlib (scripts/setup.sh does) "
             "and run this with /usr/bin/python3")
    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt
    plt.rcParams.update({
        "font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11,
        "legend.fontsize": 9, "figure.dpi": 150, "savefig.dpi": 150,
        "axes.grid": True, "grid.alpha": 0.3,
    })
    return plt


# ------------------------------------------------------------------ reading

def need(obj, key, where):
    if not isinstance(obj, dict):
        raise DataError(f"{where} is not an object")
    if key not in obj:
        raise DataError(f'{where} lacks "{key}"')
    return obj[key]


def numbers(obj, key, where):
    """A list of numbers; JSON null (a NaN when written) becomes NaN."""
    values = need(obj, key, where)
    if not isinstance(values, list):
        raise DataError(f"{where}.{key} is not a list")
    out = []
    for i, v in enumerate(values):
        if v is None:
            out.append(math.nan)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(float(v))
        else:
            raise DataError(f"{where}.{key}[{i}] is not a number")
    return out


def columns(obj, keys, where):
    """Parallel numeric columns of one object, checked to be equally long."""
    cols = {k: numbers(obj, k, where) for k in keys}
    lengths = {len(c) for c in cols.values()}
    if len(lengths) > 1:
        raise DataError(f"{where}: columns {', '.join(keys)} differ in length")
    return cols


def read_json(path, fmt, writer):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    except json.JSONDecodeError as e:
        fail(f"{path} is not valid JSON (line {e.lineno}: {e.msg}); rerun {writer} to rewrite it")
    if not isinstance(data, dict) or data.get("format") != fmt:
        fail(f'{path} is not {writer} curve data (no "format": "{fmt}")')
    if data.get("version") != 1:
        fail(f"{path} has version {data.get('version')!r}; this script reads version 1 (update tools/plot_eval.py)")
    return data


def eval_curves(data, path):
    """The benchmark name, database points and curve entries, checked."""
    benchmark = need(data, "benchmark", path)
    database = columns(need(data, "database", path), ("x", "y"), path + ".database")
    entries = need(data, "curves", path)
    if not isinstance(entries, list):
        raise DataError(f"{path}.curves is not a list")
    out = []
    for i, e in enumerate(entries):
        where = f"{path}.curves[{i}]"
        queries = need(e, "queries", where)
        q = columns(queries, ("x", "y"), where + ".queries")
        outcome = need(queries, "outcome", where + ".queries")
        if not isinstance(outcome, list) or len(outcome) != len(q["x"]):
            raise DataError(f"{where}.queries.outcome is not a list as long as x")
        for k, o in enumerate(outcome):
            if o not in OUTCOME_STYLE:
                raise DataError(f"{where}.queries.outcome[{k}] is {o!r}, not one of {', '.join(OUTCOME_STYLE)}")
        out.append({
            "variant": str(need(e, "variant", where)),
            "threshold": str(need(e, "match_threshold", where)),
            "condition": str(need(e, "condition", where)),
            "pr": columns(need(e, "pr", where), ("threshold", "precision", "recall"), where + ".pr"),
            "rn": columns(need(e, "recall_at_n", where), ("n", "recall"), where + ".recall_at_n"),
            "queries": dict(q, outcome=outcome),
        })
    return str(benchmark), database, out


def unique(values):
    return list(dict.fromkeys(values))  # first-seen order


# ------------------------------------------------------------------ drawing

def file_part(name):
    """A variant or benchmark name as a file name part, as cairn-eval named the PNGs."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name.replace("/", "-"))


def pretty_threshold(name):
    m = re.fullmatch(r"(\d+(?:\.\d+)?)m", name)
    return f"{m.group(1)} m" if m else name


def max_f1(pr):
    best = 0.0
    for p, r in zip(pr["precision"], pr["recall"]):
        if p + r > 0:  # NaN compares false: skipped
            best = max(best, 2 * p * r / (p + r))
    return best


def save(plt, fig, path):
    fig.savefig(path)
    plt.close(fig)
    print(path)


def draw_pr(plt, lines, title, path):
    """lines: (label, pr columns). Recall on x, as the papers plot it."""
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    for label, pr in lines:
        if pr["recall"]:
            ax.plot(pr["recall"], pr["precision"], linewidth=1.8, label=f"{label} (max F1 {max_f1(pr):.3f})")
        else:
            ax.plot([], [], label=f"{label} (no queries)")
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision", title=title)
    ax.legend(loc="lower left")
    save(plt, fig, path)


def draw_recall_at_n(plt, lines, title, path):
    """lines: (label, Recall@N columns)."""
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    max_n = 1
    for label, rn in lines:
        if rn["n"]:
            max_n = max(max_n, int(max(rn["n"])))
            ax.plot(rn["n"], rn["recall"], marker="o", markersize=4, linewidth=1.5,
                    label=f"{label} (R@1 {rn['recall'][0]:.3f})")
        else:
            ax.plot([], [], label=f"{label} (no queries)")
    ax.set(xlim=(0.5, max_n + 0.5), ylim=(0, 1.02), xlabel="N (top-N retrieved submaps)",
           ylabel="Recall@N", title=title)
    ax.xaxis.set_major_locator(plt.MaxNLocator(integer=True))  # N is a count
    ax.legend(loc="lower right")
    save(plt, fig, path)


def draw_route(plt, database, queries, title, path):
    """Top-down map, equal scaling: database first, then outcomes, correct on top."""
    fig, ax = plt.subplots(figsize=(7, 7), constrained_layout=True)
    ax.scatter(database["x"], database["y"], s=6, color=DATABASE_COLOR, linewidths=0,
               label=f"database submaps ({len(database['x'])})", zorder=0)
    for outcome, (color, legend, order) in sorted(OUTCOME_STYLE.items(), key=lambda kv: kv[1][2]):
        idx = [i for i, o in enumerate(queries["outcome"]) if o == outcome]
        ax.scatter([queries["x"][i] for i in idx], [queries["y"][i] for i in idx], s=18, color=color,
                   edgecolors="white", linewidths=0.4, label=f"{legend} ({len(idx)})", zorder=order)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.legend(loc="best", markerscale=1.5)
    save(plt, fig, path)


def pick_condition(wanted, available, where):
    if wanted in available:
        return wanted
    print(f"plot_eval.py: {where} has no condition {wanted!r}; using {available[0]!r}", file=sys.stderr)
    return available[0]


def plot_benchmark(plt, path, out_dir, threshold, condition):
    try:
        benchmark, database, entries = eval_curves(read_json(path, EVAL_FORMAT, "cairn-eval"), path)
    except DataError as e:
        fail(f"{e} (rerun cairn-eval to rewrite the file)")
    chosen = [e for e in entries if e["threshold"] == threshold]
    if not chosen:
        have = ", ".join(unique(e["threshold"] for e in entries)) or "none"
        fail(f"{path} has no curves at --threshold {threshold} (it has: {have})")
    t = pretty_threshold(threshold)
    stem = os.path.join(out_dir, file_part(benchmark))
    variants = unique(e["variant"] for e in chosen)
    for v in variants:
        mine = [e for e in chosen if e["variant"] == v]
        name = f"{stem}-{file_part(v)}"
        draw_pr(plt, [(e["condition"], e["pr"]) for e in mine],
                f"{benchmark} {v}: precision-recall ({t})", name + "-pr.png")
        draw_recall_at_n(plt, [(e["condition"], e["rn"]) for e in mine],
                         f"{benchmark} {v}: Recall@N ({t})", name + "-recall-at-n.png")
        c = pick_condition(condition, unique(e["condition"] for e in mine), f"{path} variant {v}")
        route = next(e for e in mine if e["condition"] == c)
        draw_route(plt, database, route["queries"], f"{benchmark} {v}: query outcomes ({t}, {c})",
                   name + "-route.png")
    if len(variants) < 2:
        return
    c = pick_condition(condition, unique(e["condition"] for e in chosen), path)
    same = [e for e in chosen if e["condition"] == c]
    draw_pr(plt, [(e["variant"], e["pr"]) for e in same],
            f"{benchmark}: precision-recall ({t}, {c})", stem + "-pr.png")
    draw_recall_at_n(plt, [(e["variant"], e["rn"]) for e in same],
                     f"{benchmark}: Recall@N ({t}, {c})", stem + "-recall-at-n.png")


def plot_compression(plt, path, out_dir):
    data = read_json(path, COMPRESSION_FORMAT, "bench_compression --curves")
    try:
        sets = need(data, "sets", path)
        if not isinstance(sets, list) or not sets:
            raise DataError(f"{path}.sets is not a non-empty list")
        lines = []
        for i, s in enumerate(sets):
            where = f"{path}.sets[{i}]"
            series = need(s, "series", where)
            if not isinstance(series, list):
                raise DataError(f"{where}.series is not a list")
            for k, c in enumerate(series):
                cols = columns(c, ("bits_per_point", "chamfer_m"), f"{where}.series[{k}]")
                label = str(need(c, "label", f"{where}.series[{k}]"))
                lines.append((label if len(sets) == 1 else f"{need(s, 'name', where)}: {label}", cols))
        ref = need(data, "reference", path)
        ref_cols = columns(ref, ("bits_per_point", "chamfer_m"), path + ".reference")
        ref_label = str(need(ref, "label", path + ".reference"))
    except DataError as e:
        fail(f"{e} (rerun bench_compression --curves to rewrite the file)")
    fig, ax = plt.subplots(figsize=(8, 5.5), constrained_layout=True)
    for label, cols in lines:
        ax.plot(cols["bits_per_point"], cols["chamfer_m"], marker="o", markersize=4, linewidth=1.5, label=label)
    ax.plot(ref_cols["bits_per_point"], ref_cols["chamfer_m"], color="black", linestyle="--", marker="x",
            label=ref_label)
    ax.set_xscale("log", nonpositive="mask")  # rates span two decades
    ax.set_ylim(bottom=0)
    ax.set(xlabel="bits per point (log scale)", ylabel="symmetric Chamfer distance [m]",
           title="Geometry compression: Chamfer vs rate")
    ax.legend(loc="best")
    stem = os.path.splitext(os.path.basename(path))[0]
    save(plt, fig, os.path.join(out_dir, stem + ".png"))


# ------------------------------------------------------------------ main

def eval_files(target):
    if os.path.isfile(target):
        return [target]
    if not os.path.isdir(target):
        fail(f"{target} does not exist (give a cairn-eval --out folder)")
    found = sorted(os.path.join(target, n) for n in os.listdir(target) if n.endswith("-curves.json"))
    if not found:
        fail(f"no curve data in {target}: no <benchmark>-curves.json there (cairn-eval --out {target} writes it)")
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[1:]))
    ap.add_argument("eval_out", nargs="?", metavar="EVAL_OUT_DIR",
                    help="cairn-eval --out folder, or one <benchmark>-curves.json")
    ap.add_argument("--compression", metavar="FILE", help="bench_compression --curves JSON to plot")
    ap.add_argument("--out", metavar="PNG_DIR", help="folder for the PNGs (default: beside the data)")
    ap.add_argument("--threshold", default="25m", help="match threshold of the figures (default 25m)")
    ap.add_argument("--condition", default="clean",
                    help="condition of route maps and variant comparisons (default clean)")
    args = ap.parse_args()
    if not args.eval_out and not args.compression:
        ap.error("give EVAL_OUT_DIR, --compression FILE, or both")
    jobs = []  # (kind, data file, default output folder)
    if args.eval_out:
        for f in eval_files(args.eval_out):
            jobs.append(("eval", f, os.path.dirname(f) or "."))
    if args.compression:
        if not os.path.isfile(args.compression):
            fail(f"--compression {args.compression} does not exist (write it with bench_compression --curves)")
        jobs.append(("compression", args.compression, os.path.dirname(args.compression) or "."))
    plt = load_pyplot()
    for kind, path, default_out in jobs:
        out_dir = args.out or default_out
        os.makedirs(out_dir, exist_ok=True)
        if kind == "eval":
            plot_benchmark(plt, path, out_dir, args.threshold, args.condition)
        else:
            plot_compression(plt, path, out_dir)


if __name__ == "__main__":
    main()
