//! The fault response's reduced attitude on the two rotors beside a lost one, about the
//! airframe's spin (after Mueller and D'Andrea 2014, "Stability and control of a quadrocopter
//! despite the complete loss of one, two, or three propellers").
//!
//! With one rotor lost and the one opposite it stopped, the two left (its neighbours, which
//! turn the same way) hold the weight; their drag torques, unbalanced, spin the airframe about
//! its thrust axis. Their thrust difference `u` gives a torque about one body axis only,
//! `u e` with `e = (y_n, -x_n, 0)` for a neighbour at `(x_n, y_n)`: the other axis is reached
//! through the spin, which couples the roll and pitch rates,
//!
//! `ṗ = -c q + e_x u / I_x`, `q̇ = c p + e_y u / I_y`, `c = ((I_z - I_x) r + h) / I_x`
//!
//! (Euler's equation with the rotors' angular momentum `h` about body z). The thrust axis
//! follows the world's vertical seen from the body, `n = R^T ẑ`, which turns with the body:
//! `ṅ_x = r n_y - q`, `ṅ_y = p - r n_x`. The motors deliver `u` through their first-order lag.
//! On the state `(p, q, n_x, n_y, u_delivered)` the controller is the discrete LQR of this
//! model, linearised about the present yaw rate `r` and rotor momentum (the airframe's spin
//! keeps growing, so the gain is scheduled on them). Rather than cancel the coupling, as a rate
//! loop does with torque it has only one way about one axis, it uses it.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::config::AirframeModel;
use crate::fault::SpinConfig;

type M5 = SMatrix<f64, 5, 5>;
type V5 = SVector<f64, 5>;

/// LQR weights `(rate, tilt, input)` from Bryson's rule.
fn weights(cfg: &SpinConfig) -> (f64, f64, f64) {
    (
        cfg.max_rate_radps.powi(-2),
        cfg.max_tilt_deg.to_radians().powi(-2),
        cfg.max_thrust_difference_n.powi(-2),
    )
}

/// The discrete model `x' = A x + B u` over a step `dt` (explicit Euler: the fastest dynamics,
/// the spin of 35 rad/s at most in the gyro's range, turn 0.07 rad in a 2 ms step).
fn model(r: f64, c: f64, e: &Vector3<f64>, inertia: &Vector3<f64>, tau: f64, dt: f64) -> (M5, V5) {
    let mut a = M5::zeros();
    a[(0, 1)] = -c;
    a[(0, 4)] = e.x / inertia.x;
    a[(1, 0)] = c;
    a[(1, 4)] = e.y / inertia.y;
    a[(2, 1)] = -1.0;
    a[(2, 3)] = r;
    a[(3, 0)] = 1.0;
    a[(3, 2)] = -r;
    a[(4, 4)] = -1.0 / tau;
    let mut b = V5::zeros();
    b[4] = dt / tau;
    (M5::identity() + a * dt, b)
}

/// The LQR gain `k` (`u = -k · x`) of the model: the discrete Riccati equation solved by the
/// structure-preserving doubling algorithm (quadratic convergence: a few tens of 5 x 5 steps),
/// `None` if it does not settle (a model without a stabilising gain).
pub fn gain(
    r: f64,
    c: f64,
    e: &Vector3<f64>,
    inertia: &Vector3<f64>,
    tau: f64,
    dt: f64,
    w: (f64, f64, f64),
) -> Option<V5> {
    let (a0, b) = model(r, c, e, inertia, tau, dt);
    let (mut a, mut g, mut h) = (
        a0,
        b * b.transpose() / w.2,
        M5::from_diagonal(&V5::new(w.0, w.0, w.1, w.1, 0.0)),
    );
    for _ in 0..60 {
        let inv = (M5::identity() + g * h).try_inverse()?;
        let a_inv = a * inv;
        let h_next = h + a.transpose() * h * inv * a;
        let g_next = g + a_inv * g * a.transpose();
        a = a_inv * a;
        let change = (h_next - h).abs().max();
        h = h_next;
        g = g_next;
        if change <= 1e-12 * h.abs().max() {
            let pb = h * b;
            return Some(a0.transpose() * pb / (w.2 + b.dot(&pb)));
        }
    }
    None
}

/// The response's attitude control after rotor `lost` is given up.
#[derive(Debug, Clone)]
pub struct SpinController {
    neighbours: (usize, usize),
    /// Torque per newton of thrust difference (m, body frame).
    e: Vector3<f64>,
    weights: (f64, f64, f64),
    /// The last gain computed (kept where a model has none).
    gain: V5,
    /// The thrust difference the motors deliver by now (N), from the commands through their lag.
    delivered: f64,
}

impl SpinController {
    /// The controller for the loss of rotor `lost` (0-based) on airframe `a`.
    pub fn new(cfg: &SpinConfig, a: &AirframeModel, lost: usize) -> Self {
        let neighbours = ((lost + 1) % 4, (lost + 3) % 4);
        let hub = a.rotor_pos_body[neighbours.0];
        Self {
            neighbours,
            e: Vector3::new(hub.y, -hub.x, 0.0),
            weights: weights(cfg),
            gain: V5::zeros(),
            delivered: 0.0,
        }
    }

