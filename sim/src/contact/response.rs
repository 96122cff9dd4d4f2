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
        let rt = c.r.cross(&dir);
        let m_eff_t = 1.0 / (1.0 / body.mass + rt.dot(&(body.inv_inertia_world * rt)));
        let mag = (c.mu * f_n * s / (s * s + FRICTION_V_EPS * FRICTION_V_EPS).sqrt())
            .min(w * m_eff_t * s / dt);
        -mag * dir
    }

    /// Normal impulses (N s, >= 0) at the rigid-stop points `idx` of `points` that leave each
    /// moving off the obstacle at `e` times its approach speed: `K λ = (1 + e) v_n + Δv_c`,
    /// with `K` the points' coupled inverse effective mass and `Δv_c` the normal velocity
    /// change the step's other contact forces (`wrench`) already give; projected Gauss-Seidel.
    pub(super) fn rigid_impulses(
        &self,
        points: &[Touch],
        idx: &[usize],
        wrench: &ContactWrench,
        body: &BodyState,
        dt: f64,
    ) -> Vec<f64> {
        let n = idx.len();
        let dv_lin = wrench.force / body.mass * dt;
        let dw = body.inv_inertia_world * wrench.torque * dt;
        // Velocity change of point i's normal speed per unit impulse along -n_j at j.
        let k = |i: usize, j: usize| -> f64 {
            let (a, b) = (&points[idx[i]], &points[idx[j]]);
            let dv = b.n / body.mass + (body.inv_inertia_world * b.r.cross(&b.n)).cross(&a.r);
            a.n.dot(&dv)
        };
        let kk: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| k(i, j)).collect()).collect();
        let rhs: Vec<f64> = (0..n)
            .map(|i| {
                let c = &points[idx[i]];
                let dv_c = c.n.dot(&(dv_lin + dw.cross(&c.r)));
                (1.0 + c.e) * c.v_n + dv_c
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
}
