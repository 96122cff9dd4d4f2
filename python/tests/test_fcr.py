"""The Python package against the `fcr` binary and the Rust detectors. Run from the workspace
root (`pytest python/tests`), after `cargo build --release` and `pip install ./python`."""

import copy
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import fcr

ROOT = Path(__file__).resolve().parents[2]
FCR = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "fcr"
os.chdir(ROOT)


def cli_run(path, seed, *extra):
    out = subprocess.run([str(FCR), "run", path, "--seed", str(seed), "--json", *extra],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


@pytest.mark.parametrize("path,seed", [
    ("scenarios/cf_pole_headon.toml", 3),
    ("scenarios/tello_wall_30.toml", 2),
    ("scenarios/cf_pole_graze.toml", 5),
])
def test_run_is_the_cli_run(path, seed):
    assert fcr.run(path, seed=seed) == cli_run(path, seed)


def test_overrides_and_a_builtin_detector_are_those_of_the_cli():
    assert fcr.run("scenarios/cf_pole_headon.toml", seed=1, detector="paper") == \
        cli_run("scenarios/cf_pole_headon.toml", 1, "--detector", "paper")
    slow = fcr.run("scenarios/cf_pole_headon.toml", seed=1, **{"mission.cruise_speed_mps": 0.5})
    assert abs(slow["collisions"][0]["speed"] - 0.5) < 0.05


class Paper:
    """The paper's eq. (2) and (3) with the Crazyflie's parameters, as `PaperDetector`."""
    name = "paper-py"
    delta_xy, delta_z, t_sigma, refractory = 20.0, 5.0, 0.08, 0.2

    def __init__(self):
        self.cmds = []
        self.last = None

    def on_thrust_command(self, t, thrust_acc):
        self.cmds.append((t, thrust_acc))

    def on_imu(self, t, accel, gyro):
        xy = math.hypot(accel[0], accel[1])
        ts = next((v for tc, v in reversed(self.cmds) if tc <= t - self.t_sigma + 1e-9), None)
        z = 0.0 if ts is None else accel[2] - ts
        fired = xy if xy > self.delta_xy else (abs(z) if abs(z) > self.delta_z else None)
        if fired is None:
            return None
        quiet = self.last is not None and t - self.last < self.refractory
        self.last = t
        return None if quiet else fired


@pytest.mark.parametrize("path,seed", [
    ("scenarios/cf_pole_headon.toml", 1),
    ("scenarios/cf_pole_propeller.toml", 2),
    ("scenarios/study_detection.toml", 4),
])
def test_a_python_detector_like_the_papers_detects_what_the_paper_detects(path, seed):
    rust = fcr.run(path, seed=seed, detector="paper")
    py = fcr.run(path, seed=seed, detector=Paper)
    assert py["detector"] == "paper-py"
    assert len(rust["detections"]) > 0
    assert [(d["t"], round(d["residual"], 4)) for d in py["detections"]] == \
        [(d["t"], round(d["residual"], 4)) for d in rust["detections"]]
    # Same detections, same recovery: the same flight.
    assert py["collisions"] == rust["collisions"] and py["survived"] == rust["survived"]


def test_a_python_detector_error_is_raised():
    def broken(t, accel, gyro):
        raise ZeroDivisionError("inside the detector")
    with pytest.raises(ZeroDivisionError, match="inside the detector"):
        fcr.run("scenarios/cf_pole_headon.toml", detector=broken)

    # In a long step the error stops the flight where it was raised.
    def late(t, accel, gyro):
        if t > 0.5:
            raise ZeroDivisionError("late")
    f = fcr.Flight("scenarios/cf_pole_headon.toml", detector=late)
    with pytest.raises(ZeroDivisionError, match="late"):
        f.step(100_000)
    assert 0.5 < f.t < 0.6 and not f.finished

    # So it does in a run, however long the flight: a day of hover ends at the error.
    t0 = time.perf_counter()
    with pytest.raises(ZeroDivisionError, match="late"):
        fcr.run("scenarios/cf_hover.toml", detector=late, duration_s=86400.0)
    assert time.perf_counter() - t0 < 5.0

    # A Python detector may not pass for a built-in one, and its name is a string.
    class Impostor:
        name = "consistency"
        def on_imu(self, t, accel, gyro):
            return False
    with pytest.raises(ValueError, match="is a built-in detector's"):
        fcr.run("scenarios/cf_hover.toml", detector=Impostor)
    class TestImpostor(Impostor):
        name = "xy"
    with pytest.raises(ValueError, match="is a built-in test's"):
        fcr.run("scenarios/cf_hover.toml", detector=TestImpostor)
    class Numbered(Impostor):
        name = 7
    with pytest.raises(ValueError, match="detector.name: expected a string"):
        fcr.run("scenarios/cf_hover.toml", detector=Numbered)

    # A sweep's seeds are its base seed's: a `seed` override would be ignored.
    with pytest.raises(fcr.ScenarioError, match="override `seed`"):
        fcr.sweep("scenarios/sweep_cf_pole.toml", runs=2, seed=3)


def test_a_sweep_is_the_cli_sweep(tmp_path):
    df = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=12, jobs=2)
    subprocess.run([str(FCR), "sweep", "scenarios/sweep_cf_pole.toml", "--runs", "12",
                    "--out", str(tmp_path / "sw")], check=True, capture_output=True)
    import pandas as pd
    cli = pd.read_csv(tmp_path / "sw" / "runs.csv").sort_values("index").reset_index(drop=True)
    assert list(df.columns) == list(cli.columns)
    assert (df["index"] == cli["index"]).all() and (df["seed"].astype("uint64") == cli["seed"].astype("uint64")).all()
    assert (df["survived"] == cli["survived"]).all()
    assert np.allclose(df["impact_speed_mps"].astype(float), cli["impact_speed_mps"], equal_nan=True)
    # A sweep with a Python detector is scored like one with a built-in detector.
    py = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=6, detector=Paper)
    rust = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=6, detector="paper")
    assert (py["detected"] == rust["detected"]).all()
    assert np.allclose(py["latency_s"].astype(float), rust["latency_s"].astype(float), equal_nan=True)


