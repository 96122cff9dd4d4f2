//! `fcr calibrate`: the calibration facts of simulated flights on the paper's data path beside
//! the same facts computed from real flight logs and the published values.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::calibration::{
    AxyStats, ZResidual, airborne_window, axy_stats, best_z_residual, best_z_residual_pooled,
    impact_peak, steady_window,
};
use crate::closed_loop::run;
use crate::config::load_scenario;
use crate::error::InputError;
use crate::flight_log::{LogCollector, read};

/// The real flights and their hand-labelled first impacts (shared/flight-logs/README.md).
pub const REAL_FLIGHTS: [(&str, f64, f64); 2] = [
    ("cf_real_02.csv", 13.732, 1.40),
    ("cf_real_09.csv", 16.459, 1.01),
];

/// Cruise speeds of the simulated pole approaches (m/s) and seeds per speed: they hit at 0.97,
/// 1.23-1.24 and 1.37-1.38 m/s (the approach overshoots the cruise speed a little), spanning the
/// real impacts' 1.01 and 1.40 m/s.
pub const IMPACT_SPEEDS: [f64; 3] = [1.0, 1.2, 1.3];
const IMPACT_SEEDS: [u64; 3] = [1, 2, 3];
/// Flights of the steady calibration flight whose z residuals are pooled for the thrust delay
/// (seeds from the scenario's own); the |a_xy| statistics come from the first. With 20 the
/// delay of eight sets of them (first seeds 1, 11, ..., 71) spread over 0.058-0.069 s (standard
/// deviation 3 ms); with 5, to whole samples, over 0.05-0.07 s.
pub const STEADY_FLIGHTS: u64 = 20;

/// One pole impact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Speed of the center of mass at the touch (m/s).
    pub speed: f64,
    /// Peak |a_xy| in the 100 ms after the touch, at the log's rate (m/s²).
    pub peak: f64,
    /// Samples above half the peak.
    pub samples: usize,
}

/// Facts of one flight (or a set of simulated flights).
#[derive(Debug, Clone, PartialEq)]
pub struct Facts {
    /// Where they come from.
    pub source: String,
    /// Steady-flight |a_xy|.
    pub steady: Option<AxyStats>,
    /// z residual at the best delay, airborne before the first impact.
    pub z: Option<ZResidual>,
    /// Pole impacts.
    pub impacts: Vec<Impact>,
}

/// Fly the calibration flights of the bundled scenarios in `scenarios` (steady flight, and pole
/// impacts at about 1.0-1.4 m/s), recorded on the vehicle's telemetry path.
pub fn simulate(scenarios: &Path) -> Result<Facts, InputError> {
    let steady_sc = load_scenario(&scenarios.join("cf_calibration_flight.toml"))?;
    let logs: Vec<LogCollector> = (0..STEADY_FLIGHTS)
        .map(|k| {
            let mut log = LogCollector::default();
            run(&steady_sc, steady_sc.seed.wrapping_add(k), &mut log);
            log
        })
        .collect();
    let steady_idx = steady_window(&logs[0].rows, None);
    let airborne: Vec<Vec<usize>> = logs
        .iter()
        .map(|l| airborne_window(&l.rows, None))
        .collect();
    let pooled: Vec<(&[_], &[usize])> = logs
        .iter()
        .zip(&airborne)
        .map(|(l, a)| (l.rows.as_slice(), a.as_slice()))
        .collect();
    let mut impacts = Vec::new();
    let mut pole = load_scenario(&scenarios.join("cf_pole_headon.toml"))?;
    let latency = pole.vehicle.params.telemetry.latency_s;
    for speed in IMPACT_SPEEDS {
        pole.mission.cruise_speed = speed;
        for seed in IMPACT_SEEDS {
            let mut rows = LogCollector::default();
            let out = run(&pole, seed, &mut rows);
            if let Some(c) = out.collisions.first()
                && let Some((peak, samples)) = impact_peak(&rows.rows, c.t, latency)
            {
                impacts.push(Impact {
                    speed: c.speed,
                    peak,
                    samples,
                });
            }
        }
    }
    Ok(Facts {
        source: format!("simulated ({})", steady_sc.vehicle.params.name),
        steady: axy_stats(&logs[0].rows, &steady_idx),
        z: best_z_residual_pooled(&pooled, 0.2),
        impacts,
    })
}

