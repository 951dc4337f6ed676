#!/usr/bin/env python3
"""The suite's tables from cairn-eval's reports (scripts/eval-suite.sh).

  suite_report.py OUTDIR [--suite NAME] COMBINATION...

Reads OUTDIR/<combination>.json for each combination and prints each one's
Recall@1 table, then every row's mean and worst (with the combination that
was worst), the pose-prior honesty per row, and whether verification lowered
Recall@1 anywhere. Writes OUTDIR/suite.json and draws OUTDIR/suite.png.
"""
import argparse
import json
import math
import os
import sys

METRICS = ("recall_at_1", "reliable_ratio", "reliable_wrong_ratio", "nees_within_bound")


def fmt(x):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def load(out, name):
    path = os.path.join(out, f"{name}.json")
    try:
        with open(path) as f:
            reports = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"suite_report.py: cannot read {path}: {e} (did cairn-eval finish for {name}?)")
    rows = {}
    for r in reports:
        row = f"{r['descriptor']} / {r['rerank']}"
        rows[row] = {"queries": r["queries"], "database_size": r["database_size"],
                     "results": {t: {c: {m: v.get(m) for m in METRICS} for c, v in conds.items()}
                                 for t, conds in r["results"].items()}}
    return rows


def finite(xs):
    return [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--suite", default="benchmark")
    p.add_argument("combinations", nargs="+")
    a = p.parse_args()
    data = {n: load(a.out, n) for n in a.combinations}
    first = data[a.combinations[0]]
    rows = list(first)
    conditions = list(first[rows[0]]["results"]["25m"])

    print(f"# Suite: {a.suite}, {len(a.combinations)} combinations (Recall@1 at 25 m)\n")
    for n in a.combinations:
        r0 = data[n][rows[0]]
        print(f"## {n}: {r0['database_size']} submaps, {r0['queries']} queries\n")
        print("| descriptor / rerank | " + " | ".join(conditions) + " |")
        print("|---|" + "---|" * len(conditions))
        for row in rows:
            res = data[n].get(row, {}).get("results", {}).get("25m", {})
            print(f"| {row} | " + " | ".join(fmt(res.get(c, {}).get("recall_at_1")) for c in conditions) + " |")
        print()

    summary = {"suite": a.suite, "combinations": a.combinations, "conditions": conditions, "rows": {}}
    print("## Mean and worst over the combinations (Recall@1 at 25 m)\n")
    print("| descriptor / rerank | " + " | ".join(f"{c} mean | {c} worst" for c in conditions) + " |")
    print("|---|" + "---|---|" * len(conditions))
    for row in rows:
        cells, srow = [], {}
        for c in conditions:
            vals = {n: data[n][row]["results"]["25m"][c]["recall_at_1"] for n in a.combinations if row in data[n]}
            got = {n: v for n, v in vals.items() if v is not None}
            mean = sum(got.values()) / len(got) if got else None
            worst = min(got, key=got.get) if got else None
            srow[c] = {"mean": mean, "worst": got.get(worst), "worst_combination": worst, "per_combination": vals}
            cells += [fmt(mean), f"{fmt(got.get(worst))} ({worst})" if worst else "-"]
        summary["rows"][row] = srow
        print(f"| {row} | " + " | ".join(cells) + " |")
    print()

    print("## Pose priors over the combinations (all conditions)\n")
    print("| descriptor / rerank | reliable mean | reliable wrong (>1 m or 5 deg) worst | NEES within worst |")
    print("|---|---|---|---|")
    for row in rows:
        rel, wrong, nees = [], [], []
        for n in a.combinations:
            for c in conditions:
                m = data[n].get(row, {}).get("results", {}).get("25m", {}).get(c, {})
                rel.append(m.get("reliable_ratio"))
                wrong.append(m.get("reliable_wrong_ratio"))
                nees.append(m.get("nees_within_bound"))
        rel, wrong, nees = finite(rel), finite(wrong), finite(nees)
        print(f"| {row} | {fmt(sum(rel) / len(rel) if rel else None)} | {fmt(max(wrong) if wrong else None)} | "
              f"{fmt(min(nees) if nees else None)} |")
    print()

    # Verification must never lower Recall@1 against the same descriptor without it.
    lowered = []
    for row in rows:
        desc, rerank = row.split(" / ")
        if rerank == "none":
            continue
        base = f"{desc} / none"
        if base not in first:
            continue
        for n in a.combinations:
            for t in ("25m", "4m"):
                for c in conditions:
                    v = data[n][row]["results"].get(t, {}).get(c, {}).get("recall_at_1")
                    b = data[n][base]["results"].get(t, {}).get(c, {}).get("recall_at_1")
                    if v is not None and b is not None and v < b - 1e-9:
                        lowered.append((row, n, t, c, b, v))
    summary["verification_lowered"] = [
        {"row": r, "combination": n, "threshold": t, "condition": c, "without": b, "with": v}
        for r, n, t, c, b, v in lowered]
    if lowered:
        print(f"Verification lowered Recall@1 in {len(lowered)} cells:\n")
        for r, n, t, c, b, v in lowered:
            print(f"- {r}, {n}, {c} at {t}: {fmt(b)} -> {fmt(v)}")
    else:
        print("Verification lowered Recall@1 in no combination, condition or threshold.")

    with open(os.path.join(a.out, "suite.json"), "w") as f:
        json.dump(summary, f, indent=1)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("suite_report.py: matplotlib missing, no figure", file=sys.stderr)
        return
    fig, axes = plt.subplots(1, len(conditions), figsize=(4.5 * len(conditions), 4), sharey=True, squeeze=False)
    width = 0.8 / len(rows)
    for ax, c in zip(axes[0], conditions):
        for k, row in enumerate(rows):
            ys = [data[n].get(row, {}).get("results", {}).get("25m", {}).get(c, {}).get("recall_at_1") or 0
                  for n in a.combinations]
            ax.bar([i + k * width for i in range(len(a.combinations))], ys, width, label=row)
        ax.set_xticks([i + 0.4 - width / 2 for i in range(len(a.combinations))])
        ax.set_xticklabels([n.split("-")[0] for n in a.combinations])
        ax.set_title(c)
        ax.set_ylim(0.4, 1.0)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("Recall@1 at 25 m")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{a.suite} suite")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "suite.png"), dpi=110)


if __name__ == "__main__":
    main()
