"""fly-crash-recover from Python: fly a scenario, run a sweep, or step a flight yourself.

    import fcr
    out = fcr.run("scenarios/cf_pole_headon.toml", seed=2)     # the dict of `fcr run --json`
    rows = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=200)  # runs.csv as a DataFrame
    f = fcr.Flight("scenarios/cf_pole_headon.toml")
    f.step(10)                                                  # one 100 Hz control period
    f.observation()                                             # what the ground computer has

A detector written in Python (``detector=``) is a callable ``f(t, accel, gyro)`` called for each
IMU sample it sees (``accel`` in m/s² and ``gyro`` in rad/s are body-frame 3-tuples), or an
object, or a class (made anew for each flight), with a method ``on_imu(t, accel, gyro)`` and
optionally ``on_thrust_command(t, thrust_acc)`` and a ``name``. A true result is a detection,
a number is also its statistic (0 and NaN are no detection). It sees the samples of the scenario's ``detector_data`` (the
100 Hz telemetry on the ground, or the 1 kHz IMU on board), its detections reach the recovery
supervisor and are scored like the built-in ones. Overrides (``**overrides``) replace or add
values of the scenario file by dotted path (``fcr.run(path, **{"mission.cruise_speed_mps":
1.2})``, ``recovery=False``); ``vehicle.`` paths change the vehicle file.
"""

from __future__ import annotations

import copy
import json
import numbers
import operator
import os
from typing import Any, Callable

from . import _fcr
from ._fcr import OBS_LEN, ScenarioError

__all__ = ["run", "sweep", "Flight", "ScenarioError", "OBS_FIELDS", "OBS_LEN"]

#: The fields of `Flight.observation_vector` and of the Gymnasium observations, in order.
OBS_FIELDS = (
    "dx_goal", "dy_goal", "dz_goal",          # mocap position minus the goal (m)
    "vx", "vy", "vz",                          # mocap velocity (m/s)
    "qw", "qx", "qy", "qz",                    # mocap attitude, body to world
    "ax", "ay", "az",                          # IMU telemetry specific force, body (m/s²)
    "gx", "gy", "gz",                          # IMU telemetry body rate (rad/s)
    "since_detection",                         # s since the first detection, -1 before it
)
assert len(OBS_FIELDS) == OBS_LEN


def _path(p: str | os.PathLike, name: str = "path") -> str:
    """``p`` (a str, bytes or path-like object) as a str: else a TypeError naming ``name``."""
    try:
        return os.fsdecode(p)
    except TypeError:
        raise TypeError(f"{name}: expected the path of a scenario file, got {p!r}") from None


#: The most worker threads and runs a sweep takes (the command line's limits too).
MAX_JOBS = _fcr.MAX_JOBS
MAX_RUNS = _fcr.MAX_RUNS


def _whole(name: str, v: Any, least: int, optional: bool = True,
           most: int = 2**64 - 1) -> int | None:
    """``v`` as an int, where it is a whole number from ``least`` to ``most`` (or None where
    ``optional``; numpy's integers count, as what ``sweep`` returns holds them): else a
    ValueError naming ``name``, not an overflow deep in the conversion."""
    if v is None and optional:
        return None
    try:
        # Not bool, nor numpy's bool_ (which has no __index__).
        i = None if isinstance(v, bool) else operator.index(v)
    except TypeError:
        i = None
    if i is None or not least <= i <= most:
        raise ValueError(f"{name}: expected a whole number from {least} to {most}, got {v!r}")
    return i


def _numbers(name: str, v: Any, n: int) -> list[float]:
    """``v`` (a sequence of ``n`` numbers) as floats: else a ValueError or TypeError naming
    ``name`` and what was expected."""
    # A set or a mapping has no order to take the components in.
    if isinstance(v, (set, frozenset, dict)):
        raise TypeError(f"{name}: expected a sequence of {n} numbers, got {v!r}")
    try:
        items = list(v)
    except TypeError:
        raise TypeError(f"{name}: expected a sequence of {n} numbers, got {v!r}") from None
    if len(items) != n:
        raise ValueError(f"{name}: expected {n} numbers, got {len(items)}: {v!r}")
    # Real numbers (numpy's too), not strings or complex ones (float() would drop a part).
    if not all(isinstance(x, numbers.Real) for x in items):
        raise ValueError(f"{name}: expected {n} numbers, got {v!r}")
    return [float(x) for x in items]


