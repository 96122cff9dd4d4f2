"""Instructions per world-step, counted by valgrind: a cost that does not drift with the machine.

Wall-clock figures on a shared machine drift by a quarter between runs a minute apart
(`fcr bench`, `throughput.py`); a change of a few per cent is invisible in them. Instructions
executed agree within 0.01 % between runs of one binary on the same input (the allocator's and
the threads' share varies a little), so they tell a before/after comparison of a fraction of a
per cent, and say where the work goes. They are not time:
a cache miss costs no instruction (a prefetch costs one and may save a stall), so a change
that moves memory traffic is judged by `fcr bench` and `throughput.py`, not here.

Two measurements, each under `valgrind --tool=cachegrind --cache-sim=no`:
- a sweep: `fcr sweep scenarios/sweep_cf_pole.toml --runs N --jobs 1` (flights in lockstep, as
  every sweep worker flies them), per world-step (its rows' flight time x the physics rate);
- one run alone: `fcr run scenarios/cf_pole_headon.toml`, as `fcr bench` times its full step,
  per step (rapier's pipeline alone then also allocates its buffers at every step: most of the
  memory part there).
Each count is split by the function it was executed in: rapier (the integrator), parry (the
contact model's geometry queries), noise (rand, rand_chacha, rand_distr, the logarithms of
the vibration draws and `fcr_sim::rng`'s functions; the standard normal draw's common case is
inlined into the sensor that draws, and counts with the rest), libm (trigonometry and the rest
of the C maths library), memory (allocation and copies) and the rest: the flight stack,
sensors, motors, contact model and monitors.

With `--caches` valgrind also simulates this machine's caches (32 KB L1i, 48 KB L1d, 1 MB L2 a
core) and the L1i, L1d and L2 misses per step are split the same way: not time either, but where
the memory traffic is. (One world alone misses the L1i some 1,300 times a step, rapier's code
and this project's evicting each other; in lockstep the flights' state comes from the L2.)

    python python/benchmarks/instructions.py [--fcr target/release/fcr] [--before OLD_FCR]
        [--runs 64] [--caches]

Needs valgrind (Debian `valgrind`) and the standard library; takes about a minute per binary.
"""

from __future__ import annotations

import argparse
import collections
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

SWEEP = "scenarios/sweep_cf_pole.toml"
SOLO = "scenarios/cf_pole_headon.toml"
PHYSICS_HZ = 1000.0  # both scenarios' physics rate (the default)
PARTS = ("rapier", "parry", "noise", "libm", "memory", "rest")


def part(function: str, file: str) -> str:
    """The part of the step a function belongs to, by its name and source file."""
    if function.startswith(("rapier3d::", "<rapier3d::")) or "rapier3d" in function.split("<")[0]:
        return "rapier"
    if "parry3d::" in function:
        return "parry"
    if (
        re.search(r"\brand(_chacha|_distr|_core)?::", function)
        or "fcr_sim::rng::" in function
        or "e_log" in file
        or "log_template" in file
    ):
        return "noise"
    if "sysdeps/ieee754" in file or "/math/" in file or "libm" in file:
        return "libm"
    if "/malloc/" in file or re.search(r"/mem(move|set|cpy)", file) or re.search(
        r"__rust_(alloc|dealloc|realloc)|__rdl_|__rustc::", function
    ):
        return "memory"
    return "rest"


def counts(out_file: str, events: tuple[str, ...] = ("Ir",)) -> collections.Counter:
    """The sum of `events` per part from a cachegrind output file (its `fl=`/`fn=` blocks; the
    columns named by its `events:` line, a count left off the end of a line being zero)."""
    total: collections.Counter = collections.Counter()
    file, function = "", ""
    columns: list[int] = []
    with open(out_file) as f:
        for line in f:
            if line.startswith("events:"):
                names = line.split()[1:]
                missing = [e for e in events if e not in names]
                if missing:
                    sys.exit(f"{out_file}: no {', '.join(missing)} column (events: {' '.join(names)})")
                columns = [names.index(e) + 1 for e in events]
            elif line.startswith(("fl=", "fi=", "fe=")):
                file = line[3:].strip()
            elif line.startswith("fn="):
                function = line[3:].strip()
            elif line[:1].isdigit():
                fields = line.split()
                n = sum(int(fields[c]) for c in columns if c < len(fields))
                if n:
                    total[part(function, file)] += n
    return total


# With --caches: the reference machine's caches per core (AMD EPYC, 2 cores: 32 KB L1i 8-way,
# 48 KB L1d 12-way, 1 MB L2 16-way; valgrind's last level stands for the L2), and the misses
# counted.
CACHES = ["--I1=32768,8,64", "--D1=49152,12,64", "--LL=1048576,16,64"]
MISSES = {
    "L1i misses": ("I1mr",),
    "L1d misses": ("D1mr", "D1mw"),
    "L2 misses": ("ILmr", "DLmr", "DLmw"),
}


