//! Calibration facts computed from flight logs, real or simulated, by the same code: the
//! steady-flight |a_xy| distribution, the z residual against the delayed commanded thrust and the
//! delay that fits best, and the |a_xy| peak of pole impacts at the log's rate.
//!
//! Windows follow the real logs' conventions: steady flight is from 2 s after take-off (first
//! z > 0.3 m) while z > 0.3 m, until 50 ms before the first impact.

use crate::flight_log::LogRow;

/// Order statistics of |a_xy| (m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxyStats {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest value.
    pub max: f64,
}

/// The z-axis residual `a_z - T_c(t - delay)` at the delay that makes it quietest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZResidual {
    /// Delay (s).
    pub delay_s: f64,
    /// Mean (m/s²): the bias of the thrust map.
    pub mean: f64,
    /// Standard deviation (m/s²).
    pub std: f64,
    /// Largest deviation from the mean (m/s²).
    pub max: f64,
}

/// Median sample interval of a log (s).
pub fn sample_interval(rows: &[LogRow]) -> f64 {
    let mut dt: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    if dt.is_empty() {
        return f64::NAN;
    }
    dt.sort_by(f64::total_cmp);
    dt[dt.len() / 2]
}

fn z(r: &LogRow) -> Option<f64> {
    r.pose.map(|p| p.pos[2])
}

/// Indices of steady flight: from 2 s after take-off while z > 0.3 m, until 50 ms before
/// `first_impact` (if any).
pub fn steady_window(rows: &[LogRow], first_impact: Option<f64>) -> Vec<usize> {
    let Some(takeoff) = crate::flight_log::takeoff_time(rows) else {
        return Vec::new();
    };
    let end = first_impact.map_or(f64::INFINITY, |t| t - 0.05);
    (0..rows.len())
        .filter(|&i| rows[i].t < end && crate::flight_log::armed(&rows[i], Some(takeoff)))
        .collect()
}

/// Indices of airborne flight (z > 0.05 m) before `first_impact` - 50 ms.
pub fn airborne_window(rows: &[LogRow], first_impact: Option<f64>) -> Vec<usize> {
    let end = first_impact.map_or(f64::INFINITY, |t| t - 0.05);
    (0..rows.len())
        .filter(|&i| rows[i].t < end && z(&rows[i]).is_some_and(|z| z > 0.05))
        .collect()
}

fn axy(r: &LogRow) -> f64 {
    r.accel[0].hypot(r.accel[1])
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * sorted.len() as f64) as usize).min(sorted.len() - 1)]
}

/// |a_xy| statistics over the rows at `idx`.
pub fn axy_stats(rows: &[LogRow], idx: &[usize]) -> Option<AxyStats> {
    if idx.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = idx.iter().map(|&i| axy(&rows[i])).collect();
    v.sort_by(f64::total_cmp);
    Some(AxyStats {
        n: v.len(),
        p50: quantile(&v, 0.5),
        p99: quantile(&v, 0.99),
        p999: quantile(&v, 0.999),
        max: *v.last().unwrap(),
    })
}

/// The z residual at the delay (0 to `max_delay_s`) with the smallest standard deviation over
/// the rows at `idx` ([`best_z_residual_pooled`]).
pub fn best_z_residual(rows: &[LogRow], idx: &[usize], max_delay_s: f64) -> Option<ZResidual> {
    best_z_residual_pooled(&[(rows, idx)], max_delay_s)
}

