//! A sweep's Rerun recordings: selected runs flown again with a recorder, and the summary
//! recording of every run by outcome.

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{RunResult, RunSelection, SweepError, output, scenario_with, sweep_run};
use crate::closed_loop::run;
use crate::config::Scenario;
use crate::viz::RerunSink;

/// A sweep's recordings: the selected runs as they finish, then the summary; what failed.
pub(super) struct Recordings<'a> {
    sink: &'a RerunSink,
    selection: RunSelection,
    /// Recordings that could not be written whole to their file (a live viewer that went away
    /// costs a warning only).
    failed: AtomicUsize,
    /// Set once the file has failed (a full disk): its writer has stopped, and every later
    /// recording would wait to be given up, so none is made.
    file_broken: AtomicBool,
}

impl<'a> Recordings<'a> {
    pub(super) fn new(sink: &'a RerunSink, selection: RunSelection) -> Self {
        Self {
            sink,
            selection,
            failed: AtomicUsize::new(0),
            file_broken: AtomicBool::new(false),
        }
    }

    fn failure(&self, what: &str, e: &str) {
        if self.sink.is_file() {
            self.failed.fetch_add(1, Ordering::Relaxed);
            self.file_broken.store(true, Ordering::Relaxed);
        }
        let _ = writeln!(std::io::stderr(), "warning: Rerun recording of {what}: {e}");
    }

    /// Record run `r` if it is selected (and the file still writes).
    pub(super) fn run(&self, sc: &Scenario, r: &RunResult) {
        if self.selection.picks(r)
            && !self.file_broken.load(Ordering::Relaxed)
            && let Err(e) = record(sc, r, self.sink)
        {
            self.failure(&format!("run {}", r.index), &e);
        }
    }

    /// Record the summary of every run in `out`'s runs.csv; the recordings that failed.
    pub(super) fn finish(self, sc: &Scenario, out: &std::path::Path) -> Result<usize, SweepError> {
        if self.file_broken.load(Ordering::Relaxed) {
            eprintln!(
                "warning: after a recording could not be written, the later runs and the summary were not recorded"
            );
        } else {
            let (_, rows) = output::read_runs(&out.join("runs.csv")).map_err(SweepError::Run)?;
            if let Err(e) = record_summary(sc, self.sink, &rows) {
                self.failure("the summary", &e);
            }
        }
        Ok(self.failed.into_inner())
    }
}

/// Fly run `r` again with a Rerun recorder (the run is deterministic, so it is the same flight).
fn record(sc: &Scenario, r: &RunResult, sink: &crate::viz::RerunSink) -> Result<(), String> {
    let s = scenario_with(sc, &r.params).map_err(|e| e.to_string())?;
    let opts = crate::viz::VizOptions {
        visual_hz: 100.0,
        run_index: r.index,
    };
    let mut rec = crate::viz::RerunRecorder::open(sink, &s, r.seed, opts)?;
    run(&s, r.seed, &mut rec);
    rec.finish()
}

/// At most this many runs are drawn in the summary recording (every k-th beyond).
const SUMMARY_MAX_RUNS: usize = 3000;

/// Keeps a run's center of mass every 20 ms.
#[derive(Default)]
struct PathKeeper {
    path: Vec<[f32; 3]>,
    last: f64,
}

impl crate::closed_loop::Observer for PathKeeper {
    fn on_tick(&mut self, v: &crate::closed_loop::TickView<'_>) {
        if self.path.is_empty() || v.state.t - self.last >= 0.02 - 1e-9 {
            let p = v.state.pos_world;
            self.path.push([p.x as f32, p.y as f32, p.z as f32]);
            self.last = v.state.t;
        }
    }
}

/// The summary recording of a sweep: every run (flown again: runs are deterministic) drawn by
/// outcome in one scene, and outcome and latency against impact speed
/// ([`crate::viz::record_envelope`]).
fn record_summary(
    sc: &Scenario,
    sink: &crate::viz::RerunSink,
    rows: &[output::Row],
) -> Result<(), String> {
    let mut idx: Vec<u64> = rows
        .iter()
        .filter_map(|r| r.get("index")?.parse().ok())
        .collect();
    idx.sort_unstable();
    let step = idx.len().div_ceil(SUMMARY_MAX_RUNS).max(1);
    let picked: Vec<u64> = idx.into_iter().step_by(step).collect();
    let runs: Vec<crate::viz::SummaryRun> = picked
        .par_iter()
        .filter_map(|&i| {
            let (s, seed) = sweep_run(sc, i).ok()?;
            let mut keep = PathKeeper::default();
            let o = run(&s, seed, &mut keep);
            let first = o.collisions.first();
            let latency_s = first.and_then(|c| {
                o.detections
                    .iter()
                    .find(|d| d.t >= c.t - 1e-9 && d.t - c.t <= crate::outcome::DETECTION_WINDOW_S)
                    .map(|d| d.t - c.t)
            });
            Some(crate::viz::SummaryRun {
                index: i,
                path: keep.path,
                contact: first.map(|c| {
                    (
                        [c.point[0] as f32, c.point[1] as f32, c.point[2] as f32],
                        c.speed,
                    )
                }),
                latency_s,
                survived: o.survived,
                reached_goal: o.reached_goal,
                landed: o.final_phase == "landed",
            })
        })
        .collect();
    crate::viz::record_envelope(sc, sink, &runs)
}
