//! On-board attitude and body-rate loops.

use nalgebra::{UnitQuaternion, Vector3};

use crate::config::{AttitudeGains, RateGains};
use crate::pid::Pid;

/// Attitude loop: the attitude error as a rotation vector in the body frame, times a gain per
/// axis, is the body-rate target.
#[derive(Debug, Clone)]
pub struct AttitudeController {
    /// Gains in use (replaceable at run time, for gain scheduling).
    pub gains: AttitudeGains,
}

impl AttitudeController {
    /// Body-rate target (rad/s) that turns `q_est` towards `q_des`.
    pub fn update(&self, q_des: &UnitQuaternion<f64>, q_est: &UnitQuaternion<f64>) -> Vector3<f64> {
        let q_err = q_est.inverse() * q_des;
        // Shortest rotation: the scaled axis of q_err is already in (-pi, pi].
        let e = q_err.scaled_axis();
        let g = &self.gains;
        Vector3::new(
            (g.kp_rp * e.x).clamp(-g.max_rate_rp, g.max_rate_rp),
            (g.kp_rp * e.y).clamp(-g.max_rate_rp, g.max_rate_rp),
            (g.kp_yaw * e.z).clamp(-g.max_rate_yaw, g.max_rate_yaw),
        )
    }
}

/// Body-rate loop: a PID per axis gives the angular acceleration; the torque is
/// `I * alpha + omega x (I omega)` with the nominal inertia.
#[derive(Debug, Clone)]
pub struct RateController {
    axes: [Pid; 3],
    inertia_diag: Vector3<f64>,
}

impl RateController {
    /// A rate controller for the nominal inertia (kg m², principal axes).
    pub fn new(gains: RateGains, inertia_diag: Vector3<f64>) -> Self {
        Self {
            axes: [
                Pid::new(gains.roll),
                Pid::new(gains.pitch),
                Pid::new(gains.yaw),
            ],
            inertia_diag,
        }
    }

    /// Replace the gains (keeps the integrators).
    pub fn set_gains(&mut self, gains: RateGains) {
        self.axes[0].gains = gains.roll;
        self.axes[1].gains = gains.pitch;
        self.axes[2].gains = gains.yaw;
    }

    /// Clear the integrators.
    pub fn reset(&mut self) {
        self.axes.iter_mut().for_each(Pid::reset);
    }

    /// Body torque (N m) for the rate target, from the measured body rate, over `dt`.
    pub fn update(
        &mut self,
        rate_des: &Vector3<f64>,
        omega: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let mut alpha = Vector3::zeros();
        for i in 0..3 {
            alpha[i] = self.axes[i].update(rate_des[i], omega[i], None, dt);
        }
        let i = self.inertia_diag;
        let i_omega = Vector3::new(i.x * omega.x, i.y * omega.y, i.z * omega.z);
        Vector3::new(i.x * alpha.x, i.y * alpha.y, i.z * alpha.z) + omega.cross(&i_omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid::PidGains;

    #[test]
    fn attitude_error_maps_to_rates_in_the_body_frame() {
        let c = AttitudeController {
            gains: AttitudeGains {
                kp_rp: 5.0,
                kp_yaw: 2.0,
                max_rate_rp: 100.0,
                max_rate_yaw: 100.0,
            },
        };
        let q_des = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0);
        let rate = c.update(&q_des, &UnitQuaternion::identity());
        assert!((rate.x - 0.5).abs() < 1e-12 && rate.y.abs() < 1e-12 && rate.z.abs() < 1e-12);
        // The same error seen from a yawed vehicle is still a roll-rate request.
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        let rate = c.update(&(yaw * q_des), &yaw);
        assert!((rate.x - 0.5).abs() < 1e-9 && rate.y.abs() < 1e-9);
    }

    #[test]
    fn rate_loop_torque_scales_with_inertia() {
        let g = RateGains {
            roll: PidGains::p(10.0),
            pitch: PidGains::p(10.0),
            yaw: PidGains::p(5.0),
        };
        let mut c = RateController::new(g, Vector3::new(1e-5, 2e-5, 3e-5));
        let tau = c.update(&Vector3::new(1.0, 1.0, 1.0), &Vector3::zeros(), 1e-3);
        assert!((tau.x - 1e-4).abs() < 1e-15 && (tau.y - 2e-4).abs() < 1e-15);
        assert!((tau.z - 1.5e-4).abs() < 1e-15);
    }
}
