//! The results page's performance section.

use std::fmt::Write as _;

use super::met;
use crate::reproduce::Results;

/// The performance section's measurements: the bench, the sweep's throughput and the studies'
/// wall time.
pub(super) fn performance_section(r: &Results) -> String {
    let mut md = String::new();
    let b = &r.bench;
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let _ = writeln!(
        md,
        "Measured on this run's machine ({cpu}, {cores} cores; timings vary from run to run), release build, `{}`:\n\n| measure | value | goal | |\n|---|---|---|---|\n| bare rapier step | {:.2} µs | | |\n| full closed-loop step | {:.2} µs | | |\n| ratio full / bare | {:.2} | <= 1.3 | {} |\n| real-time factor | {:.0}x | >= 100x | {} |\n| run saved to .rrd / headless | {:.2} | <= 2 | {} |",
        b.scenario,
        b.rapier_step_us,
        b.full_step_us,
        b.ratio,
        met(b.ratio <= 1.3),
        b.real_time_factor,
        met(b.real_time_factor >= 100.0),
        b.rrd_ratio,
        met(b.rrd_ratio <= 2.0)
    );
    let _ = writeln!(
        md,
        "| the same steps with {} worlds in lockstep (as a sweep worker flies them), per world | bare {:.2} µs, full {:.2} µs: the full loop {:.2}x faster | | |",
        b.lockstep_worlds, b.lockstep_rapier_step_us, b.lockstep_full_step_us, b.lockstep_speedup
    );
    if let [one, all, apart] = r.throughput.as_slice() {
        let speedup = one.2 / all.2;
        let ceiling = (apart.0 as f64 / apart.2) / (one.0 as f64 / one.2);
        let _ = writeln!(
            md,
            "| sweep, {} runs of sweep_cf_pole, {} job (each sweep figure the median of {} alternating rounds) | {:.1} s ({:.1} runs/s, {:.2} M world-steps/s) | | |\n| the same, {} jobs | {:.1} s ({:.1} runs/s, {:.2} M world-steps/s), {speedup:.2}x | >= 1.8x on 2 cores | {} |\n| {} independent one-job sweeps of {} runs side by side | {:.1} s, {ceiling:.2}x the one-job throughput | | |",
            one.0,
            one.1,
            crate::reproduce::timing::rounds(r.quick),
            one.2,
            one.0 as f64 / one.2,
            one.3 as f64 / one.2 / 1e6,
            all.1,
            all.2,
            all.0 as f64 / all.2,
            all.3 as f64 / all.2 / 1e6,
            met(speedup >= 1.8),
            apart.1,
            one.0,
            apart.2
        );
        if speedup < 1.8 {
            let share = speedup / ceiling;
            let why = if share >= 0.95 {
                "so the shortfall from the goal is the machine's (its cores slow each other down even for independent work), not the sweep's scheduling"
            } else {
                "so the sweep itself loses the rest (scheduling, the writer thread, the tail of the last runs)"
            };
            let _ = writeln!(
                md,
                "\nThe sweep's {speedup:.2}x is {:.0} % of what these cores give independent workers ({ceiling:.2}x for separate one-job sweeps side by side, each on its own thread), {why}.",
                100.0 * share
            );
        }
    }
    md.push_str("\nThe full step adds to rapier's step the compliant contact model (contact geometry of each vehicle part against a nearby obstacle), the sensors with their noise draws at the physics rate, the flight stack, the detector, the supervisor and the ground-truth bookkeeping.\n");
    let total: f64 = r
        .detection
        .iter()
        .chain(&r.false_positives)
        .chain([&r.recovery, &r.none, &r.yaw])
        .map(|s| s.seconds)
        .sum();
    let _ = writeln!(
        md,
        "\nThe studies above took {total:.0} s of wall time for {} runs.",
        r.detection
            .iter()
            .chain(&r.false_positives)
            .chain([&r.recovery, &r.none, &r.yaw])
            .map(|s| s.runs)
            .sum::<usize>()
    );
    md
}
