//! The contact model's responses beyond the normal force: friction at a touching point
//! (against a spinning blade, or regularized Coulomb friction) and the joint rigid stop's
//! normal impulses (see the parent module).

use nalgebra::Vector3;

use super::{Blade, BodyState, ContactModel, ContactWrench, Touch};
use crate::vehicle::{Part, PartKind};

/// Sliding speed below which friction is regularized (m/s).
const FRICTION_V_EPS: f64 = 1e-3;
/// Projected Gauss-Seidel sweeps for the joint rigid stop.
const RIGID_ITERATIONS: usize = 30;

impl ContactModel {
    /// Friction of touching point `c` under the normal force `f_n` (share `w` of its layer):
    /// against a spinning propeller's blade (its moment about the axis into the spin, see the
    /// module doc; the part of the moment the propeller takes is added to `out.torque`), or
    /// regularized Coulomb friction bounded to not reverse the sliding within the step.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn friction(
        &mut self,
        c: &Touch,
        f_n: f64,
        w: f64,
        body: &BodyState,
        parts: &[Part],
        dt: f64,
        out: &mut ContactWrench,
    ) -> Vector3<f64> {
        if c.mu <= 0.0 || f_n <= 0.0 {
            return Vector3::zeros();
        }
        let blade = match parts[c.ip].kind {
            PartKind::Rotor(i) => self
                .blades
                .get(i)
                .copied()
                .flatten()
                .filter(Blade::spinning)
                .map(|b| (i, b)),
            _ => None,
        };
        if let Some((i, b)) = blade {
            let axis = body.rotation * Vector3::z();
            let hub = body.com + body.rotation * b.hub_body;
            let arm = c.point - hub;
            let v_blade = axis.cross(&arm) * (b.spin * b.omega());
            let v_rel = c.v_point + v_blade;
            let v_rel_t = v_rel - v_rel.dot(&c.n) * c.n;
            let s = v_rel_t.norm();
            if s > 0.0 {
                let f_t = -(c.mu * f_n) * v_rel_t / s;
                // Moment about the rotor axis, along the spin. A slowing moment goes into the
                // spin until the propeller stops; the rest reaches the airframe.
                let m_spin = arm.cross(&f_t).dot(&axis) * b.spin;
                let dl = (-m_spin * dt).clamp(0.0, b.spinning_inertia() * b.omega());
                if let Some(Some(bb)) = self.blades.get_mut(i) {
                    bb.deficit += dl / bb.spinning_inertia();
                }
                if m_spin < 0.0 {
                    out.torque += axis * (b.spin * dl / dt);
                }
                return f_t;
            }
        }
        let v_t = c.v_point - c.v_n * c.n;
        let s = v_t.norm();
        if s <= 0.0 {
            return Vector3::zeros();
        }
        let dir = v_t / s;
        let m_eff_t = body.effective_mass(&c.r, &dir);
        let mag = (c.mu * f_n * s / (s * s + FRICTION_V_EPS * FRICTION_V_EPS).sqrt())
            .min(w * m_eff_t * s / dt);
        -mag * dir
    }

    /// Normal impulses (N s, >= 0) at the rigid-stop points `idx` of `points` (`shares`: each
    /// point's share of its layer) at time `t` that leave each moving off the obstacle at the
    /// speed [`ContactModel::stop_exit_speed`] gives: `K λ = v_n + u_s + Δv_c`, with `K` the
    /// points' coupled inverse effective mass and `Δv_c` the normal velocity change the step's
    /// other contact forces (`wrench`) already give; projected Gauss-Seidel.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn rigid_impulses(
        &self,
        t: f64,
        points: &[Touch],
        shares: &[f64],
        idx: &[usize],
        wrench: &ContactWrench,
        body: &BodyState,
        dt: f64,
    ) -> Vec<f64> {
        let n = idx.len();
        let dv_lin = wrench.force / body.mass * dt;
        // What else accelerates the body: gravity and the rotors' thrust.
        let a_other = Vector3::new(0.0, 0.0, -crate::GRAVITY)
            + body.rotation * Vector3::new(0.0, 0.0, body.thrust_n / body.mass);
        let dw = body.inv_inertia_world * wrench.torque * dt;
        // Velocity change of point i's normal speed per unit impulse along -n_j at j.
        let k = |i: usize, j: usize| -> f64 {
            let (a, b) = (&points[idx[i]], &points[idx[j]]);
            let dv = b.n / body.mass + (body.inv_inertia_world * b.r.cross(&b.n)).cross(&a.r);
            a.n.dot(&dv)
        };
        let kk: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| k(i, j)).collect()).collect();
        let layer = |i: usize| points[idx[i]].w * shares[idx[i]];
        let rhs: Vec<f64> = (0..n)
            .map(|i| {
                let c = &points[idx[i]];
                let dv_c = c.n.dot(&(dv_lin + dw.cross(&c.r)));
                // The point's effective mass under a push spread over the stopping points by
                // their layers' shares: m / 4 for each corner of a level box, 1 / K_ii alone.
                let spread: f64 = (0..n).map(|j| kk[i][j] * layer(j)).sum();
                let m_eff = if spread > 0.0 { layer(i) / spread } else { 0.0 };
                // In the contact's first compression (approaching since its first touch, no
                // stop yet) the whole touch's contact impulse gives the point (1 + e) v_in of
                // normal speed: it has taken v_in - v_n and what gravity and the rotors added
                // since the first touch (a_in t, their pull as it is now), and the stop and the
                // layer's extension give the rest, e v_in - a_in t. (Gravity and the rotors do
                // not count in e; v_in is the pair's first touching point's.) Later stops (a
                // layer pressed to its bottom again) leave at e times the speed they catch.
                // Never faster than e times the speed the stop catches: no stop adds energy.
                // A pair touching for the first time in this step has no live contact yet.
                let live = self.active[c.ip][c.io];
                let u_s = if live.is_none_or(|a| a.compressing) {
                    let since = live.map_or(0.0, |a| t - self.records[a.record].t_start);
                    let a_in = c.n.dot(&a_other);
                    let exit = c.e * c.v_in - a_in * since;
                    self.stop_exit_speed(c, layer(i), m_eff, exit, a_in)
                        .min(c.e * c.v_n)
                } else {
                    c.e * c.v_n
                };
                c.v_n + u_s + dv_c
            })
            .collect();
        let mut lambda = vec![0.0f64; n];
        for _ in 0..RIGID_ITERATIONS {
            for i in 0..n {
                if kk[i][i] <= 0.0 {
                    continue;
                }
                let others: f64 = (0..n)
                    .filter(|&j| j != i)
                    .map(|j| kk[i][j] * lambda[j])
                    .sum();
                lambda[i] = ((rhs[i] - others) / kk[i][i]).max(0.0);
            }
        }
        lambda
    }

    /// The normal speed (m/s, >= 0) a contact's first rigid stop leaves point `c` moving off
    /// the obstacle at, so that the speed plus what the contact's normal impulse over the
    /// layer's extension that follows gives the point (that impulse over `m_eff`) make `exit`
    /// (m/s): the layer,
    /// bottomed out, still holds its elastic energy and gives some of it back as it extends
    /// (through its damping, `k δ^n (1 - α u)` at leaving speed `u`, none beyond `u = 1 / α`),
    /// while `a_in` (m/s², gravity and the rotors' thrust along the normal into the obstacle)
    /// pulls the other way. With `w` the point's share of its layer and `m_eff` its effective
    /// mass, the extension is stepped in time from the layer's depth until it leaves; the
    /// stop's speed is the one whose extension gives `exit` (bisection: a faster start takes
    /// less of the layer's push), 0 where the layer alone gives more. Where that speed would
    /// leave the layer at less than half `exit` (gravity's pull over the climb out of a layer
    /// that barely holds the weight, as the Crazyflie's 5 mm body layer at 60 N/m does, takes
    /// most of the bounce: a level drop touching at 0.9 m/s), the stop aims at `e` times the
    /// speed it catches, as a later stop does, and the touch returns more than `e`. (Aiming there
    /// always left out the layer's energy: a level drop touching at 1.09 m/s left at 1.09 e,
    /// at 1.56 m/s at 1.04 e; now within 0.1 % from 1.09 to 3 m/s.)
    pub(super) fn stop_exit_speed(
        &self,
        c: &Touch,
        w: f64,
        m_eff: f64,
        exit: f64,
        a_in: f64,
    ) -> f64 {
        let target = exit.max(0.0);
        if !(m_eff > 0.0 && w > 0.0 && c.max_delta > 0.0 && target > 0.0) {
            return target;
        }
        let alpha = 8.0 * (1.0 - c.e) / (5.0 * c.e * c.v_in);
        let (k, n) = (w * self.params.stiffness, self.params.exponent);
        // A quarter of the layer's period about its bottom, in EXTENSION_STEPS steps.
        let k_bottom = k * n * c.max_delta.powf(n - 1.0);
        let h = std::f64::consts::FRAC_PI_2 * (m_eff / k_bottom).sqrt() / EXTENSION_STEPS as f64;
        // The normal speed the contact gives over the extension from `u_s`, per unit mass,
        // plus `u_s`, and the speed the point leaves the layer at: `None` where it falls back
        // onto the stop.
        let given = |u_s: f64| {
            let (mut depth, mut u, mut dv) = (c.max_delta, u_s, 0.0);
            for _ in 0..20 * EXTENSION_STEPS {
                let push = k * depth.powf(n) * (1.0 - alpha * u).max(0.0) / m_eff;
                u += (push - a_in) * h;
                depth -= u * h;
                dv += push * h;
                if depth <= 0.0 {
                    return Some((u_s + dv, u));
                }
                if depth > c.max_delta {
                    return None;
                }
            }
            None
        };
        let enough = |u_s: f64| given(u_s).is_some_and(|(v, _)| v >= target);
        if enough(0.0) {
            return 0.0;
        }
        let (mut lo, mut hi) = (0.0, target);
        for _ in 0..EXIT_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if enough(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        match given(hi) {
            Some((_, leaving)) if leaving >= 0.5 * target => hi,
            // Too slow a touch to climb out of a layer that barely holds the weight and still
            // leave it: as a later stop.
            _ => c.e * c.v_n,
        }
    }
}

/// Steps per quarter of the layer's period in [`ContactModel::stop_exit_speed`]'s extension.
const EXTENSION_STEPS: usize = 200;
/// Bisections of the stop's speed: 2^-30 of the target.
const EXIT_BISECTIONS: usize = 30;
