//! Mixer: collective thrust and body torques -> four rotor thrusts, with saturation handling.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::config::AirframeModel;
use crate::messages::RotorCommand;

/// Thrust allocation for a quadrotor.
///
/// The allocation matrix maps rotor thrusts `T` to `[F, tau_x, tau_y, tau_z]`:
/// `F = sum T_i`, `tau = sum r_i x (0, 0, T_i) - spin_i * k_m * T_i * z`. When the unconstrained
/// solution leaves `[thrust_min, thrust_max]`, roll and pitch come first, then collective thrust,
/// then yaw: roll/pitch are scaled only if their spread alone exceeds the thrust range, the
/// collective is shifted to fit them, and yaw gets what room remains.
#[derive(Debug, Clone)]
pub struct Mixer {
    inv: Matrix4<f64>,
    /// With rotor i lost: the inverse of the thrust, roll and pitch rows over the other three.
    inv_without: [Option<Matrix3<f64>>; 4],
    t_min: f64,
    t_max: f64,
}

impl Mixer {
    /// The mixer of a nominal airframe. Panics if the rotor layout cannot produce every wrench
    /// (collinear rotors), which validation of the vehicle file rules out.
    pub fn new(a: &AirframeModel) -> Self {
        let m = allocation_matrix(a);
        let inv = m
            .try_inverse()
            .expect("rotor layout must span thrust, roll, pitch, yaw");
        let inv_without = std::array::from_fn(|lost| {
            let cols: Vec<usize> = (0..4).filter(|&i| i != lost).collect();
            Matrix3::from_fn(|r, c| m[(r, cols[c])]).try_inverse()
        });
        Self {
            inv,
            inv_without,
            t_min: a.thrust_min,
            t_max: a.thrust_max,
        }
    }

    /// Rotor thrusts (N) for a collective thrust (N) and body torque (N m).
    pub fn mix(&self, thrust: f64, torque: &Vector3<f64>) -> RotorCommand {
        // A non-finite demand (a diverging loop) asks for nothing on that axis.
        let clean = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (thrust, torque) = (clean(thrust), torque.map(clean));
        let part = |w: Vector4<f64>| self.inv * w;
        let t_rp = part(Vector4::new(0.0, torque.x, torque.y, 0.0));
        let t_yaw = part(Vector4::new(0.0, 0.0, 0.0, torque.z));
        let t_col = part(Vector4::new(thrust, 0.0, 0.0, 0.0));
        let range = self.t_max - self.t_min;
        // 1. Roll and pitch, scaled down only if their spread cannot fit at all.
        let spread = t_rp.max() - t_rp.min();
        let t_rp = if spread > range {
            // Finite but huge demands can overflow the spread: then no roll/pitch at all.
            if spread.is_finite() {
                t_rp * (range / spread)
            } else {
                Vector4::zeros()
            }
        } else {
            t_rp
        };
        // 2. Collective, shifted so roll and pitch fit.
        let base = t_col.mean();
        let lo = self.t_min - t_rp.min();
        let hi = self.t_max - t_rp.max();
        let c = base.clamp(lo, hi.max(lo));
        let t = t_rp.add_scalar(c);
        // 3. Yaw, scaled into the room that is left.
        let t_yaw = if t_yaw.iter().all(|y| y.is_finite()) {
            t_yaw
        } else {
            Vector4::zeros()
        };
        let mut k: f64 = 1.0;
        for i in 0..4 {
            let y = t_yaw[i];
            if y > 0.0 {
                k = k.min(((self.t_max - t[i]) / y).max(0.0));
            } else if y < 0.0 {
                k = k.min(((self.t_min - t[i]) / y).max(0.0));
            }
        }
        let t = t + t_yaw * k;
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = if t[i].is_nan() {
                self.t_min
            } else {
                t[i].clamp(self.t_min, self.t_max)
            };
        }
        RotorCommand(out)
    }
}

impl Mixer {
    /// Rotor thrusts with rotor `lost` gone: the other three give the collective thrust (N) and
    /// the roll and pitch torques (N m); yaw is given up (a quadrotor cannot hold it on three
    /// rotors). Each thrust is clamped to the motor range; the lost rotor is asked for nothing.
    /// At hover the rotor opposite the lost one is asked for nothing too: the two neighbours
    /// carry the vehicle, and their drag torques, unbalanced, spin it about its thrust axis.
    pub fn mix_without(&self, lost: usize, thrust: f64, torque: &Vector3<f64>) -> RotorCommand {
        let Some(inv) = self.inv_without.get(lost).copied().flatten() else {
            return self.mix(thrust, torque);
        };
        let clean = |x: f64| if x.is_finite() { x } else { 0.0 };
        let t = inv * Vector3::new(clean(thrust), clean(torque.x), clean(torque.y));
        let mut out = [self.t_min; 4];
        let mut k = 0;
        for (i, o) in out.iter_mut().enumerate() {
            if i != lost {
                *o = t[k].clamp(self.t_min, self.t_max);
                k += 1;
            }
        }
        RotorCommand(out)
    }
}

