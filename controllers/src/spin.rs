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
//!
//! Where the vehicle file gives it a limit (`max_opposite_thrust_n`), the rotor opposite the
//! lost one is a second input: it alone gives torque about the other body axis, one way only
//! (its thrust cannot pull). The two-input LQR of the same model with that rotor's lag asks
//! for it; where it asks for thrust, the rotor gets it, and where it asks for none, the
//! single-input gain flies, which knows that rotor gives nothing. Left on, its torque would
//! tip a hovering airframe: the limit weighs it so that it stops a tumble an impact leaves
//! about that axis, and then stops.
//!
//! Why that rotor does not carry weight as well (Mueller and D'Andrea's three-propeller
//! solution, the spin axis tilted off body z so that the spin's gyroscopic torque holds the
//! opposite rotor's): held steady, its torque `f g` needs a roll/pitch rate of
//! `|ω_xy| = f |g| / |c I_x|`, a tilt of the spin axis of `atan(|ω_xy| / |r|)`. The yaw rate
//! comes from the two rotors' drag, against their spin, so `r` and their momentum `h` have
//! opposite signs and `c I_x = h - (I_z - I_x) |r|` shrinks as the spin grows. On the
//! Crazyflie, the two at their 0.142 N limit (`h` = 7.4e-4 (2 sqrt(0.142) - sqrt(f)) N m s,
//! `I_z - I_x` = 1.27e-5 kg m², `|g|` = 0.046 m) at 20 rad/s: 0.02 N from the opposite rotor
//! tilts the axis by 13° (`c I_x` = 2.0e-4 N m s) and adds 0.45 m/s² to the two rotors'
//! 0.71 m/s² of lift to spare, the most any opposite thrust adds there (0.34 at 10 rad/s,
//! 0.38 at 25); 0.05 N tilts it by 40° and gives less lift than none. All three rotors at their
//! limit would give 5.97 m/s²: no spinning equilibrium of this airframe comes near it.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::config::AirframeModel;
use crate::fault::SpinConfig;

type M5 = SMatrix<f64, 5, 5>;
type V5 = SVector<f64, 5>;
type M6 = SMatrix<f64, 6, 6>;
type V6 = SVector<f64, 6>;
type B6 = SMatrix<f64, 6, 2>;
type K6 = SMatrix<f64, 2, 6>;

/// LQR weights `(rate, tilt, input)` from Bryson's rule.
fn weights(cfg: &SpinConfig) -> (f64, f64, f64) {
    (
        cfg.max_rate_radps.powi(-2),
        cfg.max_tilt_deg.to_radians().powi(-2),
        cfg.max_thrust_difference_n.powi(-2),
    )
}

/// The discrete model `x' = A x + B u` over a step `dt` (explicit Euler: the fastest dynamics,
/// the spin of 35 rad/s at most in the gyro's range, turn 0.07 rad in a 2 ms step): the first
/// five states of [`model2`] with the thrust difference alone.
fn model(r: f64, c: f64, e: &Vector3<f64>, inertia: &Vector3<f64>, tau: f64, dt: f64) -> (M5, V5) {
    let g = Vector3::zeros();
    let (a, b) = model2(&Plant {
        r,
        c,
        e,
        g: &g,
        inertia,
        tau,
        dt,
    });
    (
        a.fixed_view::<5, 5>(0, 0).into_owned(),
        b.fixed_view::<5, 1>(0, 0).into_owned(),
    )
}

/// The stabilising solution `P` of the discrete Riccati equation of `A = a0` with
/// `G = B R^-1 B^T = g` and state weight `q`, by the structure-preserving doubling algorithm
/// (quadratic convergence: a few tens of steps), `None` if it does not settle (a model
/// without a stabilising gain).
fn riccati<const N: usize>(
    a0: SMatrix<f64, N, N>,
    g: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let (mut a, mut g, mut h) = (a0, g, q);
    for _ in 0..60 {
        let inv = (SMatrix::<f64, N, N>::identity() + g * h).try_inverse()?;
        let a_inv = a * inv;
        let h_next = h + a.transpose() * h * inv * a;
        let g_next = g + a_inv * g * a.transpose();
        a = a_inv * a;
        let change = (h_next - h).abs().max();
        h = h_next;
        g = g_next;
        if change <= 1e-12 * h.abs().max() {
            return Some(h);
        }
    }
    None
}

