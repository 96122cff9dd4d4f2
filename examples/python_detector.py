"""A collision detector in Python, scored on a sweep beside the built-in `consistency`.

    python examples/python_detector.py [RUNS]
"""
import sys

import fcr


class Jerk:
    """Fires when the horizontal specific force jumps by more than 25 m/s² between two
    telemetry samples (a blow arrives within one sample; vibration rarely moves that much)."""
    name = "jerk"

    def __init__(self):
        self.prev = None

    def on_imu(self, t, accel, gyro):
        a = (accel[0] ** 2 + accel[1] ** 2) ** 0.5
        jump = 0.0 if self.prev is None else abs(a - self.prev)
        self.prev = a
        return jump if jump > 25.0 else None


runs = int(sys.argv[1]) if len(sys.argv) > 1 else 100
for det in (Jerk, "consistency"):
    df = fcr.sweep("scenarios/sweep_cf_pole.toml", runs=runs, detector=det)
    hit = df[df.collided]
    print(f"{getattr(det, 'name', det):12s} detection {hit.detected.mean():6.1%}  "
          f"median latency {1e3 * hit.latency_s.median():4.0f} ms  "
          f"false positives {df.false_positives.sum():3d}  survival {hit.survived.mean():6.1%}")
