//! Position controller: position and velocity error -> collective thrust and attitude target.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::GRAVITY;
use crate::config::PositionGains;
use crate::messages::{AttitudeTarget, Setpoint};
use crate::pid::Pid;

/// Cascaded outer loop of a low-level vehicle: a PID per world axis gives the desired
/// acceleration, which fixes the thrust direction (tilt-limited) and, with the yaw target, the
/// attitude target; the thrust per unit mass is the desired specific force projected on the
/// current body z axis.
#[derive(Debug, Clone)]
pub struct PositionController {
    gains: PositionGains,
    /// Proportional-integral part per axis (the derivative is taken on the velocity error).
    axes: [Pid; 3],
    kd: [f64; 3],
}

impl PositionController {
    /// A controller at rest.
    pub fn new(gains: PositionGains) -> Self {
        let pi = |mut g: crate::pid::PidGains| {
            g.kd = 0.0;
            g.out_limit = f64::INFINITY;
            Pid::new(g)
        };
        Self {
            gains,
            axes: [pi(gains.xy), pi(gains.xy), pi(gains.z)],
            kd: [gains.xy.kd, gains.xy.kd, gains.z.kd],
        }
    }

    /// Clear integrators and derivative memory.
    pub fn reset(&mut self) {
        self.axes.iter_mut().for_each(Pid::reset);
    }

    /// The integrators' outputs per world axis (m/s²).
    pub fn integrals(&self) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.axes[i].integral())
    }

    /// One update over `dt` from the estimated position, velocity and attitude.
    pub fn update(
        &mut self,
        sp: &Setpoint,
        pos_world: &Vector3<f64>,
        vel_world: &Vector3<f64>,
        q_world_body: &UnitQuaternion<f64>,
        dt: f64,
    ) -> AttitudeTarget {
        let mut err = sp.pos_world - pos_world;
        if err.norm() > self.gains.max_error_m {
            err *= self.gains.max_error_m / err.norm();
        }
        let mut acc = Vector3::zeros();
        for i in 0..3 {
            // PID on the error with the derivative on the velocity error (setpoint velocity is a
            // feed-forward, the measured velocity damps).
            let d_err = sp.vel_world[i] - vel_world[i];
            let limit = if i < 2 {
                self.gains.xy.out_limit
            } else {
                self.gains.z.out_limit
            };
            let pi = self.axes[i].update(err[i], 0.0, None, dt);
            acc[i] = (pi + self.kd[i] * d_err + sp.acc_world[i]).clamp(-limit, limit);
        }
        // Specific force the rotors must deliver, with the tilt limited.
        let mut f = acc + Vector3::new(0.0, 0.0, GRAVITY);
        f.z = f.z.max(0.2 * GRAVITY);
        let max_xy = f.z * self.gains.max_tilt_deg.to_radians().tan();
        let xy = Vector3::new(f.x, f.y, 0.0);
        if xy.norm() > max_xy {
            let s = max_xy / xy.norm();
            f.x *= s;
            f.y *= s;
        }
        let z_des = f.normalize();
        let q_des = attitude_from_thrust_dir_and_yaw(&z_des, sp.yaw);
        let z_now = q_world_body * Vector3::z();
        let thrust_acc = f.dot(&z_now).max(0.0);
        AttitudeTarget {
            thrust_acc,
            q_world_body: q_des,
        }
    }
}

/// The attitude whose body z is `z_des` and whose heading is `yaw` (x axis in the vertical plane
/// of the heading).
pub fn attitude_from_thrust_dir_and_yaw(z_des: &Vector3<f64>, yaw: f64) -> UnitQuaternion<f64> {
    let x_c = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let mut y_b = z_des.cross(&x_c);
    if y_b.norm() < 1e-6 {
        y_b = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    }
    let y_b = y_b.normalize();
    let x_b = y_b.cross(z_des);
    let m = Matrix3::from_columns(&[x_b, y_b, *z_des]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid::PidGains;

    fn gains() -> PositionGains {
        PositionGains {
            xy: PidGains::p(2.0),
            z: PidGains::p(2.0),
            max_tilt_deg: 30.0,
            max_error_m: 1.0,
        }
    }

    #[test]
    fn at_the_setpoint_it_asks_for_gravity_level() {
        let mut c = PositionController::new(gains());
        let sp = Setpoint {
            pos_world: Vector3::new(0.0, 0.0, 1.0),
            vel_world: Vector3::zeros(),
            acc_world: Vector3::zeros(),
            yaw: 0.3,
        };
        let out = c.update(
            &sp,
            &sp.pos_world,
            &Vector3::zeros(),
            &UnitQuaternion::identity(),
            0.01,
        );
        assert!((out.thrust_acc - GRAVITY).abs() < 1e-12);
        let (r, p, y) = out.q_world_body.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12 && (y - 0.3).abs() < 1e-12);
    }

    #[test]
    fn tilt_is_limited_and_towards_the_error() {
        let mut c = PositionController::new(gains());
        let sp = Setpoint {
            pos_world: Vector3::new(10.0, 0.0, 1.0),
            vel_world: Vector3::zeros(),
            acc_world: Vector3::zeros(),
            yaw: 0.0,
        };
        let out = c.update(
            &sp,
            &Vector3::new(0.0, 0.0, 1.0),
            &Vector3::zeros(),
            &UnitQuaternion::identity(),
            0.01,
        );
        let z = out.q_world_body * Vector3::z();
        let tilt = z.z.acos();
        assert!(tilt <= 30f64.to_radians() + 1e-9, "tilt {tilt}");
        assert!(z.x > 0.0, "should lean towards +x");
    }
}
