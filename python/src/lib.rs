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
mod flight_core;

use batch::FlightBatch;
use detector::{DetectorChoice, Raised, take_raised};
use flight_core::FlightCore;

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
