"""Survival against impact speed from a sweep, with pandas: a table, a text chart, and a PNG
when matplotlib is installed.

    python examples/survival_curve.py [RUNS]
"""
import sys

import pandas as pd

import fcr

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 300
df = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=runs)
hit = df[df.collided]
bins = pd.cut(hit.impact_speed_mps, [0.25 * i for i in range(2, 11)])
curve = hit.groupby(bins, observed=True).survived.agg(["mean", "size"])
for interval, (rate, n) in curve.iterrows():
    print(f"{interval!s:>13} m/s  {rate:6.1%}  {'#' * round(40 * rate):40s}  ({int(n)} runs)")
try:
    import matplotlib
    matplotlib.use("Agg")
    ax = curve["mean"].plot(marker="o", ylim=(0, 1.05), xlabel="impact speed (m/s)", ylabel="survival")
    ax.figure.savefig("survival_curve.png", bbox_inches="tight")
    print("wrote survival_curve.png")
except ImportError:
    pass