def _number(name: str, v: Any) -> float:
    """``v`` as a float: else a ValueError naming ``name``."""
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {v!r}") from None


def run(path: str | os.PathLike, seed: int | None = None, detector: Any = None,
        **overrides: Any) -> dict:
    """Fly the scenario at ``path`` once; the outcome with the fields of ``fcr run --json``.

    ``detector`` is a built-in name (``"paper"``, ``"consistency"``, ``"none"``), a Python
    detector (see the module's help), or ``None`` for the scenario's own."""
    seed = _whole("seed", seed, 0)
    return json.loads(_fcr.run_json(_path(path), seed, detector, overrides))


def _value(s: str) -> Any:
    if s == "":
        return None
    if s == "true":
        return True
    if s == "false":
        return False
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def sweep(path: str | os.PathLike, runs: int | None = None, jobs: int = 0,
          detector: Any = None, **overrides: Any):
    """Run the sweep of the scenario's ``[monte_carlo]`` table (``runs`` of them, default the
    table's) on ``jobs`` threads (0: one per core); the rows of ``runs.csv`` in run order: a
    pandas DataFrame when pandas is installed, else a list of dicts. A Python detector (pass a
    class for detectors with state) holds the GIL while it runs, so the runs then share one
    core's worth of Python."""
    runs = _whole("runs", runs, 1, most=MAX_RUNS)
    jobs = _whole("jobs", jobs, 0, optional=False, most=MAX_JOBS)
    columns, rows = _fcr.sweep_rows(_path(path), runs, jobs, detector, overrides)
    records = [{c: _value(v) for c, v in zip(columns, row)} for row in rows]
    try:
        import pandas as pd
    except ImportError:
        return records
    return pd.DataFrame.from_records(records, columns=columns)


def _detector_copy(detector: Any) -> tuple[Any, str | None]:
    """What a copy of a flight makes its detector from, and why it cannot, if it cannot: a
    name or a class as given (a class is made anew), anything else as it is before the flight
    feeds it (deep-copied now: an instance's state is copied, a function is itself)."""
    if detector is None or isinstance(detector, (str, type)):
        return detector, None
    try:
        return copy.deepcopy(detector), None
    except Exception as e:  # noqa: BLE001 - any failure to copy means: not copyable
        return None, f"its detector {detector!r} cannot be deep-copied ({e})"