def cachegrind(binary: str, args: list[str], cwd: str, caches: bool = False) -> dict[str, collections.Counter]:
    """Instructions per part of `binary args` (key "instructions"), and with `caches` the
    misses of each of `MISSES` per part."""
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "cg.out")
        sim = ["--cache-sim=yes", *CACHES] if caches else ["--cache-sim=no"]
        p = subprocess.run(
            ["valgrind", "--tool=cachegrind", *sim, f"--cachegrind-out-file={out}", binary] + args,
            capture_output=True,
            text=True,
            cwd=cwd,
        )
        if p.returncode != 0:
            sys.exit(f"{binary} {' '.join(args)} under valgrind failed ({p.returncode}): {p.stderr.strip()[-500:]}")
        got = {"instructions": counts(out)}
        if caches:
            got.update({k: counts(out, ev) for k, ev in MISSES.items()})
        return got


def sweep(binary: str, runs: int, cwd: str, caches: bool) -> tuple[dict[str, collections.Counter], int]:
    """Counts per part of a one-job sweep (`cachegrind`), and the world-steps it flew."""
    d = tempfile.mkdtemp()
    try:
        out = os.path.join(d, "sweep")
        c = cachegrind(binary, ["sweep", SWEEP, "--runs", str(runs), "--jobs", "1", "--out", out], cwd, caches)
        with open(os.path.join(out, "runs.csv"), newline="") as f:
            steps = sum(round(float(r["flight_time_s"]) * PHYSICS_HZ) for r in csv.DictReader(f))
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return c, steps


def solo(binary: str, cwd: str, caches: bool) -> tuple[dict[str, collections.Counter], int]:
    """Counts per part of one run alone (`cachegrind`), and its steps."""
    c = cachegrind(binary, ["run", SOLO], cwd, caches)
    p = subprocess.run([binary, "run", SOLO, "--json"], capture_output=True, text=True, cwd=cwd)
    if p.returncode != 0:
        sys.exit(f"{binary} run {SOLO} --json failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    return c, int(json.loads(p.stdout)["steps"])


def row(label: str, c: collections.Counter, steps: int) -> str:
    per = {k: c[k] / max(steps, 1) for k in PARTS}
    total = sum(per.values())
    digits = 0 if total >= 1000 else 1
    cells = "  ".join(f"{k} {per[k]:6.{digits}f}" for k in PARTS)
    return f"{label:<46} {total:7.{digits}f} per step  ({cells})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fcr", default="target/release/fcr", help="the fcr binary")
    ap.add_argument("--before", help="another fcr binary to count on the same inputs")
    ap.add_argument("--before-dir", help="the checkout the --before binary reads its files from (default: here)")
    ap.add_argument("--runs", type=int, default=64, help="runs of the sweep (default 64: one lockstep of flights)")
    ap.add_argument(
        "--caches",
        action="store_true",
        help="simulate this machine's caches too and count the L1i, L1d and L2 misses per step (slower)",
    )
    a = ap.parse_args()
    if a.runs < 1:
        sys.exit(f"--runs: expected a whole number >= 1, got {a.runs}")
    if shutil.which("valgrind") is None:
        sys.exit("valgrind: not found (Debian: apt-get install valgrind)")
    binaries = [("now", os.path.abspath(a.fcr), os.getcwd())]
    if a.before:
        binaries.append(("before", os.path.abspath(a.before), os.path.abspath(a.before_dir or os.getcwd())))
    for _, b, _ in binaries:
        if not os.path.exists(b):
            sys.exit(f"{b}: no such binary (cargo build --release)")
    got = {}
    for name, b, cwd in binaries:
        got[name] = (sweep(b, a.runs, cwd, a.caches), solo(b, cwd, a.caches))
    print(f"instructions per world-step (valgrind cachegrind); sweep: {a.runs} runs of sweep_cf_pole, 1 job;"
          f" alone: one run of cf_pole_headon")
    for name, _, _ in binaries:
        (sc, ss), (oc, os_) = got[name]
        for what in sc:
            unit = "" if what == "instructions" else f" {what}"
            print(row(f"{name}: sweep ({ss} world-steps){unit}", sc[what], ss))
            print(row(f"{name}: alone ({os_} steps){unit}", oc[what], os_))
    if a.before:
        (sn, ssn), (on, osn) = got["now"]
        (sb, ssb), (ob, osb) = got["before"]
        per = lambda c, s: sum(c["instructions"].values()) / max(s, 1)  # noqa: E731
        print(f"now/before: sweep {per(sn, ssn) / per(sb, ssb):.4f}, alone {per(on, osn) / per(ob, osb):.4f}"
              " (instructions per step)")


if __name__ == "__main__":
    main()
