"""Gymnasium environments for collision recovery.

`RecoveryEnv`: the agent is the recovery policy. Each episode is one flight of a scenario
drawn from its ``[monte_carlo]`` table with the episode's seed (domain randomization is a
scenario file); the built-in stack flies the mission until the first collision detection, and
from then on the agent commands (``mode="recovery"``). With ``mode="full"`` the agent flies
the whole flight from the start, in place of the mission.

- Action (``action="velocity"``, the default): a world velocity target (m/s), each axis within
  ``max_speed``, sent by the ground computer at its rate (100 Hz on the bundled vehicles: one
  step is ``ticks`` physics ticks, 10 at 1 kHz) and flown by the vehicle's own position and
  attitude loops, holding the heading the flight had when the agent took command. ``action="attitude"`` (low-level vehicles): (collective thrust per unit mass
  in 0..2 g, roll, pitch within ``max_tilt`` rad), heading held, sent as the attitude target.
- Observation: what the ground computer sees (`fcr.OBS_FIELDS`): mocap position relative to
  the goal, velocity and attitude, the latest IMU telemetry (specific force and body rate),
  and the time since the first detection (-1 before it). No true state.
- Reward per step: the metres gained towards the goal, minus 0.001; +10 when the vehicle
  reaches the goal (and holds it, as the scenario's outcome counts it), -10 when it crashes
  (a ground impact above the vehicle's crash speed, or lying tilted, or inverted too long).
- Termination: crash or goal. Truncation: the scenario's ``duration_s`` flown.
- ``info``: ``t`` (s), ``seed``, ``detections``, and at the end ``outcome`` (the dict of
  ``fcr run --json``).

`RecoveryVectorEnv`: N such flights stepped together in Rust (one call per step, rayon over
the cores), with Gymnasium's next-step autoreset. Its ``info`` holds each env's ``seed`` and,
at the step an episode ends, ``crashed``, ``reached_goal`` and ``outcome`` for the envs whose
episode ended (Gymnasium's ``_key`` masks mark them). ``reset(options={"reset_mask": mask})``
starts new episodes for the envs ``mask`` marks only.
"""

from __future__ import annotations

import json
import numbers
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import OBS_LEN, Flight, _fcr, _path

GOAL_REWARD = 10.0
CRASH_REWARD = -10.0
STEP_COST = 0.001
# The most flights a vector environment steps: each holds its own world and stack (tens of kB),
# so more would hold gigabytes.
MAX_ENVS = 65536
# Redraws of a recovery episode whose flight never collided (a miss of the obstacle).
MAX_DRAWS = 100


# Bounds of the observation (see `fcr.OBS_FIELDS`): generous physical limits (m, m/s, the unit
# quaternion, the IMU's ranges with room, s).
# Start and goal each lie within 1000 m of the origin: the goal-relative position within 2000 m.
_OBS_HIGH = np.array([2e3] * 3 + [1e2] * 3 + [1.0] * 4 + [1e3] * 3 + [1e2] * 3 + [1e6])
# The largest velocity command the flight computer takes (m/s, each component).
MAX_SPEED = 1e3
# Arguments of the flight itself, not scenario overrides, and why the environment sets them.
_RESERVED = {
    "seed": "the environment seeds each episode (reset(seed=...))",
    "monte_carlo": "the environment draws each episode from [monte_carlo] itself",
}
_OBS_LOW = -_OBS_HIGH
_OBS_LOW[-1] = -1.0


def _check_overrides(overrides: dict, reserved: dict) -> None:
    """The keyword arguments are scenario overrides: the flight's own arguments are the env's."""
    for k, why in reserved.items():
        if k in overrides:
            raise TypeError(f"{k}: not an argument of this environment: {why}")


def _check_options(options: Any, known: tuple[str, ...]) -> None:
    """``reset``'s ``options``: a dict of the keys the environment reads, or None. An unknown
    key is an error rather than a setting silently not applied."""
    if options is None:
        return
    if not isinstance(options, dict):
        raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in options if k not in known)
    if unknown:
        takes = ", ".join(repr(k) for k in known) if known else "none"
        raise ValueError(f"options: unknown key(s) {', '.join(map(repr, unknown))}; this environment takes {takes}")


