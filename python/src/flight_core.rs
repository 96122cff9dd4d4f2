//! One flight stepped from Python (`fcr.Flight`'s core).

use super::*;

/// A flight stepped from Python.
#[pyclass(module = "fcr._fcr")]
pub(crate) struct FlightCore {
    flight: Option<Flight>,
    raised: Raised,
    python_detector: bool,
    /// The Python detector the flight calls, seen by the garbage collector: a detector that
    /// holds this flight is a cycle it can then collect.
    detector_obj: Option<Py<PyAny>>,
}

impl FlightCore {
    fn get(&self) -> &Flight {
        self.flight
            .as_ref()
            .expect("a flight is always present outside a step")
    }
}

#[pymethods]
impl FlightCore {
    /// A flight of `path` (with `overrides`); `monte_carlo=True` draws the scenario's
    /// `[monte_carlo]` table with the seed first (a sweep run's draw).
    #[new]
    #[pyo3(signature = (path, seed=None, detector=None, overrides=None, monte_carlo=false))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        seed: Option<u64>,
        detector: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
        monte_carlo: bool,
    ) -> PyResult<Self> {
        let (mut sc, choice) = prepare(py, &path, detector, overrides)?;
        let seed = seed.unwrap_or(sc.seed);
        if monte_carlo {
            not_varied(&sc, overrides)?;
            sc = scenario_for_seed(&sc, seed).map_err(|e| scenario_error(py, &e))?;
        }
        let raised = Raised::default();
        let (flight, detector_obj) = choice.flight_and_detector(py, &sc, seed, &raised)?;
        Ok(Self {
            flight: Some(flight),
            raised,
            python_detector: choice.is_python(),
            detector_obj,
        })
    }

    fn __traverse__(&self, visit: pyo3::PyVisit<'_>) -> Result<(), pyo3::PyTraverseError> {
        if let Some(o) = &self.detector_obj {
            // Two references to it: this one, and the flight's detector's (while the flight is
            // here; a step holds the object borrowed, and the collector skips it then).
            visit.call(o)?;
            if self.flight.is_some() {
                visit.call(o)?;
            }
        }
        Ok(())
    }

    fn __clear__(&mut self) {
        // Garbage: dropping the flight drops its detector's reference.
        self.flight = None;
        self.detector_obj = None;
    }

    /// Advance `n` physics ticks (fewer if the flight ends); returns whether it has ended.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<bool> {
        let mut f = self.flight.take().expect("flight present");
        let mut left = n;
        // In chunks, so that Ctrl-C and a detector's error are seen between them; never past
        // the flight's end.
        while left > 0 && !f.finished() && !self.raised.lock().unwrap().is_some() {
            let k = left.min(STEP_CHUNK);
            left -= k;
            let (raised, watch) = (self.raised.clone(), self.python_detector);
            let ticks = move |mut f: Flight| {
                for _ in 0..k {
                    // A detector that raised stops the steps at once: its error is the answer.
                    if f.finished() || (watch && raised.lock().unwrap().is_some()) {
                        break;
                    }
                    f.step();
                }
                f
            };
            f = if self.python_detector && k < 64 {
                // A few ticks with a Python detector: cheaper without giving up the GIL.
                ticks(f)
            } else {
                py.detach(move || ticks(f))
            };
            if let Err(e) = py.check_signals() {
                self.flight = Some(f);
                return Err(e);
            }
        }
        let done = f.finished();
        self.flight = Some(f);
        take_raised(&self.raised)?;
        Ok(done)
    }

    /// Whether the flight has ended.
    #[getter]
    fn finished(&self) -> bool {
        self.get().finished()
    }

    /// Simulated time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.get().true_state().t
    }

    /// Physics step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.get().dt()
    }

    /// Whether the vehicle has crashed.
    #[getter]
    fn crashed(&self) -> bool {
        self.get().crashed()
    }

    /// Whether the vehicle has reached the goal and held it.
    #[getter]
    fn reached_goal(&self) -> bool {
        self.get().reached_goal()
    }

    /// The goal (m, world).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.get().goal())
    }

    /// Ground-computer rate (Hz): how often a command can change.
    #[getter]
    fn control_hz(&self) -> f64 {
        self.get().scenario().vehicle.stack.rates.offboard_hz
    }

    /// Physics rate (Hz).
    #[getter]
    fn physics_hz(&self) -> f64 {
        self.get().scenario().physics_hz
    }

    /// The detections so far: a list of dicts (t, test, residual, poc).
    fn detections<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for d in self.get().detections() {
            let x = PyDict::new(py);
            x.set_item("t", d.t)?;
            x.set_item("test", d.test)?;
            x.set_item("residual", d.residual)?;
            x.set_item("poc", d.poc.map(|p| vec3(py, &p)))?;
            l.append(x)?;
        }
        Ok(l)
    }

    /// What the ground computer has received: mocap, IMU telemetry, the commands sent, the
    /// detections and the supervisor's phase. No true state.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.get().observation();
        let d = PyDict::new(py);
        d.set_item("t", o.t)?;
        d.set_item("mocap_t", o.mocap.map(|m| m.t))?;
        d.set_item("position", o.mocap.map(|m| vec3(py, &m.pos_world)))?;
        d.set_item("velocity", o.mocap.map(|m| vec3(py, &m.vel_world)))?;
        d.set_item("attitude_wxyz", o.mocap.map(|m| quat(py, &m.q_world_body)))?;
        d.set_item("imu_t", o.imu.map(|s| s.t))?;
        d.set_item("accel", o.imu.map(|s| vec3(py, &s.accel_body)))?;
        d.set_item("gyro", o.imu.map(|s| vec3(py, &s.gyro_body)))?;
        d.set_item(
            "thrust_acc_command",
            o.attitude_command.map(|a| a.thrust_acc),
        )?;
        d.set_item(
            "attitude_command_wxyz",
            o.attitude_command.map(|a| quat(py, &a.q_world_body)),
        )?;
        d.set_item(
            "velocity_command",
            o.velocity_command.map(|v| vec3(py, &v.vel_world)),
        )?;
        d.set_item("detections", o.detections)?;
        d.set_item("phase", o.phase.name())?;
        Ok(d)
    }

    /// The observation as one vector (see `fcr.OBS_FIELDS`); `first_detection` is the time of
    /// the first detection, if any.
    #[pyo3(signature = (first_detection=None))]
    fn observation_vector<'py>(
        &self,
        py: Python<'py>,
        first_detection: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.get().observation().t;
        if let Some(t0) = first_detection
            && !(t0.is_finite() && t0 <= t + 1e-9)
        {
            return Err(PyValueError::new_err(format!(
                "first_detection: expected the time of a detection so far (s, at most t = {t}), got {t0}"
            )));
        }
        Ok(PyArray1::from_slice(
            py,
            &obs_vector(self.get(), first_detection),
        ))
    }

    /// The simulated true state (what no sensor reports): position, velocity, attitude,
    /// body rate.
    fn true_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.get().true_state();
        let d = PyDict::new(py);
        d.set_item("t", s.t)?;
        d.set_item("true_position", vec3(py, &s.pos_world))?;
        d.set_item("true_velocity", vec3(py, &s.vel_world))?;
        d.set_item("true_attitude_wxyz", quat(py, &s.q_world_body))?;
        d.set_item("true_body_rate", vec3(py, &s.omega_body))?;
        Ok(d)
    }

    /// Command a world velocity (m/s) and heading (rad) from the next ground-computer step on.
    #[pyo3(signature = (velocity, yaw=0.0))]
    fn command_velocity(&mut self, velocity: [f64; 3], yaw: f64) -> PyResult<()> {
        if !velocity.iter().chain([&yaw]).all(|x| x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "velocity: expected finite numbers, got {velocity:?}, yaw {yaw}"
            )));
        }
        // Beyond, the command's norm overflows downstream and the command is lost.
        if velocity.iter().any(|v| v.abs() > MAX_COMMAND_SPEED) {
            return Err(PyValueError::new_err(format!(
                "velocity: expected components within ±{MAX_COMMAND_SPEED} m/s, got {velocity:?}"
            )));
        }
        let f = self.flight.as_mut().expect("flight present");
        f.command(Some(ExternalCommand::Velocity {
            vel_world: Vector3::from(velocity),
            yaw,
        }));
        Ok(())
    }

    /// Command an attitude (w, x, y, z, body to world) and collective thrust per unit mass
    /// (m/s²) as they are (low-level vehicles).
    fn command_attitude(&mut self, thrust_acc: f64, attitude_wxyz: [f64; 4]) -> PyResult<()> {
        // Propellers push and cannot pull; beyond what the rotors give, the mixer saturates as
        // on the vehicle.
        if !(thrust_acc.is_finite() && thrust_acc >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "thrust_acc: expected a finite thrust per unit mass >= 0 m/s² (rotors push, they cannot pull), got {thrust_acc}"
            )));
        }
        let q = unit_quat(attitude_wxyz)?;
        let f = self.flight.as_mut().expect("flight present");
        if f.scenario().vehicle.params.interface == fcr_sim::params::Interface::Velocity {
            return Err(PyValueError::new_err(format!(
                "command_attitude: {} takes velocity commands only; use command_velocity",
                f.scenario().vehicle.params.name
            )));
        }
        f.command(Some(ExternalCommand::Attitude(AttitudeTarget {
            thrust_acc,
            q_world_body: q,
        })));
        Ok(())
    }

    /// Stop the motors (the Crazyflie's stop setpoint; low-level vehicles) until an attitude
    /// command or `release`.
    fn command_stop(&mut self) -> PyResult<()> {
        let f = self.flight.as_mut().expect("flight present");
        if f.scenario().vehicle.params.interface == fcr_sim::params::Interface::Velocity {
            return Err(PyValueError::new_err(format!(
                "command_stop: {} takes velocity commands only; use command_velocity",
                f.scenario().vehicle.params.name
            )));
        }
        f.command(Some(ExternalCommand::Stop));
        Ok(())
    }

    /// Hand command back to the built-in stack.
    fn release(&mut self) {
        if let Some(f) = self.flight.as_mut() {
            f.command(None);
        }
    }

    /// The outcome so far, as JSON (final once finished).
    fn outcome_json(&self) -> String {
        outcome_json(self.get())
    }
}
