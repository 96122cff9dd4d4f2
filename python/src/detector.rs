//! Detectors for a flight: a built-in one by name, or one written in Python.

use super::*;

/// Names of outside tests, kept for the life of the process (one per distinct name).
fn intern(name: &str) -> &'static str {
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut set = NAMES.get_or_init(Default::default).lock().unwrap();
    if let Some(n) = set.get(name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_string().into_boxed_str());
    set.insert(n);
    n
}

/// The first error a Python detector raised in a flight: the flight stops at once, and the call
/// that flew it raises it.
pub(crate) type Raised = Arc<Mutex<Option<PyErr>>>;

/// A detector written in Python: a callable `f(t, accel, gyro)` per IMU sample, or an object
/// with `on_imu(t, accel, gyro)` (and optionally `on_thrust_command(t, thrust_acc)` and a
/// `name`). A true result is a detection; a number (other than 0 or NaN) is its statistic as
/// well.
struct PyDetector {
    obj: Py<PyAny>,
    method: bool,
    thrust: bool,
    name: &'static str,
    raised: Raised,
}

impl PyDetector {
    fn record(&self, e: PyErr) {
        let mut r = self.raised.lock().unwrap();
        if r.is_none() {
            *r = Some(e);
        }
    }

    fn failed(&self) -> bool {
        self.raised.lock().unwrap().is_some()
    }
}

impl Detector for PyDetector {
    fn name(&self) -> &str {
        self.name
    }

    fn on_thrust_command(&mut self, t: f64, thrust_acc: f64) {
        if !self.thrust || self.failed() {
            return;
        }
        Python::attach(|py| {
            if let Err(e) = self
                .obj
                .call_method1(py, "on_thrust_command", (t, thrust_acc))
            {
                self.record(e);
            }
        });
    }

    fn on_imu(&mut self, s: &ImuSample) -> Option<Detection> {
        if self.failed() {
            return None;
        }
        let a = (s.accel_body.x, s.accel_body.y, s.accel_body.z);
        let g = (s.gyro_body.x, s.gyro_body.y, s.gyro_body.z);
        let r = Python::attach(|py| -> PyResult<Option<f64>> {
            let out = if self.method {
                self.obj.call_method1(py, "on_imu", (s.t, a, g))?
            } else {
                self.obj.call1(py, (s.t, a, g))?
            };
            let out = out.bind(py);
            if out.is_none() {
                return Ok(None);
            }
            if let Ok(b) = out.extract::<bool>() {
                return Ok(b.then_some(f64::NAN));
            }
            // A number is a detection when it is true in Python's sense (not 0) and a number
            // at all (not NaN): its statistic.
            if let Ok(x) = out.extract::<f64>() {
                return Ok((x != 0.0 && !x.is_nan()).then_some(x));
            }
            // Anything else (a tuple, a string, an array) is true in Python's sense more often
            // than not: a detection at every sample is no way to learn of a wrong return.
            Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "detector `{}`: returned {} ({}): expected True or False, a number (its statistic; 0 and NaN are no detection) or None",
                self.name,
                out.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
                out.get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |n| n.to_string()),
            )))
        });
        match r {
            Ok(Some(x)) => Some(Detection::of(s, Test::Named(self.name), x, f64::NAN)),
            Ok(None) => None,
            Err(e) => {
                self.record(e);
                None
            }
        }
    }
}

/// The detector a flight uses: a built-in name, a Python callable or object (a class is made
/// anew for each flight), or the scenario's own.
pub(crate) enum DetectorChoice {
    Scenario,
    Named(String),
    Python(Py<PyAny>),
}

impl DetectorChoice {
    pub(crate) fn from_arg(d: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        Ok(match d {
            None => Self::Scenario,
            Some(d) if d.is_none() => Self::Scenario,
            Some(d) => match d.extract::<String>() {
                Ok(name) => Self::Named(name),
                Err(_) => Self::Python(d.clone().unbind()),
            },
        })
    }