def test_bad_inputs_raise_with_file_line_and_field(tmp_path):
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.run(tmp_path / "absent.toml")
    assert "absent.toml" in str(e.value) and e.value.file.endswith("absent.toml")
    bad = tmp_path / "bad.toml"
    text = (ROOT / "scenarios/cf_pole_headon.toml").read_text()
    bad.write_text(text.replace("cruise_speed_mps = 1.0", "cruise_speed_mps = -1.0")
                   .replace('"../vehicles/', f'"{ROOT}/vehicles/'))
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.run(bad)
    line = next(i for i, l in enumerate(bad.read_text().splitlines(), 1) if "cruise_speed_mps" in l)
    assert (e.value.line, e.value.field) == (line, "mission.cruise_speed_mps")
    assert f"bad.toml:{line}:" in str(e.value)
    # An override that breaks a field names the field, and the file's lines stay the file's.
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.run("scenarios/cf_pole_headon.toml", **{"mission.cruise_speed_mps": -2})
    assert e.value.field == "mission.cruise_speed_mps" and "override" in str(e.value)
    with pytest.raises(fcr.ScenarioError, match="obstacles"):
        fcr.run("scenarios/cf_pole_headon.toml", **{"obstacles[5].radius_m": 0.1})
    with pytest.raises(ValueError, match="detector"):
        fcr.run("scenarios/cf_pole_headon.toml", detector="nonsense")


