//! `fcr bench`: the cost of the full closed-loop step against the bare rapier step of the same
//! world, measured in one process.

use std::time::Instant;

use fcr_sim::{Lockstep, World};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::closed_loop::{NoObserver, run};
use crate::config::Scenario;
use crate::flight::{Flight, Flights};
use crate::sweep::stats::median;
use crate::viz::{RerunRecorder, RerunSink, VizOptions};

/// Benchmark results.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Scenario name.
    pub scenario: String,
    /// Physics rate (Hz).
    pub physics_hz: f64,
    /// Steps timed for each measurement.
    pub steps: u64,
    /// Bare rapier step of the scenario's world, body pushed by a constant wrench (µs, the
    /// median of the rounds).
    pub rapier_step_us: f64,
    /// Full closed-loop step: sensors, stack, link, motors, contact model, rapier, monitor (µs,
    /// the median of the rounds).
    pub full_step_us: f64,
    /// Full over bare step: the median of the [`ROUNDS`] alternating rounds' ratios.
    pub ratio: f64,
    /// Full closed-loop steps per second of wall time.
    pub steps_per_second: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// One whole headless run of the scenario (ms, best of several).
    pub headless_run_ms: f64,
    /// The same run saved to an `.rrd` file, including the final write (ms, best of several).
    pub rrd_run_ms: f64,
    /// `rrd_run_ms / headless_run_ms`.
    pub rrd_ratio: f64,
    /// Worlds stepped together in the lockstep measurements (as a sweep worker does).
    pub lockstep_worlds: usize,
    /// Bare rapier step of one body among `lockstep_worlds` in one pipeline (µs per body).
    pub lockstep_rapier_step_us: f64,
    /// Full closed-loop step of one flight among `lockstep_worlds` in lockstep (µs per flight).
    pub lockstep_full_step_us: f64,
    /// Full over bare lockstep step: the median of the rounds' ratios.
    pub lockstep_ratio: f64,
    /// `full_step_us / lockstep_full_step_us`: what the lockstep saves a sweep.
    pub lockstep_speedup: f64,
}

/// Best wall time of `n` calls of `f` (s).
fn best_of(n: usize, mut f: impl FnMut()) -> f64 {
    (0..n)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Rounds the bare and the full measurements alternate in: the machine's speed drifts over a
/// run of seconds (other load, clocks), and a ratio of two timings taken one after the other
/// carries that drift; taken in alternating rounds, the median of the rounds' ratios does not.
pub const ROUNDS: usize = 7;

/// Per-step times of `bare` and `full` (each returns seconds and steps done) measured in
/// [`ROUNDS`] alternating rounds: the median of each, and the median of the rounds' ratios.
fn interleaved(
    mut bare: impl FnMut() -> (f64, u64),
    mut full: impl FnMut() -> (f64, u64),
) -> (f64, f64, f64) {
    let per_step = |(s, n): (f64, u64)| s / n.max(1) as f64;
    let (mut b, mut f, mut r) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        let tb = per_step(bare());
        let tf = per_step(full());
        b.push(tb);
        f.push(tf);
        r.push(tf / tb);
    }
    (median(b), median(f), median(r))
}

/// Per-world bare and full steps of `LOCKSTEP_FLIGHTS` worlds in one rapier pipeline, in
/// alternating rounds (s, s, ratio): as a sweep worker flies them.
fn lockstep_steps(
    sc: &Scenario,
    bare_world: &impl Fn() -> World,
    hover: &Vector3<f64>,
    per_world: u64,
    round_steps: u64,
) -> (f64, f64, f64) {
    let width = crate::sweep::LOCKSTEP_FLIGHTS;
    let bare_lockstep = |n: u64| {
        let t0 = Instant::now();
        let mut done = 0;
        while done < n {
            let mut lockstep = Lockstep::new(sc.dt());
            let mut worlds: Vec<World> = (0..width)
                .map(|_| {
                    let mut w = bare_world();
                    lockstep.join(&mut w);
                    w
                })
                .collect();
            for _ in 0..per_world.min(n.div_ceil(width as u64)) {
                for w in &mut worlds {
                    w.bare_apply(Some(&mut lockstep), hover, &Vector3::zeros());
                }
                lockstep.step();
                done += width as u64;
            }
        }
        (t0.elapsed().as_secs_f64(), done)
    };
    let full_lockstep = |n: u64| {
        let t0 = Instant::now();
        let mut done = 0;
        let mut seed = sc.seed;
        while done < n {
            let mut flights = Flights::new();
            for _ in 0..width {
                flights.push(Flight::new(sc, seed));
                seed += 1;
            }
            let before = done;
            while flights.flights().iter().any(|f| !f.finished()) {
                done += flights.flights().iter().filter(|f| !f.finished()).count() as u64;
                flights.step();
            }
            // A scenario too short for one step still counts one, as the solo loop does.
            if done == before {
                done += width as u64;
            }
        }
        (t0.elapsed().as_secs_f64(), done)
    };
    bare_lockstep(round_steps / 10 + 1);
    full_lockstep(1);
    interleaved(|| bare_lockstep(round_steps), || full_lockstep(round_steps))
}