    /// The scenario with a built-in choice applied (validated).
    pub(crate) fn apply(&self, sc: &mut Scenario) -> PyResult<()> {
        if let Self::Named(n) = self {
            fcr::config::override_detector(sc, Some(n), None)
                .map_err(|m| PyValueError::new_err(format!("detector: {m}")))?;
        }
        Ok(())
    }

    /// A flight of `sc` with `seed` and this detector; the errors a Python detector raises go
    /// to `raised`.
    pub(crate) fn flight(
        &self,
        py: Python<'_>,
        sc: &Scenario,
        seed: u64,
        raised: &Raised,
    ) -> PyResult<Flight> {
        self.flight_and_detector(py, sc, seed, raised)
            .map(|(f, _)| f)
    }

    /// The flight, and the Python detector object it calls (if any).
    pub(crate) fn flight_and_detector(
        &self,
        py: Python<'_>,
        sc: &Scenario,
        seed: u64,
        raised: &Raised,
    ) -> PyResult<(Flight, Option<Py<PyAny>>)> {
        let Self::Python(obj) = self else {
            return Ok((Flight::new(sc, seed), None));
        };
        let obj = obj.bind(py);
        let inst = if obj.is_instance_of::<PyType>() {
            obj.call0()?
        } else {
            obj.clone()
        };
        let method = inst.hasattr("on_imu")?;
        if !method && !inst.is_callable() {
            return Err(PyValueError::new_err(format!(
                "detector: expected a built-in name, a callable f(t, accel, gyro), or an object with on_imu(t, accel, gyro), got {}",
                inst.repr().map_or_else(|_| "?".into(), |r| r.to_string())
            )));
        }
        // Its methods are called at every sample: one that cannot be called fails now.
        for m in ["on_imu", "on_thrust_command"] {
            if let Ok(f) = inst.getattr(m)
                && (method || m == "on_thrust_command")
                && !f.is_callable()
            {
                return Err(PyValueError::new_err(format!(
                    "detector.{m}: expected a method, got {}",
                    f.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                )));
            }
        }
        // Its `name`, else its function's or class's: the name the outcome's detections carry,
        // which must not pass for a built-in detector's.
        let name = match inst.getattr("name") {
            Ok(n) => n.extract::<String>().map_err(|_| {
                PyValueError::new_err(format!(
                    "detector.name: expected a string, got {}",
                    n.get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |t| t.to_string())
                ))
            })?,
            Err(e) if !e.is_instance_of::<pyo3::exceptions::PyAttributeError>(py) => return Err(e),
            Err(_) => inst
                .getattr("__name__")
                .or_else(|_| inst.get_type().getattr("__name__"))
                .and_then(|n| n.extract::<String>())
                .unwrap_or_else(|_| "python".into()),
        };
        if name.trim().is_empty() {
            return Err(PyValueError::new_err(
                "detector.name: expected a name its detections can carry, got an empty string",
            ));
        }
        let test = fcr_controllers::detector::Test::BUILT_IN_NAMES.contains(&name.as_str());
        if test || name == "none" || fcr_controllers::detector::names().contains(&name.as_str()) {
            return Err(PyValueError::new_err(format!(
                "detector: its name `{name}` (its `name` attribute, else its function's or class's name) is a built-in {}'s; give it another (a `name` attribute), so that its detections cannot pass for the built-in one's",
                if test { "test" } else { "detector" }
            )));
        }
        let d = PyDetector {
            thrust: method && inst.hasattr("on_thrust_command")?,
            obj: inst.clone().unbind(),
            method,
            name: intern(&name),
            raised: raised.clone(),
        };
        let mut sc = sc.clone();
        sc.detector = name;
        Ok((
            Flight::with_detector(&sc, seed, Some(Box::new(d))),
            Some(inst.unbind()),
        ))
    }

    pub(crate) fn is_python(&self) -> bool {
        matches!(self, Self::Python(_))
    }
}

/// The error a Python detector raised, once.
pub(crate) fn take_raised(raised: &Raised) -> PyResult<()> {
    match raised.lock().unwrap().take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
