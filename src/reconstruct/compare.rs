//! The crash response measured in a log, and a logged crash against a simulated one.

use serde::Serialize;

use super::{BLOW_ACCEL_S, BLOW_GYRO_S, RESPONSE_S};
use crate::flight_log::LogRow;

/// The crash response measured in a log after its touch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Response {
    /// Touch time (s, the log's clock).
    pub t_touch_s: f64,
    /// Peak |a_xy| in the 100 ms after the touch (m/s²).
    pub peak_accel_xy_mps2: f64,
    /// Time from the touch to that peak (s).
    pub t_peak_accel_xy_s: f64,
    /// Peak |gz| in the 50 ms after the touch (rad/s).
    pub peak_gyro_z_50ms_radps: f64,
    /// Peak |(gx, gy)| in the 50 ms after the touch (rad/s).
    pub peak_gyro_xy_50ms_radps: f64,
    /// Peak |gz| in the 300 ms after the touch (rad/s).
    pub peak_gyro_z_300ms_radps: f64,
    /// Peak |(gx, gy)| in the 300 ms after the touch (rad/s).
    pub peak_gyro_xy_300ms_radps: f64,
    /// Time from the touch to the 300 ms peak of |gz| (s).
    pub t_peak_gyro_z_s: f64,
    /// Time from the touch to the 300 ms peak of |(gx, gy)| (s).
    pub t_peak_gyro_xy_s: f64,
    /// Samples in the 300 ms after the touch.
    pub samples: usize,
}

fn peak(rows: &[LogRow], t0: f64, window: f64, f: impl Fn(&LogRow) -> f64) -> (f64, f64) {
    rows.iter()
        .filter(|r| r.t >= t0 && r.t <= t0 + window + 1e-9)
        .map(|r| (f(r), r.t - t0))
        .fold((0.0, 0.0), |best, x| if x.0 > best.0 { x } else { best })
}

fn axy(r: &LogRow) -> f64 {
    r.accel[0].hypot(r.accel[1])
}
fn gxy(r: &LogRow) -> f64 {
    r.gyro[0].hypot(r.gyro[1])
}
fn gz_abs(r: &LogRow) -> f64 {
    r.gyro[2].abs()
}

/// Measure the response of a log to its touch at `t_touch`.
pub fn response(rows: &[LogRow], t_touch: f64) -> Response {
    let (a, ta) = peak(rows, t_touch, BLOW_ACCEL_S, axy);
    let (z50, _) = peak(rows, t_touch, BLOW_GYRO_S, gz_abs);
    let (xy50, _) = peak(rows, t_touch, BLOW_GYRO_S, gxy);
    let (z300, tz) = peak(rows, t_touch, RESPONSE_S, gz_abs);
    let (xy300, txy) = peak(rows, t_touch, RESPONSE_S, gxy);
    Response {
        t_touch_s: t_touch,
        peak_accel_xy_mps2: a,
        t_peak_accel_xy_s: ta,
        peak_gyro_z_50ms_radps: z50,
        peak_gyro_xy_50ms_radps: xy50,
        peak_gyro_z_300ms_radps: z300,
        peak_gyro_xy_300ms_radps: xy300,
        t_peak_gyro_z_s: tz,
        t_peak_gyro_xy_s: txy,
        samples: rows
            .iter()
            .filter(|r| r.t >= t_touch && r.t <= t_touch + RESPONSE_S + 1e-9)
            .count(),
    }
}

/// Correlations of the real and simulated traces over the 300 ms after the touch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Correlation {
    /// Of |a_xy|.
    pub accel_xy: Option<f64>,
    /// Of gz (signed: a spin the other way correlates negatively).
    pub gyro_z: Option<f64>,
    /// Of |(gx, gy)|.
    pub gyro_xy: Option<f64>,
}

/// The two crashes side by side, and the goals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The logged crash.
    pub real: Response,
    /// The simulated crash.
    pub simulated: Response,
    /// Simulated / real for each peak.
    pub ratio: Ratios,
    /// Simulated minus real time from the touch to the |a_xy| peak (s).
    pub t_peak_accel_xy_diff_s: f64,
    /// Trace correlations.
    pub correlation: Correlation,
    /// The bounds of the crash-response goals, each met or not.
    pub goals: Goals,
}

/// Simulated / real.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ratios {
    /// Peak |a_xy| (100 ms).
    pub peak_accel_xy: f64,
    /// Peak |gz| (50 ms).
    pub peak_gyro_z_50ms: f64,
    /// Peak |(gx, gy)| (50 ms).
    pub peak_gyro_xy_50ms: f64,
    /// Peak |gz| (300 ms).
    pub peak_gyro_z_300ms: f64,
    /// Peak |(gx, gy)| (300 ms).
    pub peak_gyro_xy_300ms: f64,
}

