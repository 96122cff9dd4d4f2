//! `fcr detect`: replay a flight log through a detector and the point-of-collision estimator.
//!
//! Detections are armed from 2 s after take-off (first z > 0.3 m) while the vehicle is above
//! 0.3 m, the real logs' convention for flight; a log without poses is armed throughout. With
//! true collision times: a collision is detected by a detection within 0.3 s after it (latency =
//! detection - collision); a detection with no collision in the 0.3 s before it is a false
//! positive, counted per minute of armed flight.

use fcr_controllers::detector::{Detection, build};
use fcr_controllers::messages::ImuSample;
use fcr_controllers::poc::estimate_poc;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::config::Vehicle;
use crate::flight_log::LogRow;

use crate::outcome::DETECTION_WINDOW_S;

/// One detection of a replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayDetection {
    /// Time (s).
    pub t: f64,
    /// The test that fired.
    pub test: String,
    /// Its statistic (m/s²).
    pub residual: f64,
    /// Its threshold.
    pub threshold: f64,
    /// Estimated point of collision (m, world), when the log has poses.
    pub poc: Option<[f64; 3]>,
    /// Whether it fell in armed flight.
    pub armed: bool,
}

/// Scores against true collision times.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthScore {
    /// The true collision times (s).
    pub collisions: Vec<f64>,
    /// Latency of the first detection within the window after each collision (s), or null.
    pub latencies_s: Vec<Option<f64>>,
    /// Fraction of collisions detected.
    pub detection_rate: f64,
    /// Armed detections with no collision in the window before them.
    pub false_positives: usize,
    /// False positives per minute of armed flight.
    pub false_positives_per_min: f64,
}

/// The result of a replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Detector name.
    pub detector: String,
    /// Rows replayed.
    pub samples: usize,
    /// Rows with the time of the row before (kept, in order).
    pub repeated_times: usize,
    /// Armed flight (minutes).
    pub armed_minutes: f64,
    /// Every detection.
    pub detections: Vec<ReplayDetection>,
    /// Scores, when true collision times were given.
    pub truth: Option<TruthScore>,
}

/// Replay `rows` through the detector `name` of `vehicle`.
pub fn replay(
    rows: &[LogRow],
    vehicle: &Vehicle,
    name: &str,
    truth: Option<&[f64]>,
) -> Option<ReplayReport> {
    let mut det = build(name, &vehicle.detector).ok().flatten()?;
    let epsilon = vehicle.params.epsilon();
    let has_pose = rows.iter().any(|r| r.pose.is_some());
    let takeoff = crate::flight_log::takeoff_time(rows);
    let armed_at = |r: &LogRow| !has_pose || crate::flight_log::armed(r, takeoff);
    let mut detections = Vec::new();
    let mut armed_s = 0.0;
    let mut last_t: Option<f64> = None;
    for r in rows {
        let armed = armed_at(r);
        if let Some(t0) = last_t
            && armed
        {
            armed_s += r.t - t0;
        }
        last_t = Some(r.t);
        if r.thrust_acc.is_finite() {
            det.on_thrust_command(r.t, r.thrust_acc);
        }
        let s = ImuSample {
            t: r.t,
            accel_body: Vector3::from(r.accel),
            gyro_body: Vector3::from(r.gyro),
        };
        if let Some(d) = det.on_imu(&s) {
            detections.push(to_replay(&d, r, epsilon, armed));
        }
    }
    let truth = truth.map(|times| score(times, &detections, armed_s / 60.0));
    Some(ReplayReport {
        detector: name.to_string(),
        samples: rows.len(),
        repeated_times: crate::flight_log::repeated_times(rows),
        armed_minutes: armed_s / 60.0,
        detections,
        truth,
    })
}

fn to_replay(d: &Detection, r: &LogRow, epsilon: f64, armed: bool) -> ReplayDetection {
    // Logs carry no commanded velocity: the measured velocity stands in for it in eq. (4).
    let poc = r.pose.and_then(|p| {
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            p.q_wxyz[0],
            p.q_wxyz[1],
            p.q_wxyz[2],
            p.q_wxyz[3],
        ));
        estimate_poc(
            &Vector3::from(p.pos),
            &q,
            &Vector3::from(p.vel),
            &Vector3::from(d.accel_body),
            epsilon,
        )
        .map(|o| o.into())
    });
    ReplayDetection {
        t: d.t,
        test: d.test.name().to_string(),
        residual: d.residual,
        threshold: d.threshold,
        poc,
        armed,
    }
}

/// Score armed detections against true collision times.
pub fn score(collisions: &[f64], detections: &[ReplayDetection], armed_minutes: f64) -> TruthScore {
    let armed: Vec<&ReplayDetection> = detections.iter().filter(|d| d.armed).collect();
    let latencies_s: Vec<Option<f64>> = collisions
        .iter()
        .map(|&tc| {
            detections
                .iter()
                .find(|d| d.t >= tc && d.t <= tc + DETECTION_WINDOW_S)
                .map(|d| d.t - tc)
        })
        .collect();
    let detected = latencies_s.iter().filter(|l| l.is_some()).count();
    let false_positives = armed
        .iter()
        .filter(|d| {
            !collisions
                .iter()
                .any(|&tc| d.t >= tc && d.t <= tc + DETECTION_WINDOW_S)
        })
        .count();
    TruthScore {
        collisions: collisions.to_vec(),
        latencies_s,
        detection_rate: if collisions.is_empty() {
            f64::NAN
        } else {
            detected as f64 / collisions.len() as f64
        },
        false_positives,
        false_positives_per_min: if armed_minutes > 0.0 {
            false_positives as f64 / armed_minutes
        } else {
            f64::NAN
        },
    }
}