def test_a_flight_steps_observes_and_takes_commands():
    f = fcr.Flight("scenarios/cf_waypoints.toml", seed=1)
    assert not f.step(10)
    o = f.observation()
    assert set(o) >= {"position", "velocity", "attitude_wxyz", "accel", "gyro", "phase"}
    assert o["position"].shape == (3,) and o["mocap_t"] <= o["t"]
    assert "true_position" in f.true_state() and "true_position" not in o
    assert f.observation_vector().shape == (fcr.OBS_LEN,)
    f.step(490)
    f.command_velocity([0.0, -0.5, 0.0])
    f.step(2000)
    assert abs(f.observation()["velocity"][1] + 0.5) < 0.15
    f.release()
    with pytest.raises(ValueError):
        f.command_velocity([math.nan, 0, 0])
    with pytest.raises(ValueError):
        f.command_attitude(9.8, [0, 0, 0, 0])
    with pytest.raises(ValueError, match="velocity commands only"):
        fcr.Flight("scenarios/tello_wall_0.toml").command_attitude(9.8, [1, 0, 0, 0])
    # A command of the wrong shape or type names the argument and what it takes.
    with pytest.raises(ValueError, match=r"velocity: expected 3 numbers, got 2"):
        f.command_velocity([0.0, 1.0])
    with pytest.raises(TypeError, match=r"velocity: expected a sequence of 3 numbers, got 5"):
        f.command_velocity(5)
    with pytest.raises(ValueError, match=r"velocity: expected 3 numbers, got 'abc'"):
        f.command_velocity("abc")
    with pytest.raises(ValueError, match=r"yaw: expected a number, got 'x'"):
        f.command_velocity([0.0, 0.0, 0.0], yaw="x")
    # No order to take a set's components in; strings and complex numbers are no velocity.
    with pytest.raises(TypeError, match=r"velocity: expected a sequence of 3 numbers"):
        f.command_velocity({0.0, 1.0, 2.0})
    for bad in (["1", "0", "0"], [1j, 0.0, 0.0]):
        with pytest.raises(ValueError, match=r"velocity: expected 3 numbers"):
            f.command_velocity(bad)
    f.command_velocity(np.array([0.0, 0.1, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match=r"attitude_wxyz: expected 4 numbers, got 3"):
        f.command_attitude(9.8, [1, 0, 0])
    with pytest.raises(ValueError, match=r"thrust_acc: expected a number, got None"):
        f.command_attitude(None, [1, 0, 0, 0])
    while not f.step(1000):
        pass
    done = json.dumps(f.outcome(), sort_keys=True)
    assert f.finished and json.loads(done)["steps"] == round(f.t / f.dt)
    # Past its end a flight steps no more and its outcome stands.
    assert f.step(1000) and json.dumps(f.outcome(), sort_keys=True) == done


def test_the_gym_env_passes_the_checker_and_resets_reproducibly():
    gym = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env
    from fcr.gym import RecoveryEnv
    env = RecoveryEnv("scenarios/envelope_cf_pole.toml")
    check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    assert np.array_equal(a, b)
    assert a[-1] >= 0  # the agent takes over after the first detection
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(np.zeros(3))
        total += r
        done = term or trunc
    assert "outcome" in info and math.isfinite(total)


def test_a_stop_falls_and_a_copy_of_a_stopped_flight_is_the_same():
    f = fcr.Flight("scenarios/cf_hover.toml", seed=3)
    f.step(1000)
    f.command_stop()
    f.step(300)
    # Falling with the motors off: the true vertical speed grows towards -g t.
    vz = f.true_state()["true_velocity"][2]
    assert vz < -1.5, vz
    g = copy.deepcopy(f)
    f.step(50)
    g.step(50)
    assert np.array_equal(f.true_state()["true_velocity"], g.true_state()["true_velocity"])
    with pytest.raises(ValueError, match="velocity commands only"):
        fcr.Flight("scenarios/tello_wall_0.toml").command_stop()


def test_the_attitude_action_reaches_the_vehicle():
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env
    from fcr.gym import RecoveryEnv
    env = RecoveryEnv("scenarios/envelope_cf_pole.toml", action="attitude")
    check_env(env, skip_render_check=True)
    env.reset(seed=1)
    # Level at hover thrust: the command sent is level, whatever the airframe does.
    env.step(np.array([9.81, 0.0, 0.0]))
    q = env._flight.observation()["attitude_command_wxyz"]
    assert abs(q[1]) < 1e-9 and abs(q[2]) < 1e-9
    env.step(np.array([9.81, 0.2, 0.0]))
    q = env._flight.observation()["attitude_command_wxyz"]
    tilt = math.acos(1 - 2 * (q[1] ** 2 + q[2] ** 2))
    assert abs(tilt - 0.2) < 1e-9, tilt


def test_the_vector_env_steps_flights_together_with_autoreset():
    pytest.importorskip("gymnasium")
    from fcr.gym import RecoveryVectorEnv
    env = RecoveryVectorEnv("scenarios/envelope_cf_pole.toml", num_envs=4)
    obs, info = env.reset(seed=3)
    assert obs.shape == (4, fcr.OBS_LEN) and (obs[:, -1] >= 0).all()
    obs2, _ = env.reset(seed=3)
    assert np.array_equal(obs, obs2)
    assert info["_seed"].all() and info["seed"].shape == (4,)
    ended = np.zeros(4, dtype=bool)
    for _ in range(3000):
        obs, r, term, trunc, info = env.step(np.zeros((4, 3)))
        assert obs.shape == (4, fcr.OBS_LEN) and r.shape == (4,)
        now = term | trunc
        # How each episode ended, for the envs that ended at this step (Gymnasium's masks).
        if now.any():
            assert np.array_equal(info["_crashed"], now) and np.array_equal(info["_reached_goal"], now)
            assert np.array_equal(info["crashed"] | info["reached_goal"], term)
            # The outcome of each episode that ended, as the single env gives it.
            assert np.array_equal(info["_outcome"], now)
            for i in range(4):
                o = info["outcome"][i]
                if now[i]:
                    assert o["seed"] == int(info["seed"][i]), o
                    assert o["survived"] == (not info["crashed"][i]), o
                    assert o["reached_goal"] == bool(info["reached_goal"][i]), o
                else:
                    assert o is None
        else:
            assert "crashed" not in info and "outcome" not in info
        ended |= now
        if ended.all():
            break
    assert ended.all()
    # The step after an episode's end starts the next one.
    obs, r, term, trunc, _ = env.step(np.zeros((4, 3)))
    assert np.isfinite(obs).all()


def test_the_batch_flies_each_flight_as_it_flies_alone():
    # The batch steps its flights in lockstep groups; each must be the flight alone, bit for bit.
    from fcr import _fcr
    path = "scenarios/envelope_cf_pole.toml"
    seeds = [11, 12, 13, 14, 15]
    batch = _fcr.FlightBatch(path, seeds)
    alone = [fcr.Flight(path, seed=s, monte_carlo=True) for s in seeds]
    nan = np.full((len(seeds), 3), np.nan)
    firsts = [None] * len(seeds)
    for period in range(120):
        active = [period % 3 != i % 3 for i in range(len(seeds))]
        obs, status = batch.step(nan, 10, active)
        for i, f in enumerate(alone):
            if active[i]:
                f.step(10)
            d = f.detections()
            if firsts[i] is None and d:
                firsts[i] = d[0]["t"]
            want = np.asarray(f.observation_vector(firsts[i]), dtype=np.float64)
            assert np.array_equal(obs[i], want), (period, i)
            assert status[i][0] == f.finished


def test_misuse_raises_a_clear_error_and_a_finished_flight_steps_no_further():
    import pickle
    from fcr.gym import RecoveryEnv, RecoveryVectorEnv
    # A ScenarioError survives pickling (a multiprocessing or AsyncVectorEnv worker's error).
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.run("scenarios/cf_hover.toml", duration_s=-1.0)
    e2 = pickle.loads(pickle.dumps(e.value))
    assert type(e2) is fcr.ScenarioError and e2.field == "duration_s"
    # An integer a scenario file cannot hold is refused, not turned into a float.
    with pytest.raises(fcr.ScenarioError, match="64-bit"):
        fcr.run("scenarios/sweep_cf_pole.toml", **{"monte_carlo.base_seed": 2**63})
    # A sweep does not let an override be replaced by its draws.
    with pytest.raises(fcr.ScenarioError, match="draws this field"):
        fcr.sweep("scenarios/sweep_cf_pole.toml", runs=2, **{"mission.cruise_speed_mps": 1.0})
    # A key that is no field path says so, naming it.
    for key in ("obstacles[-1].radius_m", "a..b", "start."):
        with pytest.raises(fcr.ScenarioError, match="not a field path"):
            fcr.run("scenarios/cf_hover.toml", **{key: 0.1})
    # The vehicle file is not an override.
    with pytest.raises(fcr.ScenarioError, match="cannot be overridden"):
        fcr.run("scenarios/cf_hover.toml", vehicle="../vehicles/tello.toml")
    # Stepping past the end returns at once.
    f = fcr.Flight("scenarios/cf_hover.toml")
    assert f.step(2**63) and f.finished
    t = f.t
    assert f.step(2**63) and f.t == t
    # A detector's 0 or NaN is no detection.
    for r in (0, 0.0, float("nan")):
        assert fcr.run("scenarios/cf_hover.toml", detector=lambda t, a, g, r=r: r)["detections"] == []
    # The vector env refuses a non-finite action instead of flying that env's own stack.
    env = RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros((2, 3)))
    env.reset(seed=1)
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))
    # The single env refuses a step after its episode ended.
    one = RecoveryEnv("scenarios/sweep_cf_pole.toml")
    one.reset(seed=3)
    done = False
    while not done:
        _, _, term, trunc, _ = one.step(np.zeros(3))
        done = term or trunc
    with pytest.raises(RuntimeError, match="ended"):
        one.step(np.zeros(3))
    # A command too large to mean anything is refused, not lost to an overflow.
    with pytest.raises(ValueError, match="within"):
        fcr.Flight("scenarios/tello_wall_0.toml").command_velocity([1e155, 0.0, 0.0])
    # Env settings that cannot work are refused when the env is made.
    with pytest.raises(ValueError, match="velocity commands only"):
        RecoveryEnv("scenarios/tello_wall_0.toml", action="attitude")
    with pytest.raises(ValueError, match="max_speed"):
        RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 2, max_speed=0)
    # A batch takes float32 arrays and nested lists as well as float64 arrays.
    b2 = fcr._fcr.FlightBatch("scenarios/cf_hover.toml", [1, 2])
    assert b2.step(np.zeros((2, 3), dtype=np.float32), 1)[0].shape == (2, fcr.OBS_LEN)
    assert b2.step([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], 1)[0].shape == (2, fcr.OBS_LEN)
    # An empty batch has observations of the documented width.
    b = fcr._fcr.FlightBatch("scenarios/cf_hover.toml", [])
    assert b.step(np.zeros((0, 3)), 1)[0].shape == (0, fcr.OBS_LEN)


