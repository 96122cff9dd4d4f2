//! The Table I angles' running maxima without the Euler angles of every step: a step whose
//! attitude certainly holds no |roll|, |pitch| or |yaw change| above the maxima so far changes
//! none of them, and is told by a few products instead of an arcsine and two arctangents.

use nalgebra::{Rotation3, UnitQuaternion};

/// Angular margin of the test (rad): far above the rounding of the Euler angles (a few ulp of
/// π) and far below anything a table prints (six decimals of a degree).
const MARGIN: f64 = 1e-9;

/// The largest |roll|, |pitch| and |yaw change from `yaw0` (rad, each in [0, π]) met so far,
/// with the sines and cosines the test needs.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct AngleMaxima {
    max: [f64; 3],
    /// sin and cos of the roll maximum, sin of the pitch maximum less [`MARGIN`] (zero below
    /// it), cos of the yaw maximum.
    trig: [f64; 4],
}

impl AngleMaxima {
    /// The maxima so far.
    pub(super) fn get(&self) -> [f64; 3] {
        self.max
    }

    /// Take the attitude `q` into the maxima; `yaw0 = (cos, sin, angle)` of the yaw the changes
    /// are measured from.
    pub(super) fn update(&mut self, q: &UnitQuaternion<f64>, yaw0: (f64, f64, f64)) {
        let m = q.to_rotation_matrix();
        if self.holds(&m, yaw0) {
            return;
        }
        let (roll, pitch, yaw) = m.euler_angles();
        let dyaw = ((yaw - yaw0.2 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI)
            .abs();
        let before = self.max;
        for (a, b) in self.max.iter_mut().zip([roll.abs(), pitch.abs(), dyaw]) {
            *a = a.max(b);
        }
        if self.max != before {
            let [r, p, y] = self.max;
            self.trig = [r.sin(), r.cos(), (p - MARGIN).max(0.0).sin(), y.cos()];
        }
    }

    /// Whether the attitude `m` certainly has every angle at or below its maximum so far (by
    /// [`MARGIN`] at least: the exact angles then cannot round above them). `false` when in
    /// doubt: near the pitch's gimbal lock, for a state that is not finite, before any maximum.
    fn holds(&self, m: &Rotation3<f64>, (cy0, sy0, _): (f64, f64, f64)) -> bool {
        // Before any maximum (the trigonometry all zero) the roll's test cannot hold.
        let [sr, cr, sp, cy] = self.trig;
        let m = m.matrix();
        // |pitch| = asin |m20|, increasing in |m20|.
        let pitch = m[(2, 0)].abs() < sp;
        // roll = atan2(m21, m22): the angle of (m22, |m21|) is within the maximum c when the
        // point is on the near side of the ray at c (both coordinates at most 1 in size).
        let roll = cr * m[(2, 1)].abs() - sr * m[(2, 2)] < -MARGIN;
        // The yaw change's cosine: the heading (m00, m10) against (cos yaw0, sin yaw0).
        let h = m[(0, 0)].hypot(m[(1, 0)]);
        let yaw = m[(0, 0)] * cy0 + m[(1, 0)] * sy0 > (cy + MARGIN) * h;
        pitch && roll && yaw
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_maxima_are_those_of_every_steps_euler_angles() {
        // Random walks of attitude, some through the pitch's gimbal lock and some tumbling, against
        // the maxima of the Euler angles of every step, bit for bit.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut skipped = 0;
        for walk in 0..200 {
            let step = [0.002, 0.02, 0.3][walk % 3];
            let mut q = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.3..0.3),
                if walk % 7 == 0 {
                    std::f64::consts::FRAC_PI_2
                } else {
                    0.0
                },
                rng.random_range(-3.0..3.0),
            );
            let yaw = q.euler_angles().2;
            let yaw0 = (yaw.cos(), yaw.sin(), yaw);
            let mut ours = AngleMaxima::default();
            let mut exact = [0.0f64; 3];
            for _ in 0..500 {
                skipped += usize::from(ours.holds(&q.to_rotation_matrix(), yaw0));
                ours.update(&q, yaw0);
                let (r, p, y) = q.euler_angles();
                let d = ((y - yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI)
                    .abs();
                for (e, v) in exact.iter_mut().zip([r.abs(), p.abs(), d]) {
                    *e = e.max(v);
                }
                assert_eq!(
                    ours.get().map(f64::to_bits),
                    exact.map(f64::to_bits),
                    "walk {walk}"
                );
                let axis = nalgebra::Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                q = UnitQuaternion::from_scaled_axis(axis * step) * q;
            }
        }
        // The test must have skipped most steps to say anything about the skip.
        assert!(skipped > 50_000, "{skipped} of 100000 steps skipped");
    }
}
