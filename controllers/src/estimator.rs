//! On-board attitude estimator: gyro integration at the IMU rate, pulled towards the mocap
//! attitude (sent over the radio link) by a complementary gain. The accelerometer is not used for
//! attitude, so impacts do not corrupt it.
//!
//! A mocap attitude is some milliseconds old when it arrives (the camera system's own latency
//! and the radio's). With its latency known, a sample is compared with the estimate of its own
//! time, kept from the gyro integration, and the rotation between the two is taken off the
//! current estimate. Compared with the current estimate instead, a sample pulls it back by the
//! rotation made since: nothing in slow flight, but in a fast spin (a Crazyflie that lost a
//! propeller turns at 30-60 rad/s, 0.5-1 rad in the 18 ms) the estimate settles that far behind
//! in yaw, and a yaw error about the body's own axis turns the tilt it holds the same angle
//! round in the body frame: the flight computer then rights the airframe along the wrong axis.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};

/// The largest mocap latency the estimator compensates (s).
pub const MAX_LATENCY_S: f64 = 0.1;

use crate::messages::{ImuSample, MocapSample};

/// Attitude and body rate as the flight computer believes them.
#[derive(Debug, Clone)]
pub struct AttitudeEstimator {
    gain: f64,
    q_world_body: Option<UnitQuaternion<f64>>,
    omega_body: Vector3<f64>,
    last_imu_t: Option<f64>,
    /// How old a mocap sample is on arrival (s); 0: compared with the current estimate.
    latency_s: f64,
    /// The estimates of the last `latency_s` and a little more, oldest first, with their times.
    past: VecDeque<(f64, UnitQuaternion<f64>)>,
}

impl AttitudeEstimator {
    /// An estimator with the given mocap correction gain (0..1 per sample).
    pub fn new(mocap_attitude_gain: f64) -> Self {
        Self {
            gain: mocap_attitude_gain,
            q_world_body: None,
            omega_body: Vector3::zeros(),
            last_imu_t: None,
            latency_s: 0.0,
            past: VecDeque::new(),
        }
    }

    /// The same estimator for mocap samples `latency_s` old on arrival (clamped to
    /// [`MAX_LATENCY_S`]).
    pub fn with_latency(mut self, latency_s: f64) -> Self {
        self.latency_s = latency_s.clamp(0.0, MAX_LATENCY_S);
        self
    }

    /// Propagate with a gyro sample.
    pub fn on_imu(&mut self, s: &ImuSample) {
        if let (Some(q), Some(t0)) = (self.q_world_body.as_mut(), self.last_imu_t) {
            let dt = s.t - t0;
            if dt > 0.0 {
                *q *= UnitQuaternion::from_scaled_axis(s.gyro_body * dt);
            }
        }
        self.omega_body = s.gyro_body;
        self.last_imu_t = Some(s.t);
        if self.latency_s > 0.0
            && let Some(q) = self.q_world_body
        {
            self.past.push_back((s.t, q));
            // Keep the newest estimate at least `latency_s` old, and none older.
            while self
                .past
                .get(1)
                .is_some_and(|(t1, _)| s.t - t1 >= self.latency_s - 1e-9)
            {
                self.past.pop_front();
            }
        }
    }

    /// Correct with a mocap attitude; the first sample initializes the estimate.
    pub fn on_mocap(&mut self, m: &MocapSample) {
        self.q_world_body = Some(match self.q_world_body {
            None => m.q_world_body,
            Some(q) if self.latency_s > 0.0 => {
                // The estimate of the sample's time (the oldest kept: `latency_s` old once the
                // gyro has run that long), and the world-frame rotation from it to the sample.
                let then = self.past.front().map_or(q, |(_, p)| *p);
                let error = m.q_world_body * then.inverse();
                let step = UnitQuaternion::identity()
                    .try_slerp(&error, self.gain, 1e-9)
                    .unwrap_or(error);
                // The kept estimates take the correction too, or the next samples would find
                // the same error again.
                for (_, p) in &mut self.past {
                    *p = step * *p;
                }
                step * q
            }
            Some(q) => q
                .try_slerp(&m.q_world_body, self.gain, 1e-9)
                .unwrap_or(m.q_world_body),
        });
    }