def test_a_flight_made_in_one_thread_flies_in_another_as_it_does_alone():
    import threading
    made = {}
    t = threading.Thread(target=lambda: made.update(f=fcr.Flight("scenarios/cf_pole_headon.toml", seed=2)))
    t.start()
    t.join()
    f = made["f"]
    f.step(1500)
    alone = fcr.Flight("scenarios/cf_pole_headon.toml", seed=2)
    alone.step(1500)
    assert np.array_equal(f.observation_vector(), alone.observation_vector())


def test_the_vector_env_takes_overrides_as_the_single_env_does():
    from fcr.gym import RecoveryEnv, RecoveryVectorEnv
    over = {"vehicle.body.mass_kg": 0.030}
    vec = RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 1, **over)
    obs, info = vec.reset(seed=4)
    one = RecoveryEnv("scenarios/sweep_cf_pole.toml", **over)
    # The same draw: the vector env's first seed, flown by the single env with the overrides.
    f1 = fcr.Flight("scenarios/sweep_cf_pole.toml", seed=int(info["seed"][0]), monte_carlo=True, **over)
    f0 = fcr.Flight("scenarios/sweep_cf_pole.toml", seed=int(info["seed"][0]), monte_carlo=True)
    for f in (f0, f1):
        while not f.detections() and not f.finished:
            f.step(vec.ticks)
    assert np.array_equal(obs[0][:16], np.asarray(f1.observation_vector(f1.detections()[0]["t"]))[:16])
    assert not np.array_equal(obs[0][:16], np.asarray(f0.observation_vector(f0.detections()[0]["t"]))[:16])
    assert one.overrides == over