/// The LQR gain `k` (`u = -k · x`) of the model, `None` where [`riccati`] has no solution.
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
    let q = M5::from_diagonal(&V5::new(w.0, w.0, w.1, w.1, 0.0));
    let p = riccati(a0, b * b.transpose() / w.2, q)?;
    let pb = p * b;
    Some(a0.transpose() * pb / (w.2 + b.dot(&pb))).filter(|k| k.iter().all(|x| x.is_finite()))
}

/// What the response's linear model is made of.
struct Plant<'a> {
    /// Yaw rate (rad/s).
    r: f64,
    /// The roll/pitch coupling `((I_z - I_x) r + h) / I_x` (rad/s).
    c: f64,
    /// Torque per newton of the side rotors' thrust difference (m, body frame).
    e: &'a Vector3<f64>,
    /// Torque per newton of the opposite rotor's thrust (m, body frame).
    g: &'a Vector3<f64>,
    /// Principal moments of inertia (kg m²).
    inertia: &'a Vector3<f64>,
    /// Motor time constant (s).
    tau: f64,
    /// Step (s).
    dt: f64,
}

/// The model with the opposite rotor's thrust as a second input: the state
/// `(p, q, n_x, n_y, u_delivered, f_delivered)`, the inputs `(u, f)`.
fn model2(p: &Plant) -> (M6, B6) {
    let Plant {
        r,
        c,
        e,
        g,
        inertia,
        tau,
        dt,
    } = *p;
    let mut a = M6::zeros();
    a[(0, 1)] = -c;
    a[(0, 4)] = e.x / inertia.x;
    a[(0, 5)] = g.x / inertia.x;
    a[(1, 0)] = c;
    a[(1, 4)] = e.y / inertia.y;
    a[(1, 5)] = g.y / inertia.y;
    a[(2, 1)] = -1.0;
    a[(2, 3)] = r;
    a[(3, 0)] = 1.0;
    a[(3, 2)] = -r;
    a[(4, 4)] = -1.0 / tau;
    a[(5, 5)] = -1.0 / tau;
    let mut b = B6::zeros();
    b[(4, 0)] = dt / tau;
    b[(5, 1)] = dt / tau;
    (M6::identity() + a * dt, b)
}

/// The LQR gain of [`model2`] (`(u, f) = -K x`); `wf` weighs the opposite rotor's thrust.
fn gain2(p: &Plant, w: (f64, f64, f64), wf: f64) -> Option<K6> {
    let (a0, b) = model2(p);
    let weights = nalgebra::Vector2::new(w.2, wf);
    let r_inv = nalgebra::Matrix2::from_diagonal(&weights.map(|v| 1.0 / v));
    let q = M6::from_diagonal(&V6::new(w.0, w.0, w.1, w.1, 0.0, 0.0));
    let p = riccati(a0, b * r_inv * b.transpose(), q)?;
    let pb = p * b;
    let m = nalgebra::Matrix2::from_diagonal(&weights) + b.transpose() * pb;
    Some(m.try_inverse()? * pb.transpose() * a0).filter(|k| k.iter().all(|x| x.is_finite()))
}

/// The rotor opposite the lost one as the response's second input.
#[derive(Debug, Clone)]
struct Opposite {
    rotor: usize,
    /// Torque per newton of its thrust (N m / N, body frame).
    torque: Vector3<f64>,
    /// Its LQR weight (1/N²).
    weight: f64,
    /// The last two-input gain.
    gain: K6,
    /// The thrust it delivers by now (N).
    delivered: f64,
}

