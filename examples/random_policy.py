"""A random recovery policy in the Gymnasium environment: after the first detection the
agent commands a random velocity every 10 ms.

    python examples/random_policy.py [EPISODES]
"""
import sys

import numpy as np

from fcr.gym import RecoveryEnv

env = RecoveryEnv("scenarios/envelope_cf_pole.toml", mode="recovery", max_speed=0.5)
episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 5
for ep in range(episodes):
    obs, info = env.reset(seed=ep)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total, steps, done = total + reward, steps + 1, terminated or truncated
    o = info["outcome"]
    end = "goal" if o["reached_goal"] else ("crash: " + o["crash_reason"] if not o["survived"] else "time out")
    print(f"episode {ep}: {steps} steps, return {total:7.2f}, {end}")