    /// The attitude estimate, once a mocap sample has initialized it.
    pub fn attitude(&self) -> Option<UnitQuaternion<f64>> {
        self.q_world_body
    }

    /// The latest body rate (rad/s).
    pub fn body_rate(&self) -> Vector3<f64> {
        self.omega_body
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_a_constant_rate() {
        let mut e = AttitudeEstimator::new(0.0);
        e.on_mocap(&MocapSample {
            t: 0.0,
            pos_world: Vector3::zeros(),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::identity(),
        });
        for k in 0..=1000 {
            e.on_imu(&ImuSample {
                t: k as f64 * 1e-3,
                accel_body: Vector3::zeros(),
                gyro_body: Vector3::new(0.0, 0.0, 0.5),
            });
        }
        let (_, _, yaw) = e.attitude().unwrap().euler_angles();
        assert!((yaw - 0.5).abs() < 1e-9, "yaw {yaw}");
    }

    #[test]
    fn converges_to_mocap() {
        let mut e = AttitudeEstimator::new(0.1);
        let q0 = UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0);
        let target = UnitQuaternion::identity();
        e.on_mocap(&MocapSample {
            t: 0.0,
            pos_world: Vector3::zeros(),
            vel_world: Vector3::zeros(),
            q_world_body: q0,
        });
        for _ in 0..200 {
            e.on_mocap(&MocapSample {
                t: 0.0,
                pos_world: Vector3::zeros(),
                vel_world: Vector3::zeros(),
                q_world_body: target,
            });
        }
        assert!(e.attitude().unwrap().angle_to(&target) < 1e-6);
    }

    /// A tilted airframe spinning at 30 rad/s about its own z axis, its gyro exact, its mocap
    /// attitude 18 ms old on arrival; the estimate starts 5 deg off. The angle (deg) between the
    /// world's vertical as the estimate holds it in the body frame and the true one, after 2 s.
    fn tilt_error_in_a_spin(latency_s: f64) -> f64 {
        let (rate, age, dt) = (Vector3::new(0.0, 0.0, 30.0), 0.018, 1e-3);
        let q0 = UnitQuaternion::from_euler_angles(0.2, 0.1, 0.0);
        let truth = |t: f64| q0 * UnitQuaternion::from_scaled_axis(rate * t);
        let mut e = AttitudeEstimator::new(0.05).with_latency(latency_s);
        e.on_mocap(&MocapSample {
            t: 0.0,
            pos_world: Vector3::zeros(),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::from_euler_angles(0.0, 0.087, 0.0) * truth(0.0),
        });
        let steps = 2000;
        for k in 0..=steps {
            let t = k as f64 * dt;
            e.on_imu(&ImuSample {
                t,
                accel_body: Vector3::zeros(),
                gyro_body: rate,
            });
            if k % 10 == 0 && t >= age {
                e.on_mocap(&MocapSample {
                    t: t - age,
                    pos_world: Vector3::zeros(),
                    vel_world: Vector3::zeros(),
                    q_world_body: truth(t - age),
                });
            }
        }
        let t = steps as f64 * dt;
        let up = |q: UnitQuaternion<f64>| q.inverse() * Vector3::z();
        up(e.attitude().unwrap()).angle(&up(truth(t))).to_degrees()
    }

    #[test]
    fn a_mocap_latency_known_keeps_the_tilt_right_in_a_spin() {
        // The spin turns the airframe 0.54 rad (31 deg) in 18 ms: compared with the current
        // estimate, the samples hold it that far behind in yaw, and the 12.8 deg tilt the
        // estimate knows turns with it about the body's z axis, 6.8 deg from the truth.
        let compensated = tilt_error_in_a_spin(0.018);
        let plain = tilt_error_in_a_spin(0.0);
        assert!(compensated < 0.1, "with the latency: {compensated} deg");
        assert!(plain > 5.0, "without: {plain} deg");
    }

    #[test]
    fn a_latency_beyond_the_kept_history_is_clamped() {
        let e = AttitudeEstimator::new(0.05).with_latency(1.0);
        assert_eq!(e.latency_s, MAX_LATENCY_S);
    }
}
