//! The performance section's sweeps: one job, all jobs, and one-job sweeps side by side, in
//! alternating rounds.

use std::time::Instant;

use super::{Options, load};
use crate::config::Scenario;
use crate::sweep::stats::median;
use crate::sweep::{SweepOptions, sweep};

/// One sweep of `runs` runs with `jobs` threads into a scratch directory; its wall time (s)
/// and the world-steps it simulated.
fn timed_sweep(sc: &Scenario, runs: u64, jobs: usize, tag: &str) -> Result<(f64, u64), String> {
    let dir = std::env::temp_dir().join(format!("fcr-throughput-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let t0 = Instant::now();
    let r = sweep(
        sc,
        &SweepOptions {
            runs: Some(runs),
            jobs,
            out: dir.clone(),
            resume: false,
            shard: (1, 1),
            rerun: None,
        },
    );
    let t = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    match r? {
        done if (done.runs as u64) < runs => Err(format!(
            "interrupted while timing sweeps ({} of {runs} runs)",
            done.runs
        )),
        done => Ok((t, done.world_steps)),
    }
}

/// Rounds the three measurements alternate in: the machine's speed drifts over seconds, and
/// sweeps timed one after the other carry that drift into their ratios; the median of each
/// over alternating rounds does not.
const ROUNDS: usize = 5;

/// The rounds of a run: [`ROUNDS`], one for `--quick`.
pub(super) fn rounds(quick: bool) -> usize {
    if quick { 1 } else { ROUNDS }
}

/// Sweep throughput: the same runs with one job and with every core, and the machine's own
/// ceiling: as many independent one-job sweeps at once as there are workers, each of the same
/// runs; each the median wall time of [`ROUNDS`] alternating rounds. Returns (runs, jobs,
/// seconds, world-steps) for the first two, (runs in all, workers, seconds of the slowest,
/// world-steps in all) for the last.
pub(super) fn throughput(o: &Options) -> Result<Vec<(usize, usize, f64, u64)>, String> {
    let sc = load(o, "sweep_cf_pole.toml")?;
    let runs = if o.quick { 8 } else { 300 };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = if o.jobs == 0 { cores } else { o.jobs };
    let mut times: [Vec<f64>; 3] = Default::default();
    let mut steps = [0u64; 3];
    for _ in 0..rounds(o.quick) {
        let one = timed_sweep(&sc, runs, 1, "one")?;
        let all = timed_sweep(&sc, runs, jobs, "all")?;
        // `jobs` independent sweeps of `runs` each, concurrently: the throughput these cores
        // give to workers that share nothing.
        let apart = std::thread::scope(|s| {
            let handles: Vec<_> = (0..jobs)
                .map(|k| {
                    let sc = &sc;
                    s.spawn(move || timed_sweep(sc, runs, 1, &format!("apart{k}")))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err("a worker panicked".into())))
                .collect::<Result<Vec<(f64, u64)>, String>>()
        })?;
        let slowest = apart.iter().map(|a| a.0).fold(0.0, f64::max);
        let apart_steps = apart.iter().map(|a| a.1).sum();
        for (k, (t, n)) in [one, all, (slowest, apart_steps)].into_iter().enumerate() {
            times[k].push(t);
            steps[k] = n;
        }
    }
    let [one, all, apart] = times.map(median);
    Ok(vec![
        (runs as usize, 1, one, steps[0]),
        (runs as usize, jobs, all, steps[1]),
        (runs as usize * jobs, jobs, apart, steps[2]),
    ])
}
