//! Flights stepped together for vector environments.

use super::*;

/// N flights stepped together in Rust, for vector environments: velocity commands in,
/// observation vectors out, one call per control period. The flights are split into one group
/// per worker thread, and each group is stepped in lockstep (one rapier pipeline for its
/// flights, [`fcr::Flights`]); flight `i` is slot `i / G` of group `i % G`.
#[pyclass(module = "fcr._fcr")]
pub(crate) struct FlightBatch {
    groups: Vec<fcr::Flights>,
    first: Vec<Option<f64>>,
    /// The heading each flight's velocity commands hold (rad): its mocap heading when they
    /// began (`None` while the built-in stack flies it).
    held: Vec<Option<f64>>,
}

impl FlightBatch {
    fn slot(&self, i: usize) -> (usize, usize) {
        let g = self.groups.len().max(1);
        (i % g, i / g)
    }
}

#[pymethods]
impl FlightBatch {
    /// `seeds` flights of `path`, each drawn from its `[monte_carlo]` table with its seed.
    #[new]
    #[pyo3(signature = (path, seeds, overrides=None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        seeds: Vec<u64>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let sc = load(py, &path, overrides)?;
        not_varied(&sc, overrides)?;
        let flights = seeds
            .iter()
            .map(|&s| {
                scenario_for_seed(&sc, s)
                    .map(|x| Flight::new(&x, s))
                    .map_err(|e| scenario_error(py, &e))
            })
            .collect::<PyResult<Vec<_>>>()?;
        let n = flights.len();
        let g = rayon::current_num_threads().clamp(1, n.max(1));
        let mut groups: Vec<fcr::Flights> = (0..g).map(|_| fcr::Flights::new()).collect();
        for (i, f) in flights.into_iter().enumerate() {
            groups[i % g].push(f);
        }
        Ok(Self {
            first: vec![None; n],
            held: vec![None; n],
            groups,
        })
    }

    /// Replace flight `i` by a new one of `path` (with `overrides`) drawn with `seed` (an
    /// episode's reset).
    #[pyo3(signature = (path, i, seed, overrides=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        path: PathBuf,
        i: usize,
        seed: u64,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<()> {
        let sc = load(py, &path, overrides)?;
        not_varied(&sc, overrides)?;
        let x = scenario_for_seed(&sc, seed).map_err(|e| scenario_error(py, &e))?;
        if i >= self.first.len() {
            return Err(PyValueError::new_err(format!(
                "flight {i} of {}",
                self.first.len()
            )));
        }
        let (g, k) = self.slot(i);
        self.groups[g].replace(k, Flight::new(&x, seed));
        self.first[i] = None;
        self.held[i] = None;
        Ok(())
    }

    /// Step the flights `ticks` ticks (those with `active` false, if given, stay where they
    /// are); `velocities` (N x 3, m/s) commands the flights whose row is finite, the others fly
    /// their built-in stack. Returns the observation vectors (N x 17) and, per flight,
    /// (finished, crashed, reached goal, detected).
    #[pyo3(signature = (velocities, ticks, active=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        velocities: numpy::PyArrayLike2<'py, f64, numpy::AllowTypeChange>,
        ticks: u64,
        active: Option<Vec<bool>>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<Status>)> {
        let n = self.first.len();
        let active = active.unwrap_or_else(|| vec![true; n]);
        if active.len() != n {
            return Err(PyValueError::new_err(format!(
                "active: expected {n} flags, got {}",
                active.len()
            )));
        }
        let v = velocities.as_array();
        if v.shape() != [n, 3] {
            return Err(PyValueError::new_err(format!(
                "velocities: expected shape ({n}, 3), got {:?}",
                v.shape()
            )));
        }
        if let Some(x) = v
            .iter()
            .find(|x| x.is_finite() && x.abs() > MAX_COMMAND_SPEED)
        {
            return Err(PyValueError::new_err(format!(
                "velocities: expected components within ±{MAX_COMMAND_SPEED} m/s (or NaN for the built-in stack), got {x}"
            )));
        }
        let cmds: Vec<Option<Vector3<f64>>> = v
            .rows()
            .into_iter()
            .map(|r| {
                let x = Vector3::new(r[0], r[1], r[2]);
                x.iter().all(|c| c.is_finite()).then_some(x)
            })
            .collect();
        // A flight taken over holds the heading it has then (as the single environment does).
        for (i, cmd) in cmds.iter().enumerate() {
            if cmd.is_none() {
                self.held[i] = None;
            } else if self.held[i].is_none() {
                let (g, k) = self.slot(i);
                let f = self.groups[g].get_mut(k).expect("slot in range");
                self.held[i] = Some(
                    f.observation()
                        .mocap
                        .map_or(0.0, |m| m.q_world_body.euler_angles().2),
                );
            }
        }
        let g = self.groups.len().max(1);
        let first = &self.first;
        let held = &self.held;
        let per_group: Vec<Vec<Stepped>> = py.detach(|| {
            self.groups
                .par_iter_mut()
                .enumerate()
                .map(|(gi, group)| {
                    // Flight i of the batch is slot k of group i % g with i = k g + gi.
                    let index = |k: usize| k * g + gi;
                    let mut t0: Vec<Option<f64>> =
                        (0..group.len()).map(|k| first[index(k)]).collect();
                    for k in 0..group.len() {
                        let f = group.get_mut(k).expect("slot in range");
                        f.command(cmds[index(k)].map(|vel_world| ExternalCommand::Velocity {
                            vel_world,
                            yaw: held[index(k)].unwrap_or(0.0),
                        }));
                    }
                    for _ in 0..ticks {
                        // Nothing left to fly in this group: the rest of the ticks are no-ops.
                        if group
                            .flights()
                            .iter()
                            .enumerate()
                            .all(|(k, f)| f.finished() || !active[index(k)])
                        {
                            break;
                        }
                        group.step_where(|k| active[index(k)]);
                        for (k, f) in group.flights().iter().enumerate() {
                            if t0[k].is_none() && !f.detections().is_empty() {
                                t0[k] = Some(f.detections()[0].t);
                            }
                        }
                    }
                    group
                        .flights()
                        .iter()
                        .enumerate()
                        .map(|(k, f)| {
                            (
                                obs_vector(f, t0[k]),
                                (f.finished(), f.crashed(), f.reached_goal(), t0[k].is_some()),
                                t0[k],
                            )
                        })
                        .collect()
                })
                .collect()
        });
        let mut out: Vec<([f64; OBS_LEN], Status)> = Vec::with_capacity(n);
        for i in 0..n {
            let (obs, status, t0) = per_group[i % g][i / g];
            self.first[i] = t0;
            out.push((obs, status));
        }
        let flat: Vec<f64> = out.iter().flat_map(|(o, _)| o.iter().copied()).collect();
        // (N, 17) even for N = 0.
        let obs = PyArray1::from_vec(py, flat)
            .reshape([n, OBS_LEN])
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((obs, out.into_iter().map(|(_, s)| s).collect()))
    }

    /// Flight `i`'s outcome as JSON (as `Flight.outcome_json`; a flight still flying reports
    /// what it has so far).
    fn outcome_json(&self, i: usize) -> PyResult<String> {
        if i >= self.first.len() {
            return Err(PyValueError::new_err(format!(
                "flight {i} of {}",
                self.first.len()
            )));
        }
        let (g, k) = self.slot(i);
        let f = self.groups[g].flights().get(k).expect("slot in range");
        Ok(super::outcome_json(f))
    }

    /// Number of flights.
    fn __len__(&self) -> usize {
        self.first.len()
    }
}
