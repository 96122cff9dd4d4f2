//! Unit tests of the reconstruction: a log compared with itself, the approach line from aged
//! poses, and the peaks from their windows.

use super::*;
use crate::flight_log::LogPose;

fn row(t: f64, a: [f64; 3], g: [f64; 3], x: f64) -> LogRow {
    LogRow {
        t,
        accel: a,
        gyro: g,
        thrust_acc: 9.81,
        pose: Some(LogPose {
            pos: [x, 0.0, 1.0],
            q_wxyz: [1.0, 0.0, 0.0, 0.0],
            vel: [1.0, 0.0, 0.0],
        }),
    }
}

fn log() -> Vec<LogRow> {
    (0..200)
        .map(|i| {
            let t = 0.01 * i as f64;
            let bump = if (100..104).contains(&i) { 40.0 } else { 0.0 };
            row(
                t,
                [-bump, 1.0, 9.8],
                [0.0, 0.1 * bump, 0.2 * bump],
                t - 0.015,
            )
        })
        .collect()
}

#[test]
fn a_log_compared_with_itself_is_exact() {
    let l = log();
    let c = compare(&l, 1.0, &l, 1.0);
    assert_eq!(c.real, c.simulated);
    assert_eq!(c.ratio.peak_accel_xy, 1.0);
    assert_eq!(c.ratio.peak_gyro_z_50ms, 1.0);
    assert_eq!(c.t_peak_accel_xy_diff_s, 0.0);
    for r in [
        c.correlation.accel_xy,
        c.correlation.gyro_z,
        c.correlation.gyro_xy,
    ] {
        assert!((r.unwrap() - 1.0).abs() < 1e-12, "{r:?}");
    }
    assert!(c.goals.peak_accel_xy_within_25pct && c.goals.t_peak_within_20ms);
}

#[test]
fn the_approach_line_is_recovered_from_aged_poses() {
    let a = approach(&log(), 1.0, 0.015).unwrap();
    assert!((a.speed_mps - 1.0).abs() < 1e-9, "{a:?}");
    assert!((a.position_m[0] - 1.0).abs() < 1e-9, "{a:?}");
    assert!(a.course_deg.abs() < 1e-9 && a.heading_deg.abs() < 1e-9);
}

#[test]
fn peaks_come_from_their_windows() {
    let r = response(&log(), 1.0);
    assert!((r.peak_accel_xy_mps2 - (40.0f64.powi(2) + 1.0).sqrt()).abs() < 1e-9);
    assert!((r.peak_gyro_z_50ms_radps - 8.0).abs() < 1e-12);
    assert!((r.peak_gyro_xy_50ms_radps - 4.0).abs() < 1e-12);
    assert_eq!(r.t_peak_accel_xy_s, 0.0);
}