    /// Rotor thrusts (N) for a collective `thrust` (N) at body rate `omega` (rad/s) with the
    /// world's vertical at `up_body` in the body frame, the rotors having been asked for
    /// `last` (N) one step `dt` (s) ago (the gain is kept over a step of no length). The lost
    /// rotor and the one opposite it get the minimum; the thrust difference comes first, the
    /// collective takes what room is left.
    pub fn step(
        &mut self,
        a: &AirframeModel,
        thrust: f64,
        omega: &Vector3<f64>,
        up_body: &Vector3<f64>,
        last: &[f64; 4],
        dt: f64,
    ) -> [f64; 4] {
        let h = a.rotor_momentum(last);
        let i = a.inertia_diag;
        let r = omega.z;
        let c = ((i.z - i.x) * r + h) / i.x;
        if let Some(k) = (dt > 0.0)
            .then(|| gain(r, c, &self.e, &i, a.motor_tau, dt, self.weights))
            .flatten()
        {
            self.gain = k;
        }
        let k = self.gain;
        let x = V5::new(omega.x, omega.y, up_body.x, up_body.y, self.delivered);
        let u = -k.dot(&x);
        let room = u.abs().min(a.thrust_max - a.thrust_min);
        let f = thrust
            .clamp(2.0 * a.thrust_min, 2.0 * a.thrust_max)
            .min(2.0 * a.thrust_max - room)
            .max(2.0 * a.thrust_min + room);
        let (n1, n2) = self.neighbours;
        let mut out = [a.thrust_min; 4];
        out[n1] = ((f + u) / 2.0).clamp(a.thrust_min, a.thrust_max);
        out[n2] = ((f - u) / 2.0).clamp(a.thrust_min, a.thrust_max);
        self.delivered += (out[n1] - out[n2] - self.delivered) * (dt / a.motor_tau).min(1.0);
        out
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{UnitQuaternion, Vector3};

    use super::*;
    use crate::config::{euler_step, test_airframe};

    const CFG: SpinConfig = SpinConfig {
        max_rate_radps: 30.0,
        max_tilt_deg: 18.0,
        max_thrust_difference_n: 0.1,
    };

    #[test]
    fn the_gain_stabilises_the_linear_model_over_the_gyro_range() {
        let a = test_airframe();
        let e = {
            let hub = a.rotor_pos_body[1];
            Vector3::new(hub.y, -hub.x, 0.0)
        };
        let i = a.inertia_diag;
        let dt = 0.002;
        for r in [-34.0, -20.0, -5.0, 5.0, 20.0, 34.0] {
            for h in [0.0, 5e-4] {
                let c = ((i.z - i.x) * r + h) / i.x;
                let k = gain(r, c, &e, &i, a.motor_tau, dt, weights(&CFG)).expect("a gain");
                let (ad, bd) = model(r, c, &e, &i, a.motor_tau, dt);
                let closed = ad - bd * k.transpose();
                let radius = closed
                    .complex_eigenvalues()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                assert!(radius < 1.0, "r {r}, h {h}: spectral radius {radius}");
                // Open loop the spin alone does not bring the thrust axis back.
                let open = ad
                    .complex_eigenvalues()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                assert!(open >= 1.0 - 1e-9, "r {r}: open-loop radius {open}");
            }
        }
    }

    /// Euler's equation of the airframe on the two rotors beside lost rotor 0, with their drag
    /// torques, their angular momentum and the motors' lag, from a tilt of `tilt_deg` and a
    /// yaw rate of `r0`: the largest tilt over the last 0.2 s of `seconds`.
    fn fly(tilt_deg: f64, r0: f64, seconds: f64, mut ctl: Option<SpinController>) -> f64 {
        let mut a = test_airframe();
        a.rotor_momentum_per_sqrt_thrust = 7.4e-4;
        let weight = a.mass * 9.81;
        let (sub, dt) = (20, 0.002);
        let h_dt = dt / sub as f64;
        let mut q = UnitQuaternion::from_euler_angles(tilt_deg.to_radians(), 0.0, 0.0);
        let mut w = Vector3::new(0.0, 0.0, r0);
        let mut delivered = [0.0, weight / 2.0, 0.0, weight / 2.0];
        let mut asked = delivered;
        let mut worst: f64 = 0.0;
        let steps = (seconds / dt) as usize;
        for step in 0..steps {
            let up = q.inverse() * Vector3::z();
            asked = match ctl.as_mut() {
                Some(c) => c.step(&a, weight / up.z.max(0.5), &w, &up, &asked, dt),
                None => [0.0, weight / 2.0, 0.0, weight / 2.0],
            };
            for _ in 0..sub {
                for (d, asked) in delivered.iter_mut().zip(&asked) {
                    *d += (asked - *d) * h_dt / a.motor_tau;
                }
                let mut tau = Vector3::zeros();
                for (k, &d) in delivered.iter().enumerate() {
                    tau += a.rotor_pos_body[k].cross(&Vector3::new(0.0, 0.0, d));
                    tau.z -= a.rotor_spin[k] * a.yaw_moment_per_thrust * d;
                }
                let momentum = a.rotor_momentum_per_sqrt_thrust;
                euler_step(&a, &mut w, tau, &delivered, momentum, h_dt);
                q *= UnitQuaternion::from_scaled_axis(w * h_dt);
            }
            if step as f64 * dt >= seconds - 0.2 {
                let tilt = crate::attitude::tilt(&q).to_degrees();
                worst = worst.max(tilt);
            }
        }
        worst
    }

    #[test]
    fn two_rotors_right_a_tilted_spinning_airframe() {
        let a = test_airframe();
        for (tilt, r0) in [(20.0, -20.0), (40.0, -25.0), (10.0, -5.0)] {
            let ctl = SpinController::new(&CFG, &a, 0);
            let end = fly(tilt, r0, 1.0, Some(ctl));
            assert!(
                end < 5.0,
                "from {tilt} deg at {r0} rad/s: {end} deg after 0.8 s"
            );
        }
        // The same two rotors held at half the weight each do not.
        assert!(fly(20.0, -20.0, 1.0, None) > 20.0);
    }
}
