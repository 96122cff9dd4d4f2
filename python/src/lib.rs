//! The Python module `fcr._fcr`: runs, sweeps and a stepping flight of the testbed, with
//! detectors written in Python. The Rust work runs without the GIL; a Python detector takes
//! it for each sample it sees. `python/fcr/__init__.py` is the public face.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use fcr::flight::{ExternalCommand, Flight};
use fcr::sweep::output::{fields, header};
use fcr::sweep::{run_seed, scenario_for_seed, scenario_with, scenario_with_overrides};
use fcr::{InputError, Scenario};
use fcr_controllers::detector::{Detection, Detector, Test};
use fcr_controllers::messages::{AttitudeTarget, ImuSample};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyType};
use rayon::prelude::*;

mod batch;
mod detector;

use batch::FlightBatch;
use detector::{DetectorChoice, Raised, take_raised};

// Named by its importable module, so that it pickles (a multiprocessing worker's error).
create_exception!(
    fcr._fcr,
    ScenarioError,
    PyValueError,
    "A scenario or vehicle file, or an override of it, is not valid: `file`, `line`, `column`, \
     `field` and `message` say where and why."
);

/// A `fcr.ScenarioError` with the message `text` and the attributes every one carries.
fn with_attributes(
    py: Python<'_>,
    text: String,
    file: Option<String>,
    location: Option<(usize, usize)>,
    field: Option<&str>,
    message: &str,
) -> PyErr {
    let err = ScenarioError::new_err(text);
    let v = err.value(py);
    let (line, column) = location.unzip();
    let _ = v.setattr("file", file);
    let _ = v.setattr("line", line);
    let _ = v.setattr("column", column);
    let _ = v.setattr("field", field);
    let _ = v.setattr("message", message);
    err
}

fn scenario_error(py: Python<'_>, e: &InputError) -> PyErr {
    with_attributes(
        py,
        e.to_string(),
        Some(e.file.display().to_string()),
        e.location,
        e.field.as_deref(),
        &e.message,
    )
}

/// A `fcr.ScenarioError` of no line of a file (an override's, or the scenario's as a whole):
/// `text` its message (`line` and `column` None).
fn unplaced_error(py: Python<'_>, file: Option<&Path>, field: Option<&str>, text: String) -> PyErr {
    let file = file.map(|f| f.display().to_string());
    with_attributes(py, text.clone(), file, None, field, &text)
}

