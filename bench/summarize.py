#!/usr/bin/env python3
"""Medians per (scene, parameter) of a benchmark CSV, with time and error as ratios
against the smallest parameter of the same scene (the baseline of the same run), and
the fitted log-log slope of error against the parameter."""
import csv, math, statistics, sys
from collections import defaultdict

path, param = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(path)))
groups = defaultdict(list)
for r in rows:
    groups[(r["scene"], float(r[param]))].append(r)
scenes = sorted({s for s, _ in groups})
for scene in scenes:
    keys = sorted(p for s, p in groups if s == scene)
    med = {p: {k: statistics.median(float(r[k]) for r in groups[(scene, p)])
               for k in ("seconds", "peak_memory_mib", "relative_rmse", "relative_mean_difference")} for p in keys}
    base = med[keys[0]]
    print(f"{scene}: medians of {len(groups[(scene, keys[0])])} runs; ratios against {param}={keys[0]:g}")
    print(f"  {param:>8} {'seconds':>9} {'t/t0':>7} {'rel RMSE':>9} {'e/e0':>7} {'mean diff':>10} {'peak MiB':>9}")
    for p in keys:
        m = med[p]
        print(f"  {p:>8g} {m['seconds']:>9.3f} {m['seconds'] / base['seconds']:>7.2f} {m['relative_rmse']:>9.4f} "
              f"{m['relative_rmse'] / base['relative_rmse']:>7.3f} {m['relative_mean_difference']:>+10.4f} "
              f"{m['peak_memory_mib']:>9.1f}")
    xs = [math.log(p) for p in keys]
    ys = [math.log(med[p]["relative_rmse"]) for p in keys]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    print(f"  log-log slope of RMSE against {param}: {slope:.3f}")