/// The goals: |a_xy| within 25 %, the 50 ms gyro peaks within 35 %, the time to the |a_xy|
/// peak within 20 ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Goals {
    /// Peak |a_xy| within ±25 %.
    pub peak_accel_xy_within_25pct: bool,
    /// Peak |gz| of the first 50 ms within ±35 %.
    pub peak_gyro_z_50ms_within_35pct: bool,
    /// Peak |(gx, gy)| of the first 50 ms within ±35 %.
    pub peak_gyro_xy_50ms_within_35pct: bool,
    /// Time to the |a_xy| peak within 20 ms.
    pub t_peak_within_20ms: bool,
}

fn ratio(sim: f64, real: f64) -> f64 {
    if real > 0.0 { sim / real } else { f64::NAN }
}

fn trace(rows: &[LogRow], t0: f64, f: impl Fn(&LogRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.t >= t0 && r.t <= t0 + RESPONSE_S + 1e-9)
        .map(|r| (r.t - t0, f(r)))
        .collect()
}

/// Linear interpolation in a trace sorted by time (clamped at its ends).
fn interp(tr: &[(f64, f64)], t: f64) -> Option<f64> {
    let first = tr.first()?;
    if t <= first.0 {
        return Some(first.1);
    }
    for w in tr.windows(2) {
        if t <= w[1].0 {
            let f = (t - w[0].0) / (w[1].0 - w[0].0);
            return Some(w[0].1 + f * (w[1].1 - w[0].1));
        }
    }
    tr.last().map(|l| l.1)
}

fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len();
    if n < 3 || n != b.len() {
        return None;
    }
    let (ma, mb) = (
        a.iter().sum::<f64>() / n as f64,
        b.iter().sum::<f64>() / n as f64,
    );
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    (va > 0.0 && vb > 0.0)
        .then(|| cov / (va * vb).sqrt())
        .filter(|r| r.is_finite())
}

fn correlate(
    real: &[LogRow],
    tr: f64,
    sim: &[LogRow],
    ts: f64,
    f: impl Fn(&LogRow) -> f64,
) -> Option<f64> {
    let a = trace(real, tr, &f);
    let b = trace(sim, ts, &f);
    let bs: Option<Vec<f64>> = a.iter().map(|(t, _)| interp(&b, *t)).collect();
    pearson(&a.iter().map(|x| x.1).collect::<Vec<_>>(), &bs?)
}

/// Compare the crash of `real` at `t_real` with the crash of `sim` at `t_sim`.
pub fn compare(real: &[LogRow], t_real: f64, sim: &[LogRow], t_sim: f64) -> Comparison {
    let r = response(real, t_real);
    let s = response(sim, t_sim);
    let ratio = Ratios {
        peak_accel_xy: ratio(s.peak_accel_xy_mps2, r.peak_accel_xy_mps2),
        peak_gyro_z_50ms: ratio(s.peak_gyro_z_50ms_radps, r.peak_gyro_z_50ms_radps),
        peak_gyro_xy_50ms: ratio(s.peak_gyro_xy_50ms_radps, r.peak_gyro_xy_50ms_radps),
        peak_gyro_z_300ms: ratio(s.peak_gyro_z_300ms_radps, r.peak_gyro_z_300ms_radps),
        peak_gyro_xy_300ms: ratio(s.peak_gyro_xy_300ms_radps, r.peak_gyro_xy_300ms_radps),
    };
    let within = |x: f64, tol: f64| (x - 1.0).abs() <= tol;
    let dt = s.t_peak_accel_xy_s - r.t_peak_accel_xy_s;
    Comparison {
        real: r,
        simulated: s,
        goals: Goals {
            peak_accel_xy_within_25pct: within(ratio.peak_accel_xy, 0.25),
            peak_gyro_z_50ms_within_35pct: within(ratio.peak_gyro_z_50ms, 0.35),
            peak_gyro_xy_50ms_within_35pct: within(ratio.peak_gyro_xy_50ms, 0.35),
            t_peak_within_20ms: dt.abs() <= 0.020 + 1e-9,
        },
        ratio,
        t_peak_accel_xy_diff_s: dt,
        correlation: Correlation {
            accel_xy: correlate(real, t_real, sim, t_sim, axy),
            gyro_z: correlate(real, t_real, sim, t_sim, |r| r.gyro[2]),
            gyro_xy: correlate(real, t_real, sim, t_sim, gxy),
        },
    }
}
