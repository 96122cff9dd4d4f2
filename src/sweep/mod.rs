//! Monte Carlo sweeps: many runs of one scenario with parameters drawn from the `[monte_carlo]`
//! table, in parallel, reproducible, resumable and shardable.
//!
//! Run i's seed derives from (base seed, i) only, and so do its parameters (drawn from the
//! run's own Monte Carlo stream): results depend on neither the number of threads nor the shard.
//! Rows are appended to `runs.csv` and flushed as runs finish; a killed sweep resumes from its
//! directory without losing or repeating runs.

pub mod dir;
pub mod output;
mod plots;
mod range_ends;
mod record;
pub mod stats;
mod variation;

pub use output::{RunsFile, merge, read_runs, write_reports};
pub use range_ends::{CHECKED_DRAWS, refused_draws, refused_range_ends};
use record::Recordings;
pub use stats::{Summary, summary};
use variation::reparsed;
pub use variation::{scenario_for_seed, scenario_with, scenario_with_overrides};

/// Rates with confidence intervals.
pub mod stats_rate {
    pub use super::stats::Rate;
}

use std::io::{IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use rand_distr::{Distribution, Normal, Uniform};

use crate::closed_loop::{NoObserver, run};
use crate::config::{Dist, MonteCarlo, Scenario};
use crate::flight::{Flight, Flights};
use crate::outcome::Outcome;

/// The seed of run `i` of a sweep with `base` seed (SplitMix64 of both).
pub fn run_seed(base: u64, i: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    mix(base ^ mix(i))
}

/// The parameter values of the run with `seed`, in the order of `mc.vary`.
pub fn sample_params(mc: &MonteCarlo, seed: u64) -> Vec<f64> {
    let mut rng = fcr_sim::rng::stream(seed, fcr_sim::rng::Stream::MonteCarlo);
    mc.vary
        .iter()
        .map(|(_, d)| match d {
            Dist::Uniform { min, max } => {
                if max > min {
                    Uniform::new_inclusive(*min, *max)
                        .expect("validated bounds")
                        .sample(&mut rng)
                } else {
                    *min
                }
            }
            Dist::Normal {
                mean,
                std,
                min,
                max,
            } => {
                let x = if *std > 0.0 {
                    Normal::new(*mean, *std)
                        .expect("validated std")
                        .sample(&mut rng)
                } else {
                    *mean
                };
                x.clamp(*min, *max)
            }
            Dist::Choice(v) => v[rand::RngExt::random_range(&mut rng, 0..v.len())],
        })
        .collect()
}

/// One finished run: its index, seed, parameter values and outcome (or why it could not run).
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Index of the run in the sweep.
    pub index: u64,
    /// Its seed.
    pub seed: u64,
    /// The varied parameters' values.
    pub params: Vec<f64>,
    /// The outcome, or the input error of these parameter values.
    pub outcome: Result<Outcome, String>,
}

/// The scenario and seed of run `i` of the sweep of `sc`.
pub fn sweep_run(sc: &Scenario, i: u64) -> Result<(Scenario, u64), String> {
    if sc.monte_carlo.is_none() {
        return Err("the scenario has no [monte_carlo] table".into());
    }
    // Runs are indexed from 0 and a sweep holds at most MAX_RUNS of them.
    if i >= crate::config::MAX_RUNS {
        return Err(format!(
            "run {i} is in no sweep: expected an index from 0 to {} (a sweep holds at most {} runs)",
            crate::config::MAX_RUNS - 1,
            crate::config::MAX_RUNS
        ));
    }
    let (seed, params) = draw(sc, i);
    let s = scenario_with(sc, &params).map_err(|e| e.to_string())?;
    Ok((s, seed))
}

/// Run `i`'s seed and parameter values (from the base seed and `i` only).
fn draw(sc: &Scenario, i: u64) -> (u64, Vec<f64>) {
    let mc = sc.monte_carlo.as_ref();
    let seed = mc.map_or(sc.seed.wrapping_add(i), |m| run_seed(m.base_seed, i));
    (seed, mc.map_or(Vec::new(), |m| sample_params(m, seed)))
}