/// The allocation matrix `[F, tau_x, tau_y, tau_z] = M * T` of an airframe.
pub fn allocation_matrix(a: &AirframeModel) -> Matrix4<f64> {
    let mut m = Matrix4::zeros();
    for i in 0..4 {
        let r = a.rotor_pos_body[i];
        m[(0, i)] = 1.0;
        m[(1, i)] = r.y;
        m[(2, i)] = -r.x;
        m[(3, i)] = -a.rotor_spin[i] * a.yaw_moment_per_thrust;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn airframe() -> AirframeModel {
        crate::config::test_airframe()
    }

    #[test]
    fn unsaturated_mix_reproduces_the_wrench() {
        let a = airframe();
        let mixer = Mixer::new(&a);
        let tau = Vector3::new(1e-4, -2e-4, 3e-5);
        let t = mixer.mix(0.3, &tau);
        let w = allocation_matrix(&a) * Vector4::from(t.0);
        assert!((w[0] - 0.3).abs() < 1e-12);
        assert!((w[1] - tau.x).abs() < 1e-12 && (w[2] - tau.y).abs() < 1e-12);
        assert!((w[3] - tau.z).abs() < 1e-12);
    }

    #[test]
    fn saturation_keeps_roll_pitch_and_sacrifices_yaw() {
        let a = airframe();
        let mixer = Mixer::new(&a);
        // Near full thrust with a roll torque and a large yaw torque.
        let tau = Vector3::new(1e-3, 0.0, 5e-4);
        let t = mixer.mix(0.58, &tau);
        assert!(
            t.0.iter()
                .all(|&x| (a.thrust_min..=a.thrust_max).contains(&x))
        );
        let w = allocation_matrix(&a) * Vector4::from(t.0);
        assert!((w[1] - tau.x).abs() < 1e-9, "roll torque kept: {}", w[1]);
        assert!(w[3].abs() < tau.z, "yaw reduced");
        // The collective goes down just so far that the rotors the roll torque loads most sit at
        // their limit: 4 (t_max - the largest roll share), 0.537 N of the 0.58 asked for (0.568
        // would be the rotors' whole range).
        let shares =
            allocation_matrix(&a).try_inverse().unwrap() * Vector4::new(0.0, tau.x, 0.0, 0.0);
        let room = 4.0 * (a.thrust_max - shares.max());
        assert!((w[0] - room).abs() < 1e-9, "collective {} for {room}", w[0]);
    }

    #[test]
    fn non_finite_or_huge_demands_give_rotor_thrusts_in_range() {
        let mixer = Mixer::new(&airframe());
        for (f, tau) in [
            (f64::NAN, Vector3::new(0.0, 0.0, 0.0)),
            (0.3, Vector3::new(f64::NAN, 1e-4, f64::INFINITY)),
            (1e308, Vector3::new(1e308, -1e308, 1e308)),
            (-1e308, Vector3::new(f64::NEG_INFINITY, 0.0, 0.0)),
        ] {
            let t = mixer.mix(f, &tau);
            assert!(
                t.0.iter().all(|&x| (0.0..=0.15).contains(&x)),
                "{f} {tau:?}: {t:?}"
            );
        }
    }

    #[test]
    fn without_a_rotor_the_neighbours_carry_the_hover_and_the_opposite_idles() {
        let a = airframe();
        let m = Mixer::new(&a);
        let w = a.mass * 9.81;
        for lost in 0..4 {
            let t = m.mix_without(lost, w, &Vector3::zeros()).0;
            let opposite = (lost + 2) % 4;
            assert_eq!(t[lost], a.thrust_min);
            assert!(t[opposite].abs() < 1e-12, "{t:?}");
            for n in [(lost + 1) % 4, (lost + 3) % 4] {
                assert!((t[n] - w / 2.0).abs() < 1e-12, "{t:?}");
            }
            // A roll/pitch demand within range is met exactly by the three: one that tips the
            // airframe towards the lost rotor (the opposite one then pushes).
            let r = a.rotor_pos_body[lost];
            let tau = Vector3::new(-r.y, r.x, 0.0) * 2e-3;
            let t = m.mix_without(lost, 0.8 * w, &tau).0;
            let alloc = allocation_matrix(&a);
            let got = alloc * nalgebra::Vector4::from(t);
            let others = (0..4).filter(|&i| i != lost);
            assert!(
                others
                    .clone()
                    .all(|i| t[i] > a.thrust_min && t[i] < a.thrust_max),
                "{t:?} within range"
            );
            assert!((got[0] - 0.8 * w).abs() < 1e-12);
            assert!((got[1] - tau.x).abs() < 1e-12 && (got[2] - tau.y).abs() < 1e-12);
        }
    }
}
