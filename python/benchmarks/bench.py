"""Python-side benchmark, every figure from this one run: the overhead of `Flight.step(10)` (one
100 Hz control period) over the same ticks stepped in Rust, and Gymnasium steps per second of
one environment and of the vector environment (64 flights), with crazyflow's CPU gym wrapper
beside them when it is installed (in another interpreter: `--crazyflow PYTHON`).

    python python/benchmarks/bench.py [--crazyflow /path/to/python]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time

import numpy as np

import fcr

SCENARIO = "scenarios/cf_waypoints.toml"
ENVELOPE = "scenarios/envelope_cf_pole.toml"


def best(f, repeat=3):
    return min(f() for _ in range(repeat))


def step_overhead(periods=2000):
    """Seconds per control period: stepped 10 ticks per call from Python, and the same number
    of ticks in one call (the loop in Rust)."""
    def py():
        fl = fcr.Flight(SCENARIO, seed=1, duration_s=60.0, **{"mission.stop_at_goal": False})
        t = time.perf_counter()
        for _ in range(periods):
            fl.step(10)
        return (time.perf_counter() - t) / periods

    def rust():
        fl = fcr.Flight(SCENARIO, seed=1, duration_s=60.0, **{"mission.stop_at_goal": False})
        t = time.perf_counter()
        fl.step(10 * periods)
        return (time.perf_counter() - t) / periods

    return best(py), best(rust)


def env_rate(seconds=3.0):
    from fcr.gym import RecoveryEnv
    env = RecoveryEnv(ENVELOPE, mode="full")
    env.reset(seed=0)
    n, t0 = 0, time.perf_counter()
    a = np.zeros(3)
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(a)
        n += 1
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - t0)


def vector_rate(num_envs=64, seconds=3.0):
    from fcr.gym import RecoveryVectorEnv
    env = RecoveryVectorEnv(ENVELOPE, num_envs=num_envs, mode="full")
    env.reset(seed=0)
    a = np.zeros((num_envs, 3))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(a)
        n += num_envs
    return n / (time.perf_counter() - t0)


CRAZYFLOW = r"""
import json, time, numpy as np, gymnasium as gym, crazyflow.envs  # noqa: F401  (registers)
def rate(n_envs, seconds=3.0):
    env = gym.make_vec("DroneReachPos-v0", num_envs=n_envs, freq=100, device="cpu")
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    env.step(a)  # compile
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(a)
        n += n_envs
    return n / (time.perf_counter() - t0)
print(json.dumps({"one": rate(1), "vector64": rate(64)}))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--crazyflow", metavar="PYTHON", help="an interpreter with crazyflow 0.4.0 installed")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    py, rust = step_overhead()
    print(f"Flight.step(10) from Python   {1e6 * py:8.1f} us per control period")
    print(f"the same ticks in Rust        {1e6 * rust:8.1f} us per control period")
    print(f"Python overhead               {100 * (py / rust - 1):8.1f} %   (goal <= 10 %)")
    one = env_rate()
    vec = vector_rate()
    print(f"gym env, 1 flight             {one:8.0f} steps/s (100 Hz control)")
    print(f"vector env, 64 flights        {vec:8.0f} steps/s on {cores} cores, "
          f"{vec / one:.2f}x one env, {vec / one / cores:.2f}x per core   (goal on 2 cores: >= 1.7x one env)")
    if args.crazyflow:
        out = subprocess.run([args.crazyflow, "-c", CRAZYFLOW], capture_output=True, text=True)
        if out.returncode != 0:
            print("crazyflow: failed:", out.stderr.strip().splitlines()[-1:] or out.returncode)
        else:
            cf = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"crazyflow gym, 1 drone        {cf['one']:8.0f} steps/s")
            print(f"crazyflow gym, 64 drones      {cf['vector64']:8.0f} steps/s")


if __name__ == "__main__":
    main()