/// Run `i` of the sweep of `sc`.
pub fn run_one(sc: &Scenario, i: u64) -> RunResult {
    let (seed, params) = draw(sc, i);
    let outcome = scenario_with(sc, &params)
        .map(|s| run(&s, seed, &mut NoObserver))
        .map_err(|e| e.to_string());
    RunResult {
        index: i,
        seed,
        params,
        outcome,
    }
}

/// Flights each sweep worker keeps in lockstep. rapier's fixed cost per step is shared among
/// them: a free body costs 1.7 us a step alone, 0.25 us among 32 and 0.22 us among 64 (on the
/// reference machine). Measured on whole sweeps (`python/benchmarks/throughput.py --before`:
/// 1000 runs of `sweep_cf_pole`, 2 jobs, best of 3 to 6, interleaved), 64 ran 1.02 to 1.07
/// times as many world-steps a second as 32 in four measurements, and 128 0.94 and 0.95 times as
/// many as 64 in two: past 64 the flights' state outgrows the cores' caches.
pub const LOCKSTEP_FLIGHTS: usize = 64;

/// Fly the runs `next_run` hands out, up to `width` at a time in one [`Flights`] lockstep,
/// reporting each as it ends (an input error at once). Every run is the one [`run_one`] flies.
pub fn run_lockstep(
    sc: &Scenario,
    mut next_run: impl FnMut() -> Option<u64>,
    width: usize,
    mut report: impl FnMut(RunResult),
) {
    let mut flights = Flights::new();
    let mut meta: Vec<(u64, u64, Vec<f64>)> = Vec::new();
    let mut more = true;
    loop {
        while more && flights.len() < width.max(1) {
            let Some(i) = next_run() else {
                more = false;
                break;
            };
            let (seed, params) = draw(sc, i);
            match scenario_with(sc, &params) {
                Ok(s) => {
                    flights.push(Flight::new(&s, seed));
                    meta.push((i, seed, params));
                }
                Err(e) => report(RunResult {
                    index: i,
                    seed,
                    params,
                    outcome: Err(e.to_string()),
                }),
            }
        }
        if flights.is_empty() {
            return;
        }
        flights.step();
        for j in (0..flights.len()).rev() {
            if flights.flights()[j].finished() {
                let f = flights.swap_remove(j);
                let (index, seed, params) = meta.swap_remove(j);
                report(RunResult {
                    index,
                    seed,
                    params,
                    outcome: Ok(f.outcome()),
                });
            }
        }
    }
}

/// Worker threads for `asked` jobs (0: one per core) and `runs` runs to do: no more workers
/// than runs, as each flies whole runs and idle threads only cost their start (thousands of
/// them, seconds).
fn workers(asked: usize, runs: u64) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let asked = if asked == 0 { cores } else { asked };
    asked.min(usize::try_from(runs).unwrap_or(usize::MAX).max(1))
}

/// The most worker threads a sweep takes (`--jobs`): far more than the cores of any machine,
/// few enough that a mistyped count fails at once rather than starting a hundred thousand.
pub const MAX_JOBS: usize = 1024;

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Number of runs (default: the scenario's `monte_carlo.runs`).
    pub runs: Option<u64>,
    /// Worker threads (0: one per core).
    pub jobs: usize,
    /// Output directory.
    pub out: PathBuf,
    /// Continue a sweep that was stopped.
    pub resume: bool,
    /// Shard k of n (1-based): runs with index % n == k - 1.
    pub shard: (u64, u64),
    /// Send selected runs to Rerun, each as its own recording, plus a summary recording.
    pub rerun: Option<(crate::viz::RerunSink, RunSelection)>,
}

/// Which runs of a sweep go to Rerun.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunSelection {
    /// Runs that did not survive.
    Failures,
    /// Every run.
    All,
    /// Every n-th run by index.
    Every(u64),
    /// No run: only the summary recording.
    None,
}

impl std::str::FromStr for RunSelection {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "failures" => Ok(Self::Failures),
            "all" => Ok(Self::All),
            "none" => Ok(Self::None),
            _ => match s.strip_prefix("every:").map(str::parse::<u64>) {
                Some(Ok(n)) if n > 0 => Ok(Self::Every(n)),
                _ => Err(format!(
                    "expected failures, all, none or every:N (N > 0), got `{s}`"
                )),
            },
        }
    }
}