/// [`best_z_residual`] over several flights of one vehicle at one log rate: the residuals of
/// every flight at a delay are pooled before their spread is taken. The residual is taken at
/// whole samples; the delay is the vertex of the parabola through the variances at the best
/// sample and its two neighbours (near its minimum the variance of `a_z - T_c(t - d)` grows
/// with the square of `d`'s error, as the commanded thrust changes smoothly), so that a delay
/// between two samples is found between them rather than at whichever the noise favours.
/// (The mean, spread and largest deviation are the best sample's.) One 30 s flight fixes the
/// delay only to about ±2 samples (the residual's spread changes by under 1 % from 50 to
/// 80 ms, within the vibration noise); pooling flights makes the minimum reproducible.
pub fn best_z_residual_pooled(
    flights: &[(&[LogRow], &[usize])],
    max_delay_s: f64,
) -> Option<ZResidual> {
    let dt = sample_interval(flights.first()?.0);
    if !dt.is_finite() || dt <= 0.0 {
        return None;
    }
    let max_d = (max_delay_s / dt).round() as usize;
    // (delay in samples, mean, variance, largest deviation) of each delay with enough rows.
    let mut at: Vec<(usize, f64, f64, f64)> = Vec::new();
    for d in 0..=max_d {
        let res: Vec<f64> = flights
            .iter()
            .flat_map(|(rows, idx)| {
                idx.iter()
                    .filter(move |&&i| i >= d && rows[i - d].thrust_acc.is_finite())
                    .map(move |&i| rows[i].accel[2] - rows[i - d].thrust_acc)
            })
            .collect();
        if res.len() < 10 {
            continue;
        }
        let mean = res.iter().sum::<f64>() / res.len() as f64;
        let var = res.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / res.len() as f64;
        let max = res.iter().map(|r| (r - mean).abs()).fold(0.0, f64::max);
        at.push((d, mean, var, max));
    }
    let b = (0..at.len()).min_by(|&i, &j| at[i].2.total_cmp(&at[j].2))?;
    let (d, mean, var, max) = at[b];
    // The parabola's vertex, where both neighbours were taken and it opens upwards.
    let shift = match (b.checked_sub(1).map(|i| at[i]), at.get(b + 1)) {
        (Some(lo), Some(hi)) if lo.0 + 1 == d && hi.0 == d + 1 => {
            let curvature = lo.2 - 2.0 * var + hi.2;
            if curvature > 0.0 {
                (0.5 * (lo.2 - hi.2) / curvature).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        }
        _ => 0.0,
    };
    Some(ZResidual {
        delay_s: (d as f64 + shift) * dt,
        mean,
        std: var.sqrt(),
        max,
    })
}

/// Peak |a_xy| in the 100 ms after `t_impact` (extended by `latency_s` for logs stamped at
/// receipt), and how many samples exceed half of it.
pub fn impact_peak(rows: &[LogRow], t_impact: f64, latency_s: f64) -> Option<(f64, usize)> {
    let w: Vec<f64> = rows
        .iter()
        .filter(|r| r.t >= t_impact - 0.01 && r.t <= t_impact + 0.1 + latency_s)
        .map(axy)
        .collect();
    let peak = w.iter().copied().fold(f64::NAN, f64::max);
    if !peak.is_finite() {
        return None;
    }
    Some((peak, w.iter().filter(|&&a| a > peak / 2.0).count()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight_log::LogPose;

    fn row(t: f64, ax: f64, az: f64, thrust: f64) -> LogRow {
        LogRow {
            t,
            accel: [ax, 0.0, az],
            gyro: [0.0; 3],
            thrust_acc: thrust,
            pose: Some(LogPose {
                pos: [0.0, 0.0, 1.0],
                q_wxyz: [1.0, 0.0, 0.0, 0.0],
                vel: [0.0; 3],
            }),
        }
    }

    #[test]
    fn recovers_a_known_delay_and_bias() {
        // a_z follows the thrust command 8 samples later, plus a 0.5 m/s² bias.
        let thrust = |i: usize| 9.81 + (i as f64 * 0.07).sin() + 0.3 * (i as f64 * 0.31).cos();
        let rows: Vec<LogRow> = (0..2000)
            .map(|i| {
                row(
                    i as f64 * 0.01,
                    0.0,
                    if i >= 8 { thrust(i - 8) + 0.5 } else { 9.81 },
                    thrust(i),
                )
            })
            .collect();
        let idx: Vec<usize> = (100..2000).collect();
        let z = best_z_residual(&rows, &idx, 0.2).unwrap();
        // At the delay the residual is the bias alone; the neighbours' variances are nearly
        // the same, so the vertex stays within a tenth of a sample of it.
        assert!((z.delay_s - 0.08).abs() < 1e-3, "{z:?}");
        assert!((z.mean - 0.5).abs() < 1e-9 && z.std < 1e-9);
    }

    #[test]
    fn finds_a_delay_between_two_samples() {
        // a_z follows the thrust command 74 ms later, between the 7th and 8th 10 ms sample.
        let thrust = |t: f64| 9.81 + (t * 7.0).sin() + 0.3 * (t * 31.0).cos();
        let rows: Vec<LogRow> = (0..3000)
            .map(|i| {
                let t = i as f64 * 0.01;
                row(t, 0.0, thrust(t - 0.074), thrust(t))
            })
            .collect();
        let idx: Vec<usize> = (100..3000).collect();
        let z = best_z_residual(&rows, &idx, 0.2).unwrap();
        // Whole samples alone would say 0.07.
        assert!((z.delay_s - 0.074).abs() < 1e-3, "{z:?}");
    }

    #[test]
    fn order_statistics_and_impact_peak() {
        let rows: Vec<LogRow> = (0..1000)
            .map(|i| row(i as f64 * 0.01, i as f64 / 100.0, 9.8, 9.8))
            .collect();
        let idx: Vec<usize> = (0..1000).collect();
        let s = axy_stats(&rows, &idx).unwrap();
        assert_eq!((s.n, s.p50, s.max), (1000, 5.0, 9.99));
        // Window [4.995, 5.105] s: samples 500..=510, all above half the peak.
        let (peak, n) = impact_peak(&rows, 5.005, 0.0).unwrap();
        assert!((peak - 5.1).abs() < 1e-9 && n == 11, "{peak} {n}");
    }
}