def test_a_detector_holding_its_own_flight_is_collected():
    import gc

    class Holder:
        flight = None

        def on_imu(self, t, accel, gyro):
            return None

    for _ in range(20):
        d = Holder()
        d.flight = fcr.Flight("scenarios/cf_hover.toml", detector=d)
        d.flight.step(10)
    del d
    gc.collect()
    assert not [o for o in gc.get_objects() if isinstance(o, Holder)]


def test_ctrl_c_stops_a_long_run_and_a_sweep():
    import signal
    import threading
    # A day of flight, and a sweep of every run a sweep may hold: Ctrl-C (SIGINT) 0.5 s in
    # ends each with KeyboardInterrupt instead of flying on to the end.
    for call in (
        lambda: fcr.run("scenarios/cf_hover.toml", duration_s=86400.0),
        lambda: fcr.sweep("scenarios/sweep_cf_pole.toml", runs=100_000_000, jobs=2),
    ):
        timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            call()
        timer.join()
    with pytest.raises(ValueError, match="runs: expected a whole number from 1 to 100000000"):
        fcr.sweep("scenarios/sweep_cf_pole.toml", runs=100_000_001)


def test_the_env_refuses_what_its_spaces_do_not_hold():
    from fcr.gym import RecoveryEnv, RecoveryVectorEnv
    env = RecoveryEnv("scenarios/cf_hover.toml", mode="full")
    env.reset(seed=0)
    # A wrong shape is not broadcast into a command.
    for bad in (0.5, np.array([0.5]), np.zeros((1, 3))):
        with pytest.raises(ValueError, match=r"expected shape \(3,\)"):
            env.step(bad)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf, 0.0, 0.0]))
    # Every action of the space is one the flight computer takes.
    with pytest.raises(ValueError, match="max_speed"):
        RecoveryEnv("scenarios/cf_hover.toml", max_speed=1e4)
    with pytest.raises(ValueError, match="max_speed: expected a number"):
        RecoveryEnv("scenarios/cf_hover.toml", max_speed="fast")
    with pytest.raises(ValueError, match="num_envs: expected a whole number"):
        RecoveryVectorEnv("scenarios/cf_hover.toml", "2")
    # The flight's own arguments are the env's, not scenario overrides.
    with pytest.raises(TypeError, match="seed: not an argument"):
        RecoveryEnv("scenarios/sweep_cf_pole.toml", seed=5)
    with pytest.raises(TypeError, match="detector: not an argument"):
        RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 2, detector=lambda t, a, g: 0.0)
    # An override of a field each episode's draw replaces is refused when the env is made.
    varied = {"mission.cruise_speed_mps": 1.0}
    with pytest.raises(fcr.ScenarioError, match=r"override `mission.cruise_speed_mps`.*monte_carlo.vary"):
        RecoveryEnv("scenarios/sweep_cf_pole.toml", **varied)
    with pytest.raises(fcr.ScenarioError, match=r"override `mission.cruise_speed_mps`.*monte_carlo.vary"):
        RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 2, **varied)
    # Start and goal at opposite ends of the 1000 m range: the observation is in the space.
    far = RecoveryEnv("scenarios/cf_hover.toml", mode="full",
                      **{"start.position_m": [-999.0, 0.0, 1.0], "mission.goal_m": [999.0, 0.0, 1.0]})
    obs, _ = far.reset(seed=0)
    assert far.observation_space.contains(obs), obs