impl RunSelection {
    fn picks(self, r: &RunResult) -> bool {
        match self {
            Self::All => true,
            Self::Every(n) => r.index.is_multiple_of(n),
            Self::Failures => r.outcome.as_ref().is_ok_and(|o| !o.survived),
            Self::None => false,
        }
    }
}

/// Parse `K/N` (1 <= K <= N).
pub fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected K/N, got `{s}`"))?;
    let k: u64 = k
        .trim()
        .parse()
        .map_err(|_| format!("expected K/N with integers, got `{s}`"))?;
    let n: u64 = n
        .trim()
        .parse()
        .map_err(|_| format!("expected K/N with integers, got `{s}`"))?;
    if n == 0 || k == 0 || k > n {
        return Err(format!("expected 1 <= K <= N, got `{s}`"));
    }
    Ok((k, n))
}

/// Set (by the first Ctrl-C of `fcr sweep`) to stop a sweep gracefully: no new run starts; runs
/// in flight finish and are written.
pub static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// What a sweep did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Swept {
    /// Runs written (this invocation).
    pub runs: usize,
    /// Physics steps those runs simulated: world-steps, one vehicle's world advanced one dt.
    pub world_steps: u64,
    /// Rerun recordings (of runs, and the summary) that could not be written whole to their
    /// file (a live viewer that went away costs a warning only).
    pub recordings_failed: usize,
}

/// Why a sweep ended with an error.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepError {
    /// It could not start: the scenario, `--out` or what `--out` holds cannot be used (bad
    /// input: no `[monte_carlo]`, `--out` a file, another sweep's directory, a second writer,
    /// a `runs.csv` it cannot read).
    Setup(String),
    /// It started and could not go on (a failed write).
    Run(String),
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepError::Setup(m) | SweepError::Run(m) => f.write_str(m),
        }
    }
}

impl From<SweepError> for String {
    fn from(e: SweepError) -> String {
        e.to_string()
    }
}

/// `runs.csv` of the sweep in `opts.out`, its fingerprint written or checked: new, or the
/// rows of a resume, none beyond the `runs` asked for (they would be summarized with them).
fn open_runs_file(
    sc: &Scenario,
    mc: &MonteCarlo,
    opts: &SweepOptions,
    runs: u64,
) -> Result<RunsFile, SweepError> {
    let path = opts.out.join("runs.csv");
    let has_rows = path.exists();
    if !has_rows && let Some(name) = dir::reports_of_no_sweep(&opts.out) {
        return Err(SweepError::Setup(format!(
            "--out {}: it holds {name}, which the sweep's reports would overwrite, and is no sweep's directory (no {}): choose a new or empty directory",
            opts.out.display(),
            dir::FINGERPRINT
        )));
    }
    if opts.resume || !has_rows {
        dir::check_or_write_fingerprint(&opts.out, &dir::fingerprint(sc, opts.shard), has_rows)
            .map_err(SweepError::Setup)?;
    }
    let names: Vec<String> = mc.vary.iter().map(|(p, _)| p.clone()).collect();
    let file = RunsFile::open(
        &path,
        &names,
        output::damage_columns(sc),
        opts.resume,
        |i| run_seed(mc.base_seed, i),
    )
    .map_err(SweepError::Setup)?;
    if let Some(&max) = file.done.iter().filter(|&&i| i >= runs).max() {
        let asked = match opts.runs {
            Some(r) => format!("--runs {r}"),
            None => format!("the scenario's {} runs", mc.runs),
        };
        return Err(SweepError::Setup(format!(
            "{} holds runs up to index {max}, beyond {asked}: resume with --runs {} or more, or choose another --out",
            path.display(),
            max + 1
        )));
    }
    Ok(file)
}