/// The torque per newton of rotor `k`'s thrust (m, body frame): `hub × ẑ`.
fn torque_per_newton(a: &AirframeModel, k: usize) -> Vector3<f64> {
    let hub = a.rotor_pos_body[k];
    Vector3::new(hub.y, -hub.x, 0.0)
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
    /// The rotor opposite the lost one, where it is a second input
    /// ([`SpinConfig::max_opposite_thrust_n`]).
    opposite: Option<Opposite>,
}

impl SpinController {
    /// The controller for the loss of rotor `lost` (0-based) on airframe `a`.
    pub fn new(cfg: &SpinConfig, a: &AirframeModel, lost: usize) -> Self {
        let neighbours = ((lost + 1) % 4, (lost + 3) % 4);
        Self {
            neighbours,
            e: torque_per_newton(a, neighbours.0),
            weights: weights(cfg),
            gain: V5::zeros(),
            delivered: 0.0,
            opposite: cfg.max_opposite_thrust_n.map(|f| {
                let rotor = (lost + 2) % 4;
                Opposite {
                    rotor,
                    torque: torque_per_newton(a, rotor),
                    weight: f.powi(-2),
                    gain: K6::zeros(),
                    delivered: 0.0,
                }
            }),
        }
    }

    /// Rotor thrusts (N) for a collective `thrust` (N) at body rate `omega` (rad/s) with the
    /// world's vertical at `up_body` in the body frame, the rotors having been asked for
    /// `last` (N) one step `dt` (s) ago (the gain is kept over a step of no length). The lost
    /// rotor gets the minimum, and the one opposite it too unless it is a second input; the
    /// thrust difference comes first, then that rotor's thrust, and the two others' collective
    /// takes what room is left.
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
        let mut u = -k.dot(&x);
        let mut f_o = 0.0;
        if let Some(two) = self.with_opposite(a, thrust, &x, (r, c), dt) {
            (u, f_o) = two;
        }
        let room = u.abs().min(a.thrust_max - a.thrust_min);
        let f = (thrust - f_o)
            .clamp(2.0 * a.thrust_min, 2.0 * a.thrust_max)
            .min(2.0 * a.thrust_max - room)
            .max(2.0 * a.thrust_min + room);
        let (n1, n2) = self.neighbours;
        let mut out = [a.thrust_min; 4];
        out[n1] = ((f + u) / 2.0).clamp(a.thrust_min, a.thrust_max);
        out[n2] = ((f - u) / 2.0).clamp(a.thrust_min, a.thrust_max);
        let lag = (dt / a.motor_tau).min(1.0);
        if let Some(o) = self.opposite.as_mut() {
            out[o.rotor] = f_o.max(a.thrust_min);
            o.delivered += (out[o.rotor] - o.delivered) * lag;
        }
        self.delivered += (out[n1] - out[n2] - self.delivered) * lag;
        out
    }
}

impl SpinController {
    /// The thrust difference and the opposite rotor's thrust (N) of the two-input gain, at yaw
    /// rate `r` and coupling `c`, from the single-input state `x` and the opposite rotor's
    /// delivered thrust; `None` where there is no opposite rotor or that gain asks it for no
    /// thrust (it cannot push the other way, and the single-input gain knows it has none).
    fn with_opposite(
        &mut self,
        a: &AirframeModel,
        thrust: f64,
        x: &V5,
        (r, c): (f64, f64),
        dt: f64,
    ) -> Option<(f64, f64)> {
        let o = self.opposite.as_mut()?;
        let plant = Plant {
            r,
            c,
            e: &self.e,
            g: &o.torque,
            inertia: &a.inertia_diag,
            tau: a.motor_tau,
            dt,
        };
        if let Some(k) = (dt > 0.0)
            .then(|| gain2(&plant, self.weights, o.weight))
            .flatten()
        {
            o.gain = k;
        }
        let cmd = -o.gain * V6::new(x[0], x[1], x[2], x[3], x[4], o.delivered);
        let f_o = cmd[1].min(a.thrust_max).min(thrust);
        (f_o > a.thrust_min).then_some((cmd[0], f_o))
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
        max_opposite_thrust_n: None,
    };

