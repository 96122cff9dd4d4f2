//! The envelope: survival, detection and latency per 0.1 m/s bin of impact speed from 0.2 to
//! 3.0 m/s, for each vehicle against poles and walls, grazes apart.

use std::path::Path;

use plotters::prelude::*;

use super::figures::{err, legend_and_present, rate_chart};

use crate::sweep::output::Row;
use crate::sweep::stats::{Rate, wilson};

/// Bin width (m/s).
pub const BIN_MPS: f64 = 0.1;
/// Lowest and highest impact speed binned (m/s).
pub const RANGE_MPS: (f64, f64) = (0.2, 3.0);
/// A first contact whose normal approach speed is below this fraction of the vehicle's speed
/// is a graze (it meets the obstacle more than 60° off the normal).
pub const GRAZE_NORMAL_FRACTION: f64 = 0.5;

/// One bin of collided runs that were not grazes.
#[derive(Debug, Clone)]
pub struct Bin {
    /// Lower edge (m/s).
    pub lo: f64,
    /// Survived.
    pub survival: Rate,
    /// Detected within 0.3 s of the first touch.
    pub detection: Rate,
    /// Median latency of the detected (s).
    pub latency_median_s: Option<f64>,
    /// Goal reached, of the survivors.
    pub goal: Rate,
}

/// Whether a collided run's first contact was a graze.
pub fn is_graze(r: &Row) -> bool {
    match (r.num("impact_normal_speed_mps"), r.num("impact_speed_mps")) {
        (Some(n), Some(v)) => v > 0.0 && n < GRAZE_NORMAL_FRACTION * v,
        _ => false,
    }
}

fn rates(runs: &[&Row]) -> (Rate, Rate, Option<f64>, Rate) {
    let survived = runs.iter().filter(|r| r.flag("survived")).count();
    let detected = runs.iter().filter(|r| r.flag("detected")).count();
    let goal = runs
        .iter()
        .filter(|r| r.flag("survived") && r.flag("reached_goal"))
        .count();
    let mut lat: Vec<f64> = runs.iter().filter_map(|r| r.num("latency_s")).collect();
    lat.sort_by(f64::total_cmp);
    (
        wilson(survived, runs.len()),
        wilson(detected, runs.len()),
        (!lat.is_empty()).then(|| lat[lat.len() / 2]),
        wilson(goal, survived),
    )
}

/// The bins of the collided, non-graze runs, and the grazes pooled.
pub fn bins(rows: &[Row]) -> (Vec<Bin>, (Rate, Rate)) {
    let collided: Vec<&Row> = rows.iter().filter(|r| r.flag("collided")).collect();
    let n = ((RANGE_MPS.1 - RANGE_MPS.0) / BIN_MPS).round() as usize;
    let mut out = Vec::with_capacity(n);
    for b in 0..n {
        let lo = RANGE_MPS.0 + b as f64 * BIN_MPS;
        let hi = lo + BIN_MPS;
        let inb: Vec<&Row> = collided
            .iter()
            .copied()
            .filter(|r| !is_graze(r))
            .filter(|r| {
                r.num("impact_speed_mps")
                    .is_some_and(|v| v >= lo - 1e-9 && v < hi - 1e-9)
            })
            .collect();
        let (survival, detection, latency_median_s, goal) = rates(&inb);
        out.push(Bin {
            lo,
            survival,
            detection,
            latency_median_s,
            goal,
        });
    }
    let grazes: Vec<&Row> = collided.iter().copied().filter(|r| is_graze(r)).collect();
    let (s, d, _, _) = rates(&grazes);
    (out, (s, d))
}

/// The bin with the lowest rate (of those with runs) whose lower edge is in `[from, below)`.
pub fn worst(bins: &[Bin], from: f64, below: f64, rate: impl Fn(&Bin) -> &Rate) -> Option<&Bin> {
    bins.iter()
        .filter(|b| b.lo >= from - 1e-9 && b.lo < below - 1e-9 && rate(b).n > 0)
        .min_by(|a, b| rate(a).rate.total_cmp(&rate(b).rate))
}

/// One vehicle's envelope: survival and detection against impact speed, pole and wall, as
/// points per bin.
pub fn plot(path: &Path, vehicle: &str, series: &[(&str, &[Bin])]) -> Result<(), String> {
    let root = SVGBackend::new(path, (780, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = rate_chart(
        &root,
        &format!("{vehicle}: survival and detection per 0.1 m/s of impact speed"),
        RANGE_MPS.0..RANGE_MPS.1,
    )?;
    let colors = [BLUE, RED, GREEN, MAGENTA];
    let mut k = 0;
    for (obstacle, bins) in series {
        for (what, pick) in [
            ("survival", (|b: &Bin| b.survival) as fn(&Bin) -> Rate),
            ("detection", |b: &Bin| b.detection),
        ] {
            let color = colors[k % colors.len()];
            k += 1;
            let pts: Vec<(f64, f64)> = bins
                .iter()
                .filter(|b| pick(b).n > 0)
                .map(|b| (b.lo + BIN_MPS / 2.0, pick(b).rate))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.mix(0.4)))
                .map_err(err)?
                .label(format!("{what}, {obstacle}"))
                .legend(move |(x, y)| Circle::new((x + 8, y), 3, color.filled()));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(err)?;
        }
    }
    legend_and_present(&mut chart, &root)
}
