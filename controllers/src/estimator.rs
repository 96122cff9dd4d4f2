//! On-board attitude estimator: gyro integration at the IMU rate, pulled towards the mocap
//! attitude (sent over the radio link) by a complementary gain. The accelerometer is not used for
//! attitude, so impacts do not corrupt it.

use nalgebra::{UnitQuaternion, Vector3};

use crate::messages::{ImuSample, MocapSample};

/// Attitude and body rate as the flight computer believes them.
#[derive(Debug, Clone)]
pub struct AttitudeEstimator {
    gain: f64,
    q_world_body: Option<UnitQuaternion<f64>>,
    omega_body: Vector3<f64>,
    last_imu_t: Option<f64>,
}

impl AttitudeEstimator {
    /// An estimator with the given mocap correction gain (0..1 per sample).
    pub fn new(mocap_attitude_gain: f64) -> Self {
        Self {
            gain: mocap_attitude_gain,
            q_world_body: None,
            omega_body: Vector3::zeros(),
            last_imu_t: None,
        }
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
    }

    /// Correct with a mocap attitude; the first sample initializes the estimate.
    pub fn on_mocap(&mut self, m: &MocapSample) {
        self.q_world_body = Some(match self.q_world_body {
            None => m.q_world_body,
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
}