def _check_render_mode(render_mode: Any) -> None:
    """Gymnasium's ``render_mode``: these environments render nothing themselves (a flight is
    seen in Rerun: ``fcr run --rerun``), so None only."""
    if render_mode is not None:
        raise ValueError(
            f"render_mode: expected None (the environment renders nothing; record the flight to "
            f"Rerun with `fcr run --rerun` to see it), got {render_mode!r}"
        )


def _check_max_speed(max_speed: Any) -> None:
    """``max_speed`` is a number in (0, MAX_SPEED]: else a ValueError naming it."""
    if isinstance(max_speed, bool) or not isinstance(max_speed, numbers.Real) or not (
        0 < max_speed <= MAX_SPEED
    ):
        raise ValueError(f"max_speed: expected a number with 0 < max_speed <= {MAX_SPEED:g} m/s, got {max_speed!r}")


def _spaces(max_speed: float):
    obs = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float64)
    act = spaces.Box(-max_speed, max_speed, shape=(3,), dtype=np.float64)
    return obs, act


def _quat(roll: float, pitch: float, yaw: float):
    """(w, x, y, z) of the rotation yaw about z, then pitch about y, then roll about x."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def _reward(gain: float, crashed: bool, reached: bool) -> float:
    return gain - STEP_COST + (CRASH_REWARD if crashed else 0.0) + (GOAL_REWARD if reached else 0.0)


class RecoveryEnv(gym.Env):
    """One flight per episode; see the module's help."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str, mode: str = "recovery", max_speed: float = 1.0,
                 action: str = "velocity", max_tilt: float = 0.6, render_mode: str | None = None,
                 **overrides: Any):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        if mode not in ("recovery", "full"):
            raise ValueError(f"mode: expected 'recovery' or 'full', got {mode!r}")
        if action not in ("velocity", "attitude"):
            raise ValueError(f"action: expected 'velocity' or 'attitude', got {action!r}")
        _check_max_speed(max_speed)
        max_speed = float(max_speed)
        if isinstance(max_tilt, bool) or not isinstance(max_tilt, numbers.Real) or not 0 < max_tilt < np.pi / 2:
            raise ValueError(f"max_tilt: expected 0 < max_tilt < pi/2 rad, got {max_tilt}")
        _check_overrides(overrides, _RESERVED)
        self.scenario = _path(scenario, "scenario")
        self.mode = mode
        self.action = action
        self.overrides = overrides
        self.observation_space, self.action_space = _spaces(max_speed)
        if action == "attitude":
            self.action_space = spaces.Box(
                np.array([0.0, -max_tilt, -max_tilt]),
                np.array([2 * 9.81, max_tilt, max_tilt]),
                dtype=np.float64,
            )
        # Load once now, as reset draws it: a bad file, or an override of a field the
        # scenario's [monte_carlo.vary] draws, fails here, not at the first reset.
        probe = Flight(self.scenario, monte_carlo=True, **overrides)
        if action == "attitude":
            # A velocity-command vehicle refuses attitude commands: say so now.
            probe.command_attitude(9.81, [1.0, 0.0, 0.0, 0.0])
        self.ticks = max(1, round(probe.physics_hz / probe.control_hz))
        self._flight: Flight | None = None
        self._first: float | None = None
        self._ended = False

    def _obs(self) -> np.ndarray:
        return np.asarray(self._flight.observation_vector(self._first), dtype=np.float64)

    def _distance(self) -> float:
        return float(np.linalg.norm(self._obs()[0:3]))

    def _note_detection(self) -> None:
        if self._first is None:
            d = self._flight.detections()
            if d:
                self._first = d[0]["t"]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _check_options(options, ())
        super().reset(seed=seed)
        for _ in range(MAX_DRAWS):
            s = int(self.np_random.integers(0, 2**63 - 1))
            self._flight = Flight(self.scenario, seed=s, monte_carlo=True, **self.overrides)
            self._first = None
            self._seed = s
            self._ended = False
            if self.mode == "full":
                break
            # The built-in stack flies until the first detection.
            while not self._flight.finished:
                self._flight.step(self.ticks)
                self._note_detection()
                if self._first is not None:
                    break
            if self._first is not None and not self._flight.finished:
                break
        else:
            raise RuntimeError(
                f"{self.scenario}: no detected collision in {MAX_DRAWS} draws: "
                "use mode='full' for a scenario without one"
            )
        q = self._obs()[6:10]
        self._yaw = float(np.arctan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2)))
        return self._obs(), {"t": self._flight.t, "seed": self._seed, "detections": len(self._flight.detections())}

    def step(self, action):
        f = self._flight
        if f is None:
            raise RuntimeError("step() before reset()")
        if self._ended:
            raise RuntimeError("step() after the episode ended: call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action: expected shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action: expected finite values, got {a}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        before = self._distance()
        if self.action == "velocity":
            # The heading held is the one the flight had when the agent took command.
            f.command_velocity(a, self._yaw)
        else:
            f.command_attitude(a[0], _quat(a[1], a[2], self._yaw))
        f.step(self.ticks)
        self._note_detection()
        crashed, reached = f.crashed, f.reached_goal
        reward = _reward(before - self._distance(), crashed, reached)
        terminated = crashed or reached
        truncated = f.finished and not terminated
        info = {"t": f.t, "seed": self._seed, "detections": len(f.detections())}
        if terminated or truncated:
            info["outcome"] = f.outcome()
            self._ended = True
        return self._obs(), reward, terminated, truncated, info


class RecoveryVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` recovery episodes stepped together in Rust; next-step autoreset."""

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, scenario: str, num_envs: int, mode: str = "recovery", max_speed: float = 1.0,
                 render_mode: str | None = None, **overrides: Any):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        if mode not in ("recovery", "full"):
            raise ValueError(f"mode: expected 'recovery' or 'full', got {mode!r}")
        if (isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral)
                or not 1 <= num_envs <= MAX_ENVS):
            raise ValueError(f"num_envs: expected a whole number from 1 to {MAX_ENVS}, got {num_envs!r}")
        _check_max_speed(max_speed)
        max_speed = float(max_speed)
        self.scenario = _path(scenario, "scenario")
        self.mode = mode
        self.num_envs = num_envs
        _check_overrides(overrides, {
            **_RESERVED,
            "detector": "its flights are stepped in Rust with the scenario's built-in detector "
            "(RecoveryEnv takes a Python detector)",
        })
        self.overrides = overrides
        self.single_observation_space, self.single_action_space = _spaces(max_speed)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        # As its episodes are drawn: a refused override fails here, not at the first reset.
        probe = Flight(self.scenario, monte_carlo=True, **overrides)
        self.ticks = max(1, round(probe.physics_hz / probe.control_hz))
        self._batch = None
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, OBS_LEN))
        self._seeds = np.zeros(num_envs, dtype=np.uint64)

    def _draw(self) -> int:
        return int(self.np_random.integers(0, 2**63 - 1))

    def _ready(self, idx) -> None:
        """Fly the built-in stack of the flights `idx` (only them) until their first detection,
        redrawing those that end without one."""
        nan = np.full((self.num_envs, 3), np.nan)
        pending = np.zeros(self.num_envs, dtype=bool)
        pending[list(idx)] = True
        draws = 0
        while pending.any():
            obs, status = self._batch.step(nan, self.ticks, pending.tolist())
            for i in np.flatnonzero(pending):
                finished, _, _, detected = status[i]
                if detected and not finished:
                    pending[i] = False
                elif finished:
                    draws += 1
                    if draws > MAX_DRAWS * self.num_envs:
                        raise RuntimeError(f"{self.scenario}: flights end without a detected collision")
                    s = self._draw()
                    self._seeds[i] = s
                    self._batch.reset(self.scenario, int(i), s, self.overrides)
        self._obs = self._batch.step(nan, 0)[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _check_options(options, ("reset_mask",))
        mask = (options or {}).get("reset_mask")
        if mask is not None:
            return self._reset_some(mask, seed)
        super().reset(seed=seed)
        if seed is not None:
            self.np_random, _ = gym.utils.seeding.np_random(seed)
        seeds = [self._draw() for _ in range(self.num_envs)]
        self._seeds = np.array(seeds, dtype=np.uint64)
        self._batch = _fcr.FlightBatch(self.scenario, seeds, self.overrides)
        self._autoreset[:] = False
        if self.mode == "recovery":
            self._ready(range(self.num_envs))
        else:
            self._obs = self._batch.step(np.full((self.num_envs, 3), np.nan), 0)[0]
        return self._obs.copy(), self._info()

    def _reset_some(self, mask, seed: int | None):
        """Gymnasium's `reset(options={"reset_mask": mask})`: new episodes for the envs `mask`
        marks, the others left as they are."""
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (self.num_envs,):
            raise ValueError(
                f"options['reset_mask']: expected a bool array of shape ({self.num_envs},), "
                f"got {m.dtype} of shape {m.shape}"
            )
        if self._batch is None:
            raise RuntimeError("reset(options={'reset_mask': ...}) before a first reset()")
        if seed is not None:
            self.np_random, _ = gym.utils.seeding.np_random(seed)
        idx = np.flatnonzero(m)
        self._restart(idx)
        self._autoreset[idx] = False
        return self._obs.copy(), self._info()

    def _restart(self, idx) -> None:
        """New episodes for the envs `idx`: a seed drawn for each, its flight flown to its
        first observation (in recovery mode, to its first detection)."""
        for i in idx:
            s = self._draw()
            self._seeds[i] = s
            self._batch.reset(self.scenario, int(i), s, self.overrides)
        if len(idx) and self.mode == "recovery":
            self._ready(idx)
        elif len(idx):
            self._obs = self._batch.step(np.full((self.num_envs, 3), np.nan), 0)[0]

    def step(self, actions):
        if self._batch is None:
            raise RuntimeError("step() before reset()")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 3):
            raise ValueError(f"actions: expected shape ({self.num_envs}, 3), got {a.shape}")
        if not np.isfinite(a).all():
            # A non-finite row would hand that flight to its built-in stack without a word.
            bad = sorted({int(i) for i in np.argwhere(~np.isfinite(a))[:, 0]})
            raise ValueError(f"actions: non-finite values in the rows of envs {bad}")
        a = np.clip(a, self.single_action_space.low, self.single_action_space.high)
        reset_now = np.flatnonzero(self._autoreset)
        self._restart(reset_now)
        # A resetting flight ignores its action and stays at its first observation.
        a[reset_now] = np.nan
        before = np.linalg.norm(self._obs[:, 0:3], axis=1)
        obs, status = self._batch.step(a, self.ticks, (~self._autoreset).tolist())
        after = np.linalg.norm(obs[:, 0:3], axis=1)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        crashed_now = np.zeros(self.num_envs, dtype=bool)
        reached_now = np.zeros(self.num_envs, dtype=bool)
        for i, (finished, crashed, reached, _) in enumerate(status):
            if self._autoreset[i]:
                continue
            rewards[i] = _reward(before[i] - after[i], crashed, reached)
            terminated[i] = crashed or reached
            truncated[i] = finished and not terminated[i]
            crashed_now[i], reached_now[i] = crashed, reached
        self._autoreset = terminated | truncated
        self._obs = obs
        info = self._info()
        # How the episodes that ended here ended (Gymnasium's masks: `_key` marks the envs the
        # key holds a value for).
        ended = self._autoreset
        if ended.any():
            # A crash or the goal ends an episode: both are set only where one ended.
            info["crashed"], info["_crashed"] = crashed_now, ended.copy()
            info["reached_goal"], info["_reached_goal"] = reached_now, ended.copy()
            # The episode's outcome, as the single env's info["outcome"] (None elsewhere).
            outcome = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                outcome[i] = json.loads(self._batch.outcome_json(int(i)))
            info["outcome"], info["_outcome"] = outcome, ended.copy()
        return obs.copy(), rewards, terminated, truncated, info

    def _info(self) -> dict:
        """Each env's episode seed, with Gymnasium's mask (every env has one)."""
        return {"seed": self._seeds.copy(), "_seed": np.ones(self.num_envs, dtype=bool)}


# `gymnasium.make("fcr/Recovery-v0", scenario=...)` and
# `gymnasium.make_vec("fcr/Recovery-v0", num_envs, vectorization_mode="vector_entry_point",
# scenario=...)` once this module is imported (or with the id "fcr.gym:fcr/Recovery-v0").
if "fcr/Recovery-v0" not in gym.registry:
    gym.register(
        id="fcr/Recovery-v0",
        entry_point="fcr.gym:RecoveryEnv",
        vector_entry_point="fcr.gym:RecoveryVectorEnv",
    )
