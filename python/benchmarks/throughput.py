"""Sweep throughput against crazyflow, every figure from this one run on this machine.

World-steps per second: one vehicle's world advanced one physics step. For fcr, a sweep of
`scenarios/sweep_cf_pole.toml` (a Crazyflie flown at a pole: contacts, IMU and mocap noise, the
radio link, the flight and recovery stack, 1 kHz) with `--jobs` workers, its world-steps summed
from the rows it wrote (flight time x physics rate). For crazyflow 0.4.0, `Sim(n_worlds=64)` on the
CPU stepped 1000 steps per call (500 Hz, its default; JAX uses every core; dynamics only: no
sensors, no contact response). The measurements alternate over `--repeat` rounds; each is
printed as the median and the range of its rounds (the machine's speed drifts between them).

    python python/benchmarks/throughput.py [--crazyflow PYTHON] [--fcr target/release/fcr]
        [--before OLD_FCR] [--runs 1000] [--jobs 2]

`--before` times another `fcr` binary on the same sweep (a before/after comparison), reading the
scenario and vehicle files of `--before-dir` (its own checkout) when given.
Needs only the standard library; crazyflow runs in its own interpreter.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

SCENARIO = "scenarios/sweep_cf_pole.toml"
PHYSICS_HZ = 1000.0  # the scenario's physics rate (the default)

CRAZYFLOW = r"""
import json, sys, time
import jax
from crazyflow.sim import Sim
n_worlds, steps, repeat = (int(a) for a in sys.argv[1:4])
sim = Sim(n_worlds=n_worlds, device="cpu")
sim.reset()
sim.step(steps)  # compile
jax.block_until_ready(sim.data.states.pos)
best = float("inf")
for _ in range(repeat):
    t0 = time.perf_counter()
    sim.step(steps)
    jax.block_until_ready(sim.data.states.pos)
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"world_steps_per_s": n_worlds * steps / best, "freq_hz": sim.freq}))
"""


def fcr_sweep(binary: str, runs: int, jobs: int, cwd: str | None = None) -> float:
    """World-steps per second of one sweep (run in `cwd`: a checkout whose files it reads)."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "sweep")
        t0 = time.perf_counter()
        p = subprocess.run(
            [binary, "sweep", SCENARIO, "--runs", str(runs), "--jobs", str(jobs), "--out", out],
            capture_output=True,
            text=True,
            cwd=cwd,
        )
        seconds = time.perf_counter() - t0
        if p.returncode != 0:
            sys.exit(f"{binary} sweep failed ({p.returncode}): {p.stderr.strip()[-500:]}")
        with open(os.path.join(out, "runs.csv"), newline="") as f:
            steps = sum(round(float(r["flight_time_s"]) * PHYSICS_HZ) for r in csv.DictReader(f))
    return steps / seconds


def crazyflow(python: str, repeat: int) -> dict:
    p = subprocess.run(
        [python, "-c", CRAZYFLOW, "64", "1000", str(repeat)], capture_output=True, text=True
    )
    if p.returncode != 0:
        sys.exit(f"crazyflow failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fcr", default="target/release/fcr", help="the fcr binary")
    ap.add_argument("--before", help="another fcr binary to time on the same sweep")
    ap.add_argument("--before-dir", help="the checkout the --before binary reads its files from (default: here)")
    ap.add_argument("--crazyflow", metavar="PYTHON", help="an interpreter with crazyflow 0.4.0")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    if a.repeat < 1 or a.runs < 1 or a.jobs < 1:
        sys.exit(f"--repeat, --runs and --jobs: expected whole numbers >= 1, got {a.repeat}, {a.runs}, {a.jobs}")
    a.fcr = os.path.abspath(a.fcr)
    if not os.path.exists(a.fcr):
        sys.exit(f"{a.fcr}: no such binary (cargo build --release)")
    got = {"fcr": [], "before": [], "crazyflow": []}
    freq = None
    for _ in range(a.repeat):
        got["fcr"].append(fcr_sweep(a.fcr, a.runs, a.jobs))
        if a.before:
            got["before"].append(fcr_sweep(os.path.abspath(a.before), a.runs, a.jobs, a.before_dir))
        if a.crazyflow:
            cf = crazyflow(a.crazyflow, 3)
            got["crazyflow"].append(cf["world_steps_per_s"])
            freq = cf["freq_hz"]

    def figure(xs: list[float]) -> str:
        """Median, and the range of the rounds (M world-steps/s)."""
        return (f"{statistics.median(xs) / 1e6:6.2f} M world-steps/s"
                f" (rounds {min(xs) / 1e6:.2f}-{max(xs) / 1e6:.2f})")

    def ratio(x: str, y: str) -> str:
        """x over y: of the medians, and of the best rounds."""
        mx, my = statistics.median(got[x]), statistics.median(got[y])
        return f"{mx / my:.2f} of the medians, {max(got[x]) / max(got[y]):.2f} of the best rounds"

    print(f"machine: {os.cpu_count()} cores; {a.repeat} interleaved rounds, median and range"
          " (crazyflow: each round the best of 3 calls after its compile)")
    print(f"fcr sweep, {a.runs} runs of sweep_cf_pole, {a.jobs} jobs   {figure(got['fcr'])}")
    if a.before:
        print(f"the same with {a.before}   {figure(got['before'])}  (now/before {ratio('fcr', 'before')})")
    if a.crazyflow:
        print(f"crazyflow 0.4.0, 64 worlds, CPU, {freq} Hz   {figure(got['crazyflow'])}")
        print(f"fcr / crazyflow   {ratio('fcr', 'crazyflow')}")

if __name__ == "__main__":
    main()