/// One whole run of `sc` headless and saved to an `.rrd` file, best of 5 each (s).
fn whole_runs(sc: &Scenario) -> (f64, f64) {
    let headless = best_of(5, || {
        run(sc, sc.seed, &mut NoObserver);
    });
    let dir = std::env::temp_dir().join(format!("fcr-bench-{}", std::process::id()));
    let rrd = dir.with_extension("rrd");
    let sink = RerunSink::File(rrd.clone());
    let saved = best_of(5, || {
        if let Ok(mut rec) = RerunRecorder::open(&sink, sc, sc.seed, VizOptions::default()) {
            run(sc, sc.seed, &mut rec);
            let _ = rec.finish();
        }
    });
    let _ = std::fs::remove_file(&rrd);
    (headless, saved)
}

/// Time `min_steps` or more steps of each kind, repeating whole runs for the full loop, in
/// alternating rounds ([`ROUNDS`]).
pub fn bench(sc: &Scenario, min_steps: u64) -> BenchReport {
    let p = &sc.vehicle.params;
    let q0 = UnitQuaternion::from_euler_angles(0.0, 0.0, sc.start.yaw);
    // The bare world: the same rapier world (one body, no colliders: contacts are the compliant
    // model's), the body pushed by a constant hover wrench and moving at the cruise speed
    // towards the first mission point. Worlds are rebuilt at the scenario's duration, as runs
    // are.
    let hover = Vector3::new(0.0, 0.0, p.body.mass_kg * fcr_sim::GRAVITY);
    let first = sc
        .mission
        .waypoints
        .first()
        .copied()
        .unwrap_or(sc.mission.goal);
    let dir = (first - sc.start.position)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::zeros);
    let vel = sc.start.velocity + dir * sc.mission.cruise_speed;
    let per_world = sc.steps().max(1);
    let bare_world = || {
        World::new(
            p,
            sc.ground,
            &sc.obstacles,
            sc.start.position,
            q0,
            vel,
            sc.dt(),
        )
    };
    let bare = |n: u64| {
        let t0 = Instant::now();
        let mut done = 0;
        while done < n {
            let mut w = bare_world();
            for _ in 0..per_world.min(n - done) {
                w.bare_step(&hover, &Vector3::zeros());
            }
            done += per_world.min(n - done);
        }
        (t0.elapsed().as_secs_f64(), done)
    };
    let round_steps = (min_steps / ROUNDS as u64).max(1);

    let full = |n: u64| {
        let t0 = Instant::now();
        let mut done = 0;
        let mut seed = sc.seed;
        while done < n {
            done += run(sc, seed, &mut NoObserver).steps.max(1);
            seed += 1;
        }
        (t0.elapsed().as_secs_f64(), done)
    };
    bare(round_steps / 10 + 1);
    full(1);
    let (rapier_step_s, full_step_s, ratio) =
        interleaved(|| bare(round_steps), || full(round_steps));
    let (headless, saved) = whole_runs(sc);
    // The same two measurements with `LOCKSTEP_FLIGHTS` worlds in one rapier pipeline.
    let (bare_l_s, full_l_s, lockstep_ratio) =
        lockstep_steps(sc, &bare_world, &hover, per_world, round_steps);
    let lockstep_rapier_step_us = bare_l_s * 1e6;
    let lockstep_full_step_us = full_l_s * 1e6;

    let rapier_step_us = rapier_step_s * 1e6;
    let full_step_us = full_step_s * 1e6;
    let steps_per_second = 1e6 / full_step_us;
    BenchReport {
        scenario: sc.name.clone(),
        physics_hz: sc.physics_hz,
        steps: min_steps,
        rapier_step_us,
        full_step_us,
        ratio,
        steps_per_second,
        real_time_factor: steps_per_second / sc.physics_hz,
        headless_run_ms: headless * 1e3,
        rrd_run_ms: saved * 1e3,
        rrd_ratio: saved / headless,
        lockstep_worlds: crate::sweep::LOCKSTEP_FLIGHTS,
        lockstep_rapier_step_us,
        lockstep_full_step_us,
        lockstep_ratio,
        lockstep_speedup: full_step_us / lockstep_full_step_us,
    }
}
