//! On-board attitude and body-rate loops.

use nalgebra::{UnitQuaternion, Vector3};

use crate::config::{AttitudeGains, RateGains};
use crate::pid::Pid;

/// The tilt of attitude `q` (body to world): the angle of the body z axis from the world's
/// vertical (rad, 0..π).
pub fn tilt(q: &UnitQuaternion<f64>) -> f64 {
    (q * Vector3::z()).z.clamp(-1.0, 1.0).acos()
}

/// Attitude loop, tilt first: the roll/pitch rate target turns the body's thrust axis onto the
/// desired one by the shortest arc, and the yaw rate target turns the heading about it; each
/// error times its gain is the body-rate target. Splitting them keeps a large yaw error (a
/// collision's spin) out of the roll and pitch rates: a single rotation-vector error of a
/// combined tilt and half-turn yaw points mostly along z and tilts the vehicle along a detour.
/// The Crazyflie firmware's attitude PID separates them the same way (roll and pitch apart from
/// yaw), as does PX4's reduced-attitude controller. For small errors both are the same.
#[derive(Debug, Clone)]
pub struct AttitudeController {
    /// Gains in use (replaceable at run time, for gain scheduling).
    pub gains: AttitudeGains,
}

impl AttitudeController {
    /// Body-rate target (rad/s) that turns `q_est` towards `q_des`.
    pub fn update(&self, q_des: &UnitQuaternion<f64>, q_est: &UnitQuaternion<f64>) -> Vector3<f64> {
        let z = Vector3::z();
        let (e_z, e_zd) = (q_est * z, q_des * z);
        let q_tilt = UnitQuaternion::rotation_between(&e_z, &e_zd).unwrap_or_else(|| {
            // Upside down: any horizontal axis; the body x axis.
            UnitQuaternion::from_axis_angle(&(q_est * Vector3::x_axis()), std::f64::consts::PI)
        });
        // The reduced attitude: tilted onto the desired thrust axis, heading kept.
        let q_red = q_tilt * q_est;
        let tilt = (q_est.inverse() * q_red).scaled_axis();
        let yaw = (q_red.inverse() * q_des).scaled_axis().z;
        let g = &self.gains;
        Vector3::new(
            (g.kp_rp * tilt.x).clamp(-g.max_rate_rp, g.max_rate_rp),
            (g.kp_rp * tilt.y).clamp(-g.max_rate_rp, g.max_rate_rp),
            (g.kp_yaw * yaw).clamp(-g.max_rate_yaw, g.max_rate_yaw),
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

/// The roll/pitch torque led by the turn the airframe makes while the motors respond.
///
/// A torque demand fixed in the world turns in the body frame at `-ω_z`; the motors deliver it
/// through a first-order lag `τ`, which on a vector turning at `ω_z` is a phase lag of
/// `atan(ω_z τ)`: a Crazyflie spinning at 15 rad/s after a propeller strike (τ = 72 ms) would
/// get its roll/pitch correction 47° off the axis it asked for, and the tilt correction would
/// spiral. Turning the demand ahead by that angle cancels the lag's turn (its amplitude loss,
/// `1 / sqrt(1 + (ω_z τ)²)`, is left: the rotors are near saturation in such a spin). At hover
/// (ω_z ≈ 0) it changes nothing.
pub fn lead_for_spin(torque: &Vector3<f64>, omega_z: f64, tau: f64) -> Vector3<f64> {
    let phi = -(omega_z * tau).atan();
    let (s, c) = phi.sin_cos();
    Vector3::new(
        c * torque.x - s * torque.y,
        s * torque.x + c * torque.y,
        torque.z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid::PidGains;

    fn controller() -> AttitudeController {
        AttitudeController {
            gains: AttitudeGains {
                kp_rp: 5.0,
                kp_yaw: 2.0,
                max_rate_rp: 100.0,
                max_rate_yaw: 100.0,
            },
        }
    }

    #[test]
    fn attitude_error_maps_to_rates_in_the_body_frame() {
        let c = controller();
        let q_des = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0);
        let rate = c.update(&q_des, &UnitQuaternion::identity());
        assert!((rate.x - 0.5).abs() < 1e-12 && rate.y.abs() < 1e-12 && rate.z.abs() < 1e-12);
        // The same error seen from a yawed vehicle is still a roll-rate request.
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        let rate = c.update(&(yaw * q_des), &yaw);
        assert!((rate.x - 0.5).abs() < 1e-9 && rate.y.abs() < 1e-9);
        // A pure yaw error asks for yaw rate only.
        let rate = c.update(&yaw, &UnitQuaternion::identity());
        assert!(rate.xy().norm() < 1e-9 && (rate.z - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_large_yaw_error_leaves_the_tilt_correction_alone() {
        let c = controller();
        // Level target; the vehicle rolled 0.3 rad and spun 170 deg.
        let q_est = UnitQuaternion::from_euler_angles(0.3, 0.0, 170f64.to_radians());
        let rate = c.update(&UnitQuaternion::identity(), &q_est);
        // Exactly the roll back of a vehicle that did not spin, and the yaw back.
        assert!(
            (rate.x + 1.5).abs() < 1e-9 && rate.y.abs() < 1e-9,
            "{rate:?}"
        );
        assert!(
            (rate.z + 2.0 * 170f64.to_radians()).abs() < 0.05,
            "{rate:?}"
        );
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

    #[test]
    fn a_turning_torque_through_a_first_order_lag_arrives_on_the_axis_asked_for() {
        // Simulate the lag on a world-fixed demand seen from a body spinning at w: the
        // delivered body-frame torque, turned back to the world, must point where the demand
        // does once the led command is used.
        let (w, tau, dt) = (15.0f64, 0.072, 1e-4);
        let demand_world = Vector3::new(1.0, 0.0, 0.0);
        let mut delivered = Vector3::zeros();
        let mut yaw: f64 = 0.0;
        for _ in 0..20000 {
            let to_body = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw);
            let cmd = lead_for_spin(&(to_body * demand_world), w, tau);
            delivered += (cmd - delivered) * (dt / tau);
            yaw += w * dt;
        }
        let to_world = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let d = to_world * delivered;
        let angle = d.y.atan2(d.x);
        assert!(
            angle.abs() < 0.01,
            "delivered {:.1} deg off",
            angle.to_degrees()
        );
        // Without the lead it arrives atan(w tau) late.
        let mut lagged = Vector3::zeros();
        let mut yaw: f64 = 0.0;
        for _ in 0..20000 {
            let to_body = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw);
            lagged += (to_body * demand_world - lagged) * (dt / tau);
            yaw += w * dt;
        }
        let d = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * lagged;
        assert!((d.y.atan2(d.x) - (w * tau).atan()).abs() < 0.01);
    }
}