def test_counts_and_thrusts_out_of_range_name_their_argument_and_the_env_is_registered():
    import gymnasium as gym
    import fcr.gym  # noqa: F401  (registers the environment)
    for call, name in (
        (lambda: fcr.run("scenarios/cf_hover.toml", seed=-1), "seed"),
        (lambda: fcr.sweep("scenarios/sweep_cf_pole.toml", runs=-3), "runs"),
        (lambda: fcr.sweep("scenarios/sweep_cf_pole.toml", runs=2, jobs=-1), "jobs"),
        (lambda: fcr.Flight("scenarios/cf_hover.toml").step(None), "n"),
        (lambda: fcr.run("scenarios/cf_hover.toml", seed=2**64), "seed"),
        (lambda: fcr.sweep("scenarios/sweep_cf_pole.toml", runs=2, jobs=2000), "jobs"),
    ):
        with pytest.raises(ValueError, match=f"{name}: expected a whole number"):
            call()
    with pytest.raises(ValueError, match="cannot pull"):
        fcr.Flight("scenarios/cf_hover.toml").command_attitude(-1.0, [1.0, 0.0, 0.0, 0.0])
    env = gym.make("fcr/Recovery-v0", scenario="scenarios/sweep_cf_pole.toml")
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    venv = gym.make_vec("fcr/Recovery-v0", 2, vectorization_mode="vector_entry_point",
                        scenario="scenarios/sweep_cf_pole.toml")
    obs, _ = venv.reset(seed=3)
    assert obs.shape == (2, fcr.OBS_LEN)


@pytest.mark.parametrize("example,arg", [
    ("examples/python_detector.py", "8"),
    ("examples/random_policy.py", "2"),
    ("examples/survival_curve.py", "8"),
])
def test_the_readme_examples_run(example, arg):
    """The examples the README points to exist and run to the end (small sizes)."""
    p = subprocess.run([sys.executable, str(ROOT / example), arg], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip(), f"{example} printed nothing"


def test_numpy_integers_are_whole_numbers_and_bools_are_not():
    rows = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=np.int64(2), duration_s=0.5)
    seed = rows["seed"][1]
    a = fcr.Flight("scenarios/sweep_cf_pole.toml", seed=np.uint64(seed), monte_carlo=True)
    b = fcr.Flight("scenarios/sweep_cf_pole.toml", seed=int(seed), monte_carlo=True)
    a.step(np.int32(50))
    b.step(50)
    assert np.array_equal(a.observation_vector(), b.observation_vector())
    for bad in (True, np.bool_(True), 1.0, "3"):
        with pytest.raises(ValueError, match="seed: expected a whole number"):
            fcr.Flight("scenarios/cf_hover.toml", seed=bad)


def test_the_observed_attitude_is_a_unit_quaternion_and_a_future_detection_is_refused():
    f = fcr.Flight("scenarios/cf_pole_headon.toml")
    for _ in range(300):
        f.step(10)
        q = np.asarray(f.observation_vector())[6:10]
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and np.all(np.abs(q) <= 1.0), q
    for bad in (math.nan, f.t + 1.0):
        with pytest.raises(ValueError, match="first_detection"):
            f.observation_vector(bad)