    #[test]
    fn the_gain_stabilises_the_linear_model_over_the_gyro_range() {
        let a = test_airframe();
        let e = torque_per_newton(&a, 1);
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
    fn fly(tilt_deg: f64, r0: f64, seconds: f64, ctl: Option<SpinController>) -> f64 {
        let q = UnitQuaternion::from_euler_angles(tilt_deg.to_radians(), 0.0, 0.0);
        fly_from(q, Vector3::new(0.0, 0.0, r0), seconds, 0.2, ctl)
    }

    /// [`fly`] from attitude `q` at body rate `w`: the largest tilt over the last `last` s.
    fn fly_from(
        mut q: UnitQuaternion<f64>,
        mut w: Vector3<f64>,
        seconds: f64,
        last: f64,
        mut ctl: Option<SpinController>,
    ) -> f64 {
        let mut a = test_airframe();
        a.rotor_momentum_per_sqrt_thrust = 7.4e-4;
        let weight = a.mass * 9.81;
        let (sub, dt) = (20, 0.002);
        let h_dt = dt / sub as f64;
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
            if step as f64 * dt >= seconds - last {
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

    #[test]
    fn the_two_input_gain_stabilises_the_linear_model_over_the_gyro_range() {
        let a = test_airframe();
        let (e, g) = (torque_per_newton(&a, 1), torque_per_newton(&a, 2));
        let i = a.inertia_diag;
        let dt = 0.002;
        for r in [-34.0, -20.0, -5.0, 0.0, 5.0, 20.0, 34.0] {
            for h in [0.0, 5e-4] {
                let c = ((i.z - i.x) * r + h) / i.x;
                let plant = Plant {
                    r,
                    c,
                    e: &e,
                    g: &g,
                    inertia: &i,
                    tau: a.motor_tau,
                    dt,
                };
                let k = gain2(&plant, weights(&CFG), 0.05f64.powi(-2)).expect("a gain");
                let (ad, bd) = model2(&plant);
                let radius = (ad - bd * k)
                    .complex_eigenvalues()
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                assert!(radius < 1.0, "r {r}, h {h}: spectral radius {radius}");
            }
        }
    }

    /// Lost rotor 0: the two rotors beside it (1 and 3) give torque about the 0-2 diagonal
    /// only, and rotor 2 alone about the 1-3 diagonal, one way (`(1, 1) / sqrt 2` in the
    /// body frame). A tumble about the 1-3 diagonal with no yaw rate yet, as an impact leaves
    /// one, the side rotors reach only through their momentum's coupling; where rotor 2 pushes
    /// against it, it stops it sooner. Against a tumble the other way it has nothing to give.
    #[test]
    fn the_opposite_rotor_stops_a_tumble_that_only_it_reaches() {
        let a = test_airframe();
        let axis = Vector3::new(1.0, 1.0, 0.0).normalize();
        let with = SpinConfig {
            max_opposite_thrust_n: Some(0.05),
            ..CFG
        };
        let peak = |rate: f64, cfg: &SpinConfig| {
            let ctl = SpinController::new(cfg, &a, 0);
            fly_from(UnitQuaternion::identity(), axis * rate, 0.4, 0.4, Some(ctl))
        };
        for rate in [-5.0, -10.0, -15.0] {
            // Against it: the peak tilt a fifth lower at least.
            let (two, three) = (peak(rate, &CFG), peak(rate, &with));
            assert!(three < 0.8 * two, "{rate} rad/s: {three} deg against {two}");
            // The other way: as on two rotors.
            let (two, three) = (peak(-rate, &CFG), peak(-rate, &with));
            assert!(
                (three - two).abs() < 0.5,
                "{} rad/s: {three} deg against {two}",
                -rate
            );
        }
    }
}
