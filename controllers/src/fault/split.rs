//! The split of the residual between a rotor gone and another stalled by the same touch
//! (see the parent module).

use nalgebra::Vector2;

use super::{FaultDetector, MAX_LOSS, MIN_PAIR_SIN};

impl FaultDetector {
    /// The split's part in a step's fits: where the candidate's own fit does not explain the
    /// residual with no motor's reaction, a split that fits does so for it; where there is no
    /// candidate and no rotor's does, the split that fits the yaw residual best, with at least
    /// the reaction path's share of a blade gone, starts one (the touch that broke a propeller
    /// stalled a neighbour, whose missing thrust bends the residual off the broken rotor's
    /// signature).
    pub(super) fn apply_split(
        &self,
        r: Vector2<f64>,
        r_yaw: f64,
        signatures: &[Vector2<f64>; 4],
        modelled: &[f64; 4],
        fits: &mut [Option<(f64, f64)>; 4],
        unloaded: &mut [bool; 4],
    ) {
        let explained = |i: usize| fits[i].is_some_and(|f| self.explains(f)) && unloaded[i];
        let split = |c: usize| self.split(c, r, r_yaw, signatures, modelled, fits);
        let found = match self.candidate.map(|c| c.0) {
            Some(c) if !explained(c) => split(c).map(|(a, _)| (c, a)),
            None if !(0..4).any(explained) => self.reaction.and_then(|(gone, _)| {
                (0..4)
                    .filter_map(|c| split(c).map(|(a, off)| (c, a, off)))
                    .min_by(|x, y| x.2.total_cmp(&y.2))
                    .filter(|&(_, a, _)| a >= gone)
                    .map(|(c, a, _)| (c, a))
            }),
            _ => None,
        };
        if let Some((c, a)) = found {
            fits[c] = Some((a, 1.0));
            unloaded[c] = true;
        }
    }

    /// Rotor `c`'s fit where a second propeller, stalled by the same touch and driven
    /// back by its motor, bends the residual: `(loss, off)` where `c` gone and one other rotor
    /// `j` short by `b` of its thrust (0 < b <= 1; of its spin, `1 - sqrt(1 - b)`: the two
    /// parts of its signature are short by those) give the residual exactly (two
    /// signatures at least 17.5° apart span the roll/pitch plane), `c`'s share is a loss
    /// between `min_loss` and `MAX_LOSS`, and the yaw residual is what they leave, within
    /// half the reaction path's smallest motor torque: `c`'s drag torque and `j`'s missing,
    /// and `j`'s motor driving its propeller back (`I_p Δω / τ`, the spin it misses at that
    /// thrust, `Δω / ω = 1 - sqrt(1 - b)`). A propeller of `c`'s stalled, not gone, would
    /// add its own motor's reaction, at least twice that tolerance. `off` is how far the yaw
    /// residual lies from what the best such split leaves (N m). `None` where `c`'s step says
    /// nothing or no split fits; without the reaction path (or the rotors' spin) there is
    /// none.
    fn split(
        &self,
        c: usize,
        r: Vector2<f64>,
        r_yaw: f64,
        signatures: &[Vector2<f64>; 4],
        modelled: &[f64; 4],
        fits: &[Option<(f64, f64)>; 4],
    ) -> Option<(f64, f64)> {
        let (_, half) = self.reaction?;
        fits[c]?;
        let sc = signatures[c];
        // Every split kept has a linear share of `c` of at least `min_loss - 0.5` (below),
        // and the residual's part across the other rotor's signature is that share of `c`'s
        // signature times the sine between them: a smaller residual fits no split (free
        // flight, most steps, ends here).
        let least = (self.cfg.min_loss - 0.5).max(0.0) * MIN_PAIR_SIN * sc.norm();
        if r.norm() < least * (1.0 - 1e-9) {
            return None;
        }
        (0..4)
            .filter(|&j| j != c && fits[j].is_some())
            .filter_map(|j| {
                let sj = signatures[j];
                let det = sc.x * sj.y - sc.y * sj.x;
                if det.abs() < MIN_PAIR_SIN * sc.norm() * sj.norm() {
                    return None;
                }
                let mut a = (r.x * sj.y - r.y * sj.x) / det;
                let mut b = (sc.x * r.y - sc.y * r.x) / det;
                // The linear split takes the other rotor short by `b` of its whole signature;
                // its spin is short by only `1 - sqrt(1 - b)` of the spin's part (thrust ~
                // spin²), which in a tumble is as large as the thrust's. Near the window the
                // split is refined on that model: `b` from the residual across `c`'s signature
                // (Newton's method from the linear share), then `c`'s share from what is left.
                if a >= self.cfg.min_loss - 0.5 && a <= MAX_LOSS + 0.5 && b > -0.5 && b <= 1.5 {
                    let n = self.history.len() as f64;
                    let q: Vector2<f64> =
                        self.history.iter().map(|h| h.5[j]).sum::<Vector2<f64>>() / n;
                    let p = sj - q;
                    let perp = Vector2::new(-sc.y, sc.x);
                    let (pa, pg, pr) = (perp.dot(&p), perp.dot(&q), perp.dot(&r));
                    let mut x = b.clamp(0.0, 1.0 - 1e-6);
                    for _ in 0..6 {
                        let root = (1.0 - x).sqrt();
                        let f = pa * x + pg * (1.0 - root) - pr;
                        let df = pa + pg / (2.0 * root);
                        if df.abs() < 1e-300 {
                            break;
                        }
                        x = (x - f / df).clamp(0.0, 1.0 - 1e-6);
                    }
                    let root = (1.0 - x).sqrt();
                    let f = pa * x + pg * (1.0 - root) - pr;
                    if f.abs() > 1e-3 * sj.norm() {
                        return None;
                    }
                    b = x;
                    let rest = r - (p * x + q * (1.0 - root));
                    a = rest.dot(&sc) / sc.norm_squared();
                }
                if !(a >= self.cfg.min_loss && a <= MAX_LOSS && b > 0.0 && b <= 1.0) {
                    return None;
                }
                let tj = modelled[j].max(0.0);
                let motor =
                    self.momentum_per_sqrt_thrust * tj.sqrt() * (1.0 - (1.0 - b).sqrt()) / self.tau;
                let left = self.spin[c] * self.yaw_moment * modelled[c] * a
                    + self.spin[j] * (self.yaw_moment * tj * b - motor);
                let off = (r_yaw - left).abs();
                (off <= half).then_some((a, off))
            })
            .min_by(|x, y| x.1.total_cmp(&y.1))
    }
}