class Flight:
    """One flight stepped from Python.

    ``step(n)`` advances ``n`` physics ticks (1 kHz on the bundled vehicles; the ground
    computer commands at ``control_hz``) without holding the GIL. ``observation()`` is what the
    ground computer has received: mocap, IMU telemetry, the commands sent, the detections and
    the recovery phase, as numpy arrays; ``true_state()`` is the simulated truth, named
    ``true_*``. ``command_velocity`` / ``command_attitude`` / ``command_stop`` take command from
    the built-in stack (mission and recovery) until ``release()``.

    ``copy.deepcopy`` and ``pickle`` copy a flight by flying it again: every flight is
    deterministic in its seed and its commands, so the copy is the same flight, bit for bit,
    at the same tick, and the two go their own ways from there. That costs the time of the
    ticks flown so far. A Python detector instance is deep-copied when the flight is made
    (before the flight feeds it), and a copy starts from that copy; a class is made anew, a
    function is shared.
    """

    def __init__(self, path: str | os.PathLike, seed: int | None = None, detector: Any = None,
                 monte_carlo: bool = False, **overrides: Any):
        seed = _whole("seed", seed, 0)
        # numpy's bool_ is no bool: compared, not tested by type.
        if not (isinstance(monte_carlo, bool) or type(monte_carlo).__name__ == "bool_"):
            raise ValueError(f"monte_carlo: expected True or False, got {monte_carlo!r}")
        self.path = _path(path)
        initial, why = _detector_copy(detector)
        self._core = _fcr.FlightCore(self.path, seed, detector, overrides, monte_carlo)
        # What a copy is flown from: the arguments, and every call that changed the flight.
        self._made = (self.path, seed, initial, bool(monte_carlo), dict(overrides))
        self._uncopyable = why
        self._log: list[tuple] = []

    def _ticks(self) -> int:
        return round(self._core.t / self._core.dt)

    def step(self, n: int = 1) -> bool:
        """Advance ``n`` ticks (fewer once the flight ends); whether it has ended."""
        n = _whole("n", n, 0, optional=False)
        k = self._ticks()
        try:
            return self._core.step(n)
        finally:
            # The ticks flown, also when a detector's error or Ctrl-C cut the call short.
            done = self._ticks() - k
            if done and self._log and self._log[-1][0] == "step":
                self._log[-1] = ("step", self._log[-1][1] + done)
            elif done:
                self._log.append(("step", done))

    def _replayed(self) -> "Flight":
        if self._uncopyable is not None:
            raise TypeError(f"cannot copy the flight of {self.path}: {self._uncopyable}")
        return _flown_again(self._made, self._log)

    def __deepcopy__(self, memo: dict) -> "Flight":
        return self._replayed()

    def __copy__(self) -> "Flight":
        return self._replayed()

    def __reduce__(self):
        if self._uncopyable is not None:
            raise TypeError(f"cannot pickle the flight of {self.path}: {self._uncopyable}")
        return (_flown_again, (self._made, self._log))

    def observation(self) -> dict:
        return self._core.observation()

    def observation_vector(self, first_detection: float | None = None):
        """The observation as a vector of `OBS_FIELDS`: what the ground computer has received by
        now (mocap as old as its latency, the latest IMU telemetry; the IMU fields read 0 before
        the first sample arrives, where `observation()` has None)."""
        if first_detection is not None:
            first_detection = _number("first_detection", first_detection)
        return self._core.observation_vector(first_detection)

    def true_state(self) -> dict:
        return self._core.true_state()

    def detections(self) -> list[dict]:
        return self._core.detections()

    def command_velocity(self, velocity, yaw: float = 0.0) -> None:
        args = (_numbers("velocity", velocity, 3), _number("yaw", yaw))
        self._core.command_velocity(*args)
        self._log.append(("velocity", *args))

    def command_attitude(self, thrust_acc: float, attitude_wxyz) -> None:
        args = (_number("thrust_acc", thrust_acc), _numbers("attitude_wxyz", attitude_wxyz, 4))
        self._core.command_attitude(*args)
        self._log.append(("attitude", *args))

    def command_stop(self) -> None:
        """Motors off (the Crazyflie's stop setpoint): every rotor stops, whatever the attitude,
        until an attitude command or ``release()``. A zero thrust in ``command_attitude`` is
        not a stop: the vehicle's mixer still turns it towards the attitude asked."""
        self._core.command_stop()
        self._log.append(("stop",))

    def release(self) -> None:
        self._core.release()
        self._log.append(("release",))

    def outcome(self) -> dict:
        return json.loads(self._core.outcome_json())

    finished = property(lambda self: self._core.finished)
    crashed = property(lambda self: self._core.crashed)
    reached_goal = property(lambda self: self._core.reached_goal)
    t = property(lambda self: self._core.t)
    dt = property(lambda self: self._core.dt)
    goal = property(lambda self: self._core.goal)
    control_hz = property(lambda self: self._core.control_hz)
    physics_hz = property(lambda self: self._core.physics_hz)


def _flown_again(made: tuple, log: list) -> Flight:
    """The flight made with `made` (its arguments, the detector as it was before it was fed)
    and flown through `log` (the calls that changed it): a copy, or a pickled flight."""
    path, seed, initial, monte_carlo, overrides = made
    detector, _ = _detector_copy(initial)
    f = Flight(path, seed=seed, detector=detector, monte_carlo=monte_carlo, **overrides)
    for call, *args in log:
        if call == "step":
            f._core.step(args[0])
        elif call == "velocity":
            f._core.command_velocity(*args)
        elif call == "attitude":
            f._core.command_attitude(*args)
        elif call == "stop":
            f._core.command_stop()
        else:
            f._core.release()
    f._made, f._log = made, list(log)
    return f