/// Run (or resume) a sweep; returns the runs done in this call (fewer than asked when
/// [`STOP`] was set) and the world-steps they simulated.
pub fn sweep(sc: &Scenario, opts: &SweepOptions) -> Result<Swept, SweepError> {
    let mc = sc.monte_carlo.as_ref().ok_or_else(|| {
        SweepError::Setup(format!(
            "{}: the scenario has no [monte_carlo] table",
            sc.path.display()
        ))
    })?;
    let runs = opts.runs.unwrap_or(mc.runs);
    let _lock = dir::take_out_dir(&opts.out, "the sweep").map_err(SweepError::Setup)?;
    let mut file = open_runs_file(sc, mc, opts, runs)?;
    let (k, n) = opts.shard;
    // The runs to do are never listed: memory stays flat in the run count.
    let in_shard = |i: u64| i % n == k - 1;
    let shard_runs = if runs >= k { (runs - k) / n + 1 } else { 0 };
    let done = std::mem::take(&mut file.done);
    let already = done.iter().filter(|&&i| i < runs && in_shard(i)).count() as u64;
    // The shard's runs in order, handed out one at a time to the workers.
    let next = std::sync::atomic::AtomicU64::new(0);
    let take = || loop {
        let j = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let i = (k - 1).checked_add(j.checked_mul(n)?)?;
        if i >= runs {
            return None;
        }
        if !done.contains(&i) {
            return Some(i);
        }
    };
    let progress = Progress::new(shard_runs - already);
    let jobs = workers(opts.jobs, shard_runs - already);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| SweepError::Run(format!("cannot start {jobs} worker threads: {e}")))?;
    let (tx, rx) = mpsc::channel::<RunResult>();
    let mut write_error = None;
    let mut written = 0;
    let mut world_steps = 0;
    // A failed write (full disk, lost file) starts no new run.
    let abort = std::sync::atomic::AtomicBool::new(false);
    let recordings = opts
        .rerun
        .as_ref()
        .map(|(sink, sel)| Recordings::new(sink, *sel));
    let stopped = || {
        STOP.load(std::sync::atomic::Ordering::Relaxed)
            || abort.load(std::sync::atomic::Ordering::Relaxed)
    };
    std::thread::scope(|scope| {
        scope.spawn(|| {
            pool.broadcast(|_| {
                let tx = tx.clone();
                let next_run = || if stopped() { None } else { take() };
                run_lockstep(sc, next_run, LOCKSTEP_FLIGHTS, |r| {
                    if let Some(rec) = &recordings {
                        rec.run(sc, &r);
                    }
                    let _ = tx.send(r);
                });
            });
            drop(tx);
        });
        for r in rx {
            if write_error.is_none() {
                match file.append(&r) {
                    Ok(()) => {
                        written += 1;
                        world_steps += r.outcome.as_ref().map_or(0, |o| o.steps);
                    }
                    Err(e) => {
                        abort.store(true, std::sync::atomic::Ordering::Relaxed);
                        write_error = Some(e);
                    }
                }
            }
            progress.inc();
        }
    });
    progress.finish();
    if let Some(e) = write_error {
        return Err(SweepError::Run(format!(
            "{e}; stopped: the {} run(s) written before are intact in {} (a half-written last line is dropped on resume); make room and continue with --resume",
            done.len() + written,
            opts.out.join("runs.csv").display()
        )));
    }
    let recordings_failed = match recordings {
        Some(rec) => rec.finish(sc, &opts.out)?,
        None => 0,
    };
    Ok(Swept {
        runs: written,
        world_steps,
        recordings_failed,
    })
}

/// Progress on a terminal (indicatif) or as plain lines.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    done: std::sync::atomic::AtomicU64,
    start: std::time::Instant,
}

impl Progress {
    fn new(total: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}",
                )
                .expect("valid template"),
            );
            b
        });
        Self {
            bar,
            total,
            done: 0.into(),
            start: std::time::Instant::now(),
        }
    }

    fn inc(&self) {
        let d = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let step = (self.total / 10).max(1);
                if d.is_multiple_of(step) || d == self.total {
                    let rate = d as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
                    // A progress line that cannot be written (stderr on a full disk) is not
                    // worth the sweep: the rows and the reports still are.
                    let _ = writeln!(
                        std::io::stderr(),
                        "{d}/{} runs, {rate:.1} runs/s",
                        self.total
                    );
                }
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// The output directory's files after a sweep or a merge.
pub fn finish_dir(dir: &Path) -> Result<Summary, String> {
    let (names, rows) = read_runs(&dir.join("runs.csv"))?;
    write_reports(dir, &names, &rows)
}
