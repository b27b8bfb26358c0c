#!/usr/bin/env python3
"""Calibrate the 90 % interval spreads of `[best]` (src/agent/core/best_stage.rs) from
`daf accuracy --per-vehicle FILE.csv` of the tuning seed:

    target/release/daf accuracy --seed 1 --vehicles 8 --per-vehicle target/accuracy-seed1.csv
    python3 scripts/calibrate-intervals.py target/accuracy-seed1.csv

Per estimator, |error| is regressed on |DAF_est - 1| (least squares, c0 + c1*x, c0 > 0),
then scaled so that exactly 90 % of the tuning vehicles fall inside
est +- 1.645*(s0 + s1*|est - 1|). Standard library only.
"""
import csv
import sys
from collections import defaultdict

Z90 = 1.645


def fit(pairs):
    n = len(pairs)
    xs = [x for x, _ in pairs]
    ys = [y for _, y in pairs]
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    c1 = sum((x - mx) * (y - my) for x, y in pairs) / sxx if sxx > 0 else 0.0
    c1 = max(c1, 0.0)
    c0 = max(my - c1 * mx, 1e-3)
    ratios = sorted(y / (Z90 * (c0 + c1 * x)) for x, y in pairs)
    k = ratios[min(n - 1, int(0.9 * n))]
    return k * c0, k * c1


def main(path):
    by = defaultdict(list)
    for r in csv.DictReader(open(path)):
        if not r["daf_est"]:
            continue
        est, truth = float(r["daf_est"]), float(r["daf_truth"])
        by[(r["estimator"], r["records"])].append((abs(est - 1.0), abs(est - truth)))
    for (est, rec), pairs in sorted(by.items()):
        s0, s1 = fit(pairs)
        print(f"{est:<40} {rec:<5} n={len(pairs):>5}  s0 = {s0:.4f}  s1 = {s1:.4f}")


if __name__ == "__main__":
    main(sys.argv[1])
