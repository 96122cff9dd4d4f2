//! The closed internal controller of a velocity-command vehicle (a Tello): velocity loop ->
//! tilt and thrust -> attitude PD -> rotor thrusts. It is part of the vehicle model, a black box
//! to the flight stack, as on the real drone; like the real one it uses its own state estimate,
//! modelled here as exact.

use nalgebra::{Matrix4, UnitQuaternion, Vector3, Vector4};

use crate::GRAVITY;
use crate::params::{InternalControllerParams, VehicleParams};
use crate::world::TrueState;

/// Velocity controller state.
#[derive(Debug, Clone)]
pub struct InternalController {
    gains: InternalControllerParams,
    mass: f64,
    inertia: Vector3<f64>,
    alloc_inv: Matrix4<f64>,
    thrust_min: f64,
    thrust_max: f64,
    integral: Vector3<f64>,
}

impl InternalController {
    /// The internal controller of `p` (which must have an `internal_controller` table).
    pub fn new(p: &VehicleParams) -> Option<Self> {
        let gains = p.internal_controller?;
        let mut m = Matrix4::zeros();
        for i in 0..4 {
            let r = p.rotors.positions_m[i];
            m[(0, i)] = 1.0;
            m[(1, i)] = r[1];
            m[(2, i)] = -r[0];
            m[(3, i)] = -p.rotors.spin[i].sign() * p.motor.yaw_moment_per_thrust_m;
        }
        Some(Self {
            gains,
            mass: p.body.mass_kg,
            inertia: Vector3::from(p.body.inertia_kgm2),
            alloc_inv: m.try_inverse()?,
            thrust_min: p.motor.thrust_min_n,
            thrust_max: p.motor.thrust_max_n,
            integral: Vector3::zeros(),
        })
    }

    /// The rate the controller runs at (Hz).
    pub fn rate_hz(&self) -> f64 {
        self.gains.rate_hz
    }

    /// Rotor thrust commands (N) to track `vel_world` and `yaw_rate` from state `s`, over `dt`.
    pub fn update(
        &mut self,
        vel_world: &Vector3<f64>,
        yaw_rate: f64,
        s: &TrueState,
        dt: f64,
    ) -> [f64; 4] {
        let g = &self.gains;
        let ev = vel_world - s.vel_world;
        self.integral.x = (self.integral.x + ev.x * dt).clamp(-1.0, 1.0);
        self.integral.y = (self.integral.y + ev.y * dt).clamp(-1.0, 1.0);
        let mut f = Vector3::new(
            g.vel_kp_xy * ev.x + g.vel_ki_xy * self.integral.x,
            g.vel_kp_xy * ev.y + g.vel_ki_xy * self.integral.y,
            g.vel_kp_z * ev.z + GRAVITY,
        );
        f.z = f.z.max(0.2 * GRAVITY);
        let max_xy = f.z * g.max_tilt_deg.to_radians().tan();
        let h = (f.x * f.x + f.y * f.y).sqrt();
        if h > max_xy {
            f.x *= max_xy / h;
            f.y *= max_xy / h;
        }
        let z_des = f.normalize();
        let z_now = s.q_world_body * Vector3::z();
        // Tilt error as a body-frame rotation vector taking z_now to z_des.
        let tilt = UnitQuaternion::rotation_between(&z_now, &z_des)
            .unwrap_or_else(UnitQuaternion::identity);
        let e_body = s.q_world_body.inverse() * tilt.scaled_axis();
        let w = s.omega_body;
        let alpha = Vector3::new(
            g.att_kp * e_body.x - g.att_kd * w.x,
            g.att_kp * e_body.y - g.att_kd * w.y,
            g.yaw_rate_kp * (yaw_rate - w.z),
        );
        let torque = self.inertia.component_mul(&alpha) + w.cross(&self.inertia.component_mul(&w));
        let thrust = self.mass * f.dot(&z_now).max(0.0);
        let t = self.alloc_inv * Vector4::new(thrust, torque.x, torque.y, torque.z);
        [0, 1, 2, 3].map(|i| t[i].clamp(self.thrust_min, self.thrust_max))
    }
}