/// The facts of each real flight found in `dir`; flights that are absent are skipped.
pub fn real(dir: &Path) -> Result<Vec<Facts>, InputError> {
    let mut out = Vec::new();
    for (file, t_impact, speed) in REAL_FLIGHTS {
        let path = dir.join(file);
        if !path.is_file() {
            continue;
        }
        let rows = read(&path)?;
        let steady = steady_window(&rows, Some(t_impact));
        let airborne = airborne_window(&rows, Some(t_impact));
        let impacts = impact_peak(&rows, t_impact, 0.0)
            .map(|(peak, samples)| Impact {
                speed,
                peak,
                samples,
            })
            .into_iter()
            .collect();
        out.push(Facts {
            source: file.to_string(),
            steady: axy_stats(&rows, &steady),
            z: best_z_residual(&rows, &airborne, 0.2),
            impacts,
        });
    }
    Ok(out)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// The report as Markdown.
pub fn markdown(sim: &Facts, real: &[Facts], logs_dir: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Calibration: simulated IMU against real Crazyflie flights\n"
    );
    let _ = writeln!(
        s,
        "Regenerate with `cargo run --release -- calibrate` (reads `{}` when present). The \
         simulated column flies `scenarios/cf_calibration_flight.toml` (steady flight; the z \
         residual and the thrust delay pool {} flights of it, from its own seed on, the \
         |a_xy| rows take the first) and \
         `scenarios/cf_pole_headon.toml` at {} m/s with seeds {:?} (impacts), recorded on the \
         vehicle's telemetry path: the filtered 1 kHz IMU sent at 100 Hz over the radio. Real \
         columns are computed by the same code from the flight logs; published values are from \
         the calibration notes (real flights of the paper's lab).\n",
        logs_dir.display(),
        STEADY_FLIGHTS,
        IMPACT_SPEEDS.map(|v| format!("{v:.1}")).join(", "),
        IMPACT_SEEDS
    );
    if real.is_empty() {
        let _ = writeln!(
            s,
            "Real flight logs were not found at `{}`: real columns are omitted.\n",
            logs_dir.display()
        );
    }
    s.push_str(&facts_table(sim, real));
    s
}

/// The table of facts: one row per fact, one column per source and the published value.
fn facts_table(sim: &Facts, real: &[Facts]) -> String {
    let mut s = String::new();
    let mut header = "| fact | simulated |".to_string();
    let mut rule = "|---|---|".to_string();
    for r in real {
        let _ = write!(header, " {} |", r.source);
        rule.push_str("---|");
    }
    header.push_str(" published |");
    rule.push_str("---|");
    let _ = writeln!(s, "{header}\n{rule}");
    let all: Vec<&Facts> = std::iter::once(sim).chain(real).collect();
    let mut line = |name: &str, f: &dyn Fn(&Facts) -> String, published: &str| {
        let mut l = format!("| {name} |");
        for x in &all {
            let _ = write!(l, " {} |", f(x));
        }
        let _ = writeln!(s, "{l} {published} |");
    };
    line(
        "steady samples",
        &|x| opt(x.steady.map(|a| a.n as f64), 0),
        "",
    );
    line(
        "steady \\|a_xy\\| median (m/s²)",
        &|x| opt(x.steady.map(|a| a.p50), 2),
        "",
    );
    line(
        "steady \\|a_xy\\| 99th pct (m/s²)",
        &|x| opt(x.steady.map(|a| a.p99), 2),
        "",
    );
    line(
        "steady \\|a_xy\\| 99.9th pct (m/s²)",
        &|x| opt(x.steady.map(|a| a.p999), 2),
        "spikes of 15-22",
    );
    line(
        "steady \\|a_xy\\| max (m/s²)",
        &|x| opt(x.steady.map(|a| a.max), 2),
        "15-22",
    );
    line(
        "best thrust-to-a_z delay (s)",
        &|x| opt(x.z.map(|z| z.delay_s), 3),
        "0.07-0.09",
    );
    line(
        "z residual mean (m/s²)",
        &|x| opt(x.z.map(|z| z.mean), 3),
        "biased thrust map",
    );
    line(
        "z residual std (m/s²)",
        &|x| opt(x.z.map(|z| z.std), 3),
        "~0.5",
    );
    line(
        "z residual max (m/s²)",
        &|x| opt(x.z.map(|z| z.max), 2),
        "~4",
    );
    line(
        "impact speed (m/s)",
        &|x| {
            x.impacts
                .iter()
                .map(|i| format!("{:.2}", i.speed))
                .collect::<Vec<_>>()
                .join(", ")
        },
        "1.0-1.4",
    );
    line(
        "impact peak \\|a_xy\\| at 100 Hz (m/s²)",
        &|x| {
            x.impacts
                .iter()
                .map(|i| format!("{:.0}", i.peak))
                .collect::<Vec<_>>()
                .join(", ")
        },
        "21, 57, 65, 70",
    );
    line(
        "impact samples above half the peak",
        &|x| {
            x.impacts
                .iter()
                .map(|i| i.samples.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        },
        "1-3 (contact of 10-30 ms)",
    );
    s
}

/// Default location of the real logs, relative to the project root.
pub fn default_logs_dir() -> PathBuf {
    PathBuf::from("../shared/flight-logs")
}