def test_every_scenario_error_carries_its_attributes():
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.run("scenarios/cf_hover.toml", **{"start.position_m": (0.0, 0.0, 1.0)})
    assert e.value.field == "start.position_m" and e.value.line is None and "tuple" in e.value.message
    with pytest.raises(fcr.ScenarioError) as e:
        fcr.sweep("scenarios/cf_hover.toml", runs=2)
    assert e.value.field == "monte_carlo" and e.value.file.endswith("cf_hover.toml")


def test_a_detector_returning_what_is_not_a_verdict_raises_naming_it():
    def pair(t, accel, gyro):
        return (False, 0.0)
    with pytest.raises(TypeError, match=r"detector `pair`: returned \(False, 0.0\) \(tuple\)"):
        fcr.run("scenarios/cf_hover.toml", detector=pair)


def test_the_velocity_action_holds_the_heading_the_agent_took_over():
    from fcr.gym import RecoveryEnv, RecoveryVectorEnv

    def heading(q):
        return math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))

    env = RecoveryEnv("scenarios/sweep_cf_pole.toml", mode="full")
    # The scenario draws the start yaw within ±45°: an episode that starts well off 0.
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        start = heading(obs[6:10])
        if abs(start) > 0.3:
            break
    assert abs(start) > 0.3, "a yawed start"
    for _ in range(100):
        obs, *_ = env.step(np.zeros(3))
    assert abs(heading(obs[6:10]) - start) < 0.05
    vec = RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 2, mode="full")
    obs, _ = vec.reset(seed=seed)
    starts = [heading(o[6:10]) for o in obs]
    assert max(abs(s) for s in starts) > 0.3, starts
    for _ in range(100):
        obs, *_ = vec.step(np.zeros((2, 3)))
    for o, s in zip(obs, starts):
        assert abs(heading(o[6:10]) - s) < 0.05


def test_render_mode_is_gymnasiums_keyword_and_none_is_the_only_one():
    import gymnasium as gym
    import fcr.gym  # noqa: F401  (registers fcr/Recovery-v0)
    env = gym.make("fcr/Recovery-v0", scenario="scenarios/sweep_cf_pole.toml", render_mode=None)
    assert env.unwrapped.render_mode is None
    with pytest.raises(ValueError, match="render_mode: expected None"):
        fcr.gym.RecoveryEnv("scenarios/sweep_cf_pole.toml", render_mode="human")


def test_arguments_of_the_wrong_type_are_named():
    from fcr.gym import MAX_ENVS, RecoveryEnv, RecoveryVectorEnv
    with pytest.raises(ValueError, match="monte_carlo: expected True or False, got 'yes'"):
        fcr.Flight("scenarios/cf_hover.toml", monte_carlo="yes")
    f = fcr.Flight(b"scenarios/cf_hover.toml")
    with pytest.raises(ValueError, match="first_detection: expected a number, got 'a'"):
        f.observation_vector("a")
    with pytest.raises(TypeError, match="path: expected the path of a scenario file, got 5"):
        fcr.run(5)
    with pytest.raises(TypeError, match="scenario: expected the path of a scenario file, got None"):
        RecoveryEnv(None)
    with pytest.raises(ValueError, match="max_tilt: expected 0 < max_tilt < pi/2 rad, got None"):
        RecoveryEnv("scenarios/sweep_cf_pole.toml", action="attitude", max_tilt=None)
    with pytest.raises(ValueError, match=f"num_envs: expected a whole number from 1 to {MAX_ENVS}"):
        RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 10**12)
    # A numpy float as max_speed is a float in the space (no overflow warning from the cast).
    env = RecoveryEnv("scenarios/sweep_cf_pole.toml", max_speed=np.float32(2))
    assert env.action_space.high[0] == 2.0


def test_a_detector_that_cannot_be_called_or_has_no_name_fails_when_the_flight_is_made():
    class NoMethod:
        on_imu = None

    class Unnamed:
        name = ""

        def on_imu(self, t, accel, gyro):
            return False

    with pytest.raises(ValueError, match="detector.on_imu: expected a method, got None"):
        fcr.Flight("scenarios/cf_hover.toml", detector=NoMethod)
    with pytest.raises(ValueError, match="detector.name: expected a name"):
        fcr.Flight("scenarios/cf_hover.toml", detector=Unnamed)
    with pytest.raises(ValueError, match="got 5"):
        fcr.run("scenarios/cf_hover.toml", detector=5)


