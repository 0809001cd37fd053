#!/usr/bin/env python3
"""prsm's Sobol' indices against SALib's on the same samples and outputs (not run in CI).

Reads a run directory of a `mode = "sobol"` sweep after `prsm sensitivity DIR`: the outputs of
instances.csv (ordered by instance id, which is the design row order SALib's saltelli sampler
uses: A, A_B^(1..k), [B_A^(1..k)], B per base point), the factor names from sensitivity.csv, and
prsm's indices from sensitivity.csv. Runs SALib's `sobol.analyze` on each cell's outputs per
metric and prints both (S2 too when the run has second_order and sensitivity_s2.csv), with the
largest difference; exits 1 when any point estimate differs
by more than 1e-6. (The bootstrap intervals are not compared: the two draw different resamples.)

    python3 -m venv venv && venv/bin/pip install SALib
    prsm run spec.toml --out runs/s && prsm sensitivity runs/s
    venv/bin/python benches/salib_compare.py runs/s
"""

import csv
import json
import math
import sys
from collections import defaultdict

import numpy as np
from SALib.analyze import sobol

TOLERANCE = 1e-6


def main(run_dir):
    with open(f"{run_dir}/manifest.json") as f:
        manifest = json.load(f)
    if manifest["mode"] != "sobol":
        sys.exit(f"{run_dir} is a {manifest['mode']} run, not sobol")
    rows_per_cell = manifest["samples"]
    second_order = bool(manifest["sweep"].get("second_order", False))
    grid_axes = [a["key"] for a in manifest["axes"] if a["kind"] == "grid"]

    prsm = defaultdict(dict)  # (cell key, metric) -> factor -> (S1, ST)
    factors = []
    with open(f"{run_dir}/sensitivity.csv") as f:
        for r in csv.DictReader(f):
            key = (tuple(r[a] for a in grid_axes), r["metric"])
            prsm[key][r["factor"]] = (float(r["S1"]), float(r["ST"]))
            if r["factor"] not in factors:
                factors.append(r["factor"])
    metrics = sorted({m for _, m in prsm})
    pairs = {}  # (cell key, metric, factor_i, factor_j) -> S2
    if second_order:
        try:
            with open(f"{run_dir}/sensitivity_s2.csv") as f:
                for r in csv.DictReader(f):
                    key = tuple(r[a] for a in grid_axes)
                    pairs[(key, r["metric"], r["factor_i"], r["factor_j"])] = float(r["S2"])
        except FileNotFoundError:
            pass  # `prsm sensitivity` ran without --second-order: S1 and ST only

    outputs = defaultdict(lambda: defaultdict(dict))  # metric -> cell -> row -> y
    keys = {}
    with open(f"{run_dir}/instances.csv") as f:
        for r in csv.DictReader(f):
            i = int(r["instance"])
            cell, row = divmod(i, rows_per_cell)
            keys[cell] = tuple(r[a] for a in grid_axes)
            ok = r["status"] in ("ok", "step_limited")
            for m in metrics:
                outputs[m][cell][row] = float(r[m]) if ok else math.nan

    problem = {
        "num_vars": len(factors),
        "names": factors,
        "bounds": [[0.0, 1.0]] * len(factors),
    }
    worst = 0.0
    print("| cell | metric | factor | S1 prsm | S1 SALib | ST prsm | ST SALib | max abs diff |")
    print("|---|---|---|---|---|---|---|---|")
    for m in metrics:
        for cell, ys in sorted(outputs[m].items()):
            y = np.array([ys[r] for r in range(rows_per_cell)])
            if not np.isfinite(y).all():
                print(f"cell {cell} {m}: has unusable rows; SALib cannot drop them, skipped")
                continue
            s = sobol.analyze(
                problem, y, calc_second_order=second_order, num_resamples=10, seed=1
            )
            ours = prsm[(keys[cell], m)]
            for i, name in enumerate(factors):
                p1, pt = ours[name]
                d = max(abs(p1 - s["S1"][i]), abs(pt - s["ST"][i]))
                worst = max(worst, d)
                label = ", ".join(f"{a}={v}" for a, v in zip(grid_axes, keys[cell])) or "-"
                print(
                    f"| {label} | {m} | {name} | {p1:.9f} | {s['S1'][i]:.9f} | "
                    f"{pt:.9f} | {s['ST'][i]:.9f} | {d:.1e} |"
                )
            for (key, metric, fi, fj), p2 in pairs.items():
                if key != keys[cell] or metric != m:
                    continue
                i, j = factors.index(fi), factors.index(fj)
                d = abs(p2 - s["S2"][i][j])
                worst = max(worst, d)
                print(f"| S2 | {m} | {fi} x {fj} | {p2:.9f} | {s['S2'][i][j]:.9f} | | | {d:.1e} |")
    print(f"\nlargest difference: {worst:.2e} (tolerance {TOLERANCE:.0e})")
    return 0 if worst <= TOLERANCE else 1


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1]))