/// A Python value as a TOML value (numbers, booleans, strings, lists of them).
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = v.extract::<bool>() {
        return Ok(toml::Value::Boolean(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    // A Python int beyond TOML's 64-bit integers would silently become a float.
    if v.is_instance_of::<pyo3::types::PyInt>() {
        return Err(unplaced_error(
            v.py(),
            None,
            Some(key),
            format!(
                "override `{key}`: the integer {v} is outside the 64-bit range of a scenario file (-2**63 to 2**63 - 1)"
            ),
        ));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(l) = v.cast::<PyList>() {
        return l
            .iter()
            .map(|x| toml_value(key, &x))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    Err(unplaced_error(
        v.py(),
        None,
        Some(key),
        format!(
            "override `{key}`: expected a number, a boolean, a string or a list of them, got {}",
            v.get_type().name()?
        ),
    ))
}

/// Refuse an override of a field the scenario's `[monte_carlo.vary]` draws: each draw would
/// replace it without a word.
fn not_varied(sc: &Scenario, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    let (Some(mc), Some(o)) = (&sc.monte_carlo, overrides) else {
        return Ok(());
    };
    for k in o.keys() {
        let k: String = k.extract()?;
        if mc.vary.iter().any(|(p, _)| *p == k) {
            return Err(unplaced_error(
                o.py(),
                Some(&sc.path),
                Some(&k),
                format!(
                    "override `{k}`: the scenario's [monte_carlo.vary] draws this field for every run; take it out of the table, or do not override it"
                ),
            ));
        }
    }
    Ok(())
}

/// The scenario at `path` with the overrides (dotted path -> value) applied.
fn load(
    py: Python<'_>,
    path: &std::path::Path,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Scenario> {
    let sc = fcr::load_scenario(path).map_err(|e| scenario_error(py, &e))?;
    let Some(o) = overrides.filter(|o| !o.is_empty()) else {
        return Ok(sc);
    };
    let mut pairs = Vec::new();
    for (k, v) in o.iter() {
        let k: String = k.extract()?;
        let v = toml_value(&k, &v)?;
        pairs.push((k, v));
    }
    let pairs: Vec<(&str, toml::Value)> =
        pairs.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    scenario_with_overrides(&sc, &pairs).map_err(|e| scenario_error(py, &e))
}

/// Ticks stepped between two looks at Ctrl-C: about 4 s of flight at 1 kHz, some 20 ms of
/// computing (giving up and taking back the GIL between them costs microseconds).
const STEP_CHUNK: u64 = 4096;

/// The scenario at `path` with the overrides and a built-in detector choice applied, and the
/// choice.
fn prepare(
    py: Python<'_>,
    path: &std::path::Path,
    detector: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<(Scenario, DetectorChoice)> {
    let mut sc = load(py, path, overrides)?;
    let choice = DetectorChoice::from_arg(detector)?;
    choice.apply(&mut sc)?;
    Ok((sc, choice))
}

fn outcome_json(f: &Flight) -> String {
    serde_json::to_string(&f.outcome()).expect("outcome serializes")
}

/// The most worker threads a sweep takes, as on the command line.
const MAX_JOBS: usize = fcr::sweep::MAX_JOBS;

/// Fly `f` to its end, or until `stop` is set (looked at every tick: a Python detector can
/// make a tick last as long as it likes). With `raised`, a Python detector's error ends the
/// flight at once and sets `stop` (the other flights of a sweep stop too: its error is the
/// answer).
fn fly_to_end(f: &mut Flight, stop: &AtomicBool, raised: Option<&Raised>) {
    while !f.finished() && !stop.load(Ordering::Relaxed) {
        f.step();
        if raised.is_some_and(|r| r.lock().is_ok_and(|e| e.is_some())) {
            stop.store(true, Ordering::Relaxed);
            return;
        }
    }
}

/// Run `work` on a thread of its own while this one waits with the GIL released, looking for
/// Ctrl-C (Python sees signals on the main thread only) every 50 ms; on one, set `stop`, wait
/// for `work` to wind down and raise the interrupt.
fn interruptible<T: Send>(
    py: Python<'_>,
    stop: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let out = work();
            done.store(true, Ordering::Release);
            out
        });
        loop {
            py.detach(|| {
                for _ in 0..10 {
                    if done.load(Ordering::Acquire) {
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
            });
            if done.load(Ordering::Acquire) {
                break;
            }
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                py.detach(|| {
                    let _ = worker.join();
                });
                return Err(e);
            }
        }
        Ok(worker.join().expect("the flight thread does not panic"))
    })
}

/// Fly `path` once; the outcome as JSON (the fields of `fcr run --json`).
#[pyfunction]
#[pyo3(signature = (path, seed=None, detector=None, overrides=None))]
fn run_json(
    py: Python<'_>,
    path: PathBuf,
    seed: Option<u64>,
    detector: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let (sc, choice) = prepare(py, &path, detector, overrides)?;
    let seed = seed.unwrap_or(sc.seed);
    let raised = Raised::default();
    let mut f = choice.flight(py, &sc, seed, &raised)?;
    let stop = AtomicBool::new(false);
    let watch = choice.is_python().then_some(&raised);
    let out = interruptible(py, &stop, || {
        fly_to_end(&mut f, &stop, watch);
        outcome_json(&f)
    })?;
    take_raised(&raised)?;
    Ok(out)
}

/// Run the sweep of `path`'s `[monte_carlo]` table: (columns, rows) of `runs.csv`, in run
/// order, as text.
#[pyfunction]
#[pyo3(signature = (path, runs=None, jobs=0, detector=None, overrides=None))]
fn sweep_rows(
    py: Python<'_>,
    path: PathBuf,
    runs: Option<u64>,
    jobs: usize,
    detector: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<(Vec<String>, Vec<Vec<String>>)> {
    let (sc, choice) = prepare(py, &path, detector, overrides)?;
    not_varied(&sc, overrides)?;
    if overrides.is_some_and(|o| o.contains("seed").unwrap_or(false)) {
        return Err(unplaced_error(py, Some(&path), Some("seed"),
            "override `seed`: a sweep's runs take their seeds from the scenario's monte_carlo.base_seed (run i's from it and i), not from `seed`; override `monte_carlo.base_seed` instead".into(),
        ));
    }
    let Some(mc) = sc.monte_carlo.clone() else {
        return Err(unplaced_error(
            py,
            Some(&path),
            Some("monte_carlo"),
            format!("{}: a sweep needs a [monte_carlo] table", path.display()),
        ));
    };
    if jobs > MAX_JOBS {
        return Err(PyValueError::new_err(format!(
            "jobs: expected 0 (one per core) to {MAX_JOBS} worker threads, got {jobs}"
        )));
    }
    let n = runs.unwrap_or(mc.runs);
    if n == 0 || n > fcr::config::MAX_RUNS {
        return Err(PyValueError::new_err(format!(
            "runs: expected 1 to {} runs, got {n}",
            fcr::config::MAX_RUNS
        )));
    }
    let stop = AtomicBool::new(false);
    let params: Vec<String> = mc.vary.iter().map(|(p, _)| p.clone()).collect();
    let damage = fcr::sweep::output::damage_columns(&sc);
    let raised = Raised::default();
    let one = |i: u64| -> fcr::sweep::RunResult {
        let seed = run_seed(mc.base_seed, i);
        let values = fcr::sweep::sample_params(&mc, seed);
        let outcome = match scenario_with(&sc, &values) {
            Err(e) => Err(e.to_string()),
            Ok(s) => {
                let f = if choice.is_python() {
                    Python::attach(|py| choice.flight(py, &s, seed, &raised))
                } else {
                    Ok(Flight::new(&s, seed))
                };
                match f {
                    Ok(mut f) => {
                        fly_to_end(&mut f, &stop, choice.is_python().then_some(&raised));
                        Ok(f.outcome())
                    }
                    Err(e) => {
                        let msg = e.to_string();
                        let mut r = raised.lock().unwrap();
                        if r.is_none() {
                            *r = Some(e);
                        }
                        Err(msg)
                    }
                }
            }
        };
        fcr::sweep::RunResult {
            index: i,
            seed,
            params: values,
            outcome,
        }
    };
    let rows = interruptible(py, &stop, || -> Result<Vec<Vec<String>>, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| e.to_string())?;
        // Only the rows flown are kept, in run order: nothing is set aside for the runs asked
        // for before they fly. After a stop, the runs left are not flown (and no row is
        // returned).
        Ok(pool.install(|| {
            (0..n)
                .into_par_iter()
                .filter_map(|i| (!stop.load(Ordering::Relaxed)).then(|| fields(&one(i), damage)))
                .collect()
        }))
    })?;
    take_raised(&raised)?;
    let rows = rows.map_err(PyRuntimeError::new_err)?;
    Ok((header(&params, damage), rows))
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

fn quat<'py>(py: Python<'py>, q: &UnitQuaternion<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &[q.w, q.i, q.j, q.k])
}

fn unit_quat(wxyz: [f64; 4]) -> PyResult<UnitQuaternion<f64>> {
    // Scaled by its largest component first, so that a huge quaternion's norm cannot overflow.
    let scale = wxyz.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let w = if scale.is_finite() && scale > 0.0 {
        wxyz.map(|x| x / scale)
    } else {
        wxyz
    };
    let q = Quaternion::new(w[0], w[1], w[2], w[3]);
    if !(scale > 1e-9 && q.coords.iter().all(|x| x.is_finite())) {
        return Err(PyValueError::new_err(format!(
            "attitude: expected a finite non-zero quaternion (w, x, y, z), got {wxyz:?}"
        )));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// Largest velocity command component (m/s): far past any vehicle's speed (a run past
/// 100 m/s has diverged), far below where a norm overflows.
const MAX_COMMAND_SPEED: f64 = 1e3;

/// Per flight of a batch: finished, crashed, reached the goal, detected.
type Status = (bool, bool, bool, bool);

/// A flight's observation vector, status and first detection time after a batch step.
type Stepped = ([f64; OBS_LEN], Status, Option<f64>);

/// Length of [`obs_vector`].
const OBS_LEN: usize = 17;

/// What the ground computer sees, as one vector: position relative to the goal (3), velocity
/// (3) and attitude (w, x, y, z) from mocap, the latest IMU telemetry's specific force (3) and
/// body rate (3), and the time since the first detection (s; -1 before it).
fn obs_vector(f: &Flight, first_detection: Option<f64>) -> [f64; OBS_LEN] {
    let o = f.observation();
    let mut v = [0.0; OBS_LEN];
    if let Some(m) = o.mocap {
        let d = m.pos_world - f.goal();
        v[0..3].copy_from_slice(d.as_slice());
        v[3..6].copy_from_slice(m.vel_world.as_slice());
        // A unit quaternion, each component within [-1, 1]: the noisy attitude drifts off
        // unit length by parts in 1e8, which would leave the observation's bounds.
        let q = m.q_world_body.into_inner();
        let n = q.norm();
        for (x, c) in v[6..10].iter_mut().zip([q.w, q.i, q.j, q.k]) {
            *x = (c / n).clamp(-1.0, 1.0);
        }
    }
    if let Some(s) = o.imu {
        v[10..13].copy_from_slice(s.accel_body.as_slice());
        v[13..16].copy_from_slice(s.gyro_body.as_slice());
    }
    v[16] = first_detection.map_or(-1.0, |t0| o.t - t0);
    v
}

/// A flight stepped from Python.
#[pyclass(module = "fcr._fcr")]
struct FlightCore {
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

#[pymodule]
fn _fcr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("OBS_LEN", OBS_LEN)?;
    m.add("MAX_JOBS", MAX_JOBS)?;
    m.add("MAX_RUNS", fcr::config::MAX_RUNS)?;
    m.add_function(wrap_pyfunction!(run_json, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_rows, m)?)?;
    m.add_class::<FlightCore>()?;
    m.add_class::<FlightBatch>()?;
    Ok(())
}