def test_reset_options_reset_the_masked_envs_and_an_unknown_option_is_refused():
    pytest.importorskip("gymnasium")
    from fcr.gym import RecoveryEnv, RecoveryVectorEnv
    env = RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 3, mode="full")
    start, info = env.reset(seed=5)
    for _ in range(100):
        obs, *_ = env.step(np.full((3, 3), 0.5))
    # A second of flight at 0.5 m/s: far enough from the start to tell a restart.
    assert (np.linalg.norm(obs[:, 0:3] - start[:, 0:3], axis=1) > 0.3).all()
    seeds = info["seed"].copy()
    mask = np.array([False, True, False])
    obs2, info2 = env.reset(options={"reset_mask": mask})
    # The masked env starts a new episode (a new seed, back at its start); the others fly on.
    assert info2["seed"][1] != seeds[1] and np.array_equal(info2["seed"][[0, 2]], seeds[[0, 2]])
    assert np.array_equal(obs2[[0, 2]], obs[[0, 2]]) and not np.array_equal(obs2[1], obs[1])
    fresh, _ = RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 1, mode="full").reset(seed=5)
    assert np.allclose(obs2[1, 0:3], fresh[0, 0:3], atol=0.05), "back at the start"
    with pytest.raises(ValueError, match="reset_mask.*bool array of shape \\(3,\\)"):
        env.reset(options={"reset_mask": [1, 0, 0]})
    with pytest.raises(ValueError, match="unknown key\\(s\\) 'mask'; this environment takes 'reset_mask'"):
        env.reset(options={"mask": mask})
    with pytest.raises(RuntimeError, match="before a first reset"):
        RecoveryVectorEnv("scenarios/sweep_cf_pole.toml", 3).reset(options={"reset_mask": mask})
    single = RecoveryEnv("scenarios/sweep_cf_pole.toml", mode="full")
    single.reset(seed=1, options={})
    with pytest.raises(ValueError, match="unknown key\\(s\\) 'difficulty'; this environment takes none"):
        single.reset(options={"difficulty": 2})
    with pytest.raises(TypeError, match="options: expected a dict"):
        single.reset(options=[1])


class _Counting:
    """A detector that detects at its 40th sample: its count is its state (at module level, so
    that pickle finds it)."""
    name = "counting"

    def __init__(self):
        self.n = 0

    def on_imu(self, t, accel, gyro):
        self.n += 1
        return self.n == 40


def test_a_flight_copied_or_pickled_is_the_same_flight_and_goes_its_own_way():
    import copy
    import pickle
    import threading

    det = _Counting()
    f = fcr.Flight("scenarios/cf_pole_headon.toml", seed=3, detector=det)
    f.step(300)
    f.command_velocity([0.3, 0.0, 0.0])
    f.step(200)
    f.release()
    f.step(50)
    copies = [copy.deepcopy(f), pickle.loads(pickle.dumps(f))]
    for g in copies:
        assert g.t == f.t
        a, b = f.true_state(), g.true_state()
        assert all(np.array_equal(a[k], b[k]) for k in a)
        # The same detection (a Python detector's has no residual: NaN), at the same sample.
        [d], [e] = f.detections(), g.detections()
        assert (d["t"], d["test"]) == (e["t"], e["test"]) and np.array_equal(d["poc"], e["poc"])
    # The copies' detectors started from the instance as it was made, not shared with it.
    assert det.n == 55
    # They fly on alike, and apart from the original.
    copies[0].command_velocity([-0.3, 0.0, 0.0])
    for x in [f, *copies]:
        x.step(1000)
    assert copies[1].outcome() == f.outcome()
    assert not np.array_equal(copies[0].true_state()["true_position"], f.true_state()["true_position"])

    class Locked:
        name = "locked"

        def __init__(self):
            self.lock = threading.Lock()

        def on_imu(self, t, accel, gyro):
            return False

    g = fcr.Flight("scenarios/cf_hover.toml", detector=Locked())
    with pytest.raises(TypeError, match="cannot copy the flight of .*cannot be deep-copied"):
        copy.deepcopy(g)


def test_the_env_deep_copies_mid_episode():
    pytest.importorskip("gymnasium")
    import copy
    from fcr.gym import RecoveryEnv
    env = RecoveryEnv("scenarios/sweep_cf_pole.toml")
    env.reset(seed=2)
    for _ in range(5):
        env.step(np.array([0.2, 0.0, 0.0]))
    twin = copy.deepcopy(env)
    for _ in range(20):
        a = env.step(np.array([0.0, 0.3, 0.0]))
        b = twin.step(np.array([0.0, 0.3, 0.0]))
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        if a[2] or a[3]:
            break
