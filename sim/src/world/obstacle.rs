//! The obstacles of a world: the ground, poles and walls, their shapes and whether a path
//! crosses one.

use nalgebra::Vector3;
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::prelude::*;

use crate::params::Material;
use crate::vehicle::{from_vec3, to_vec3};

/// Shape and placement of an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub enum ObstacleKind {
    /// The ground plane z = 0.
    Ground,
    /// A vertical cylinder standing on the ground.
    Pole {
        /// Base center x, y (m).
        base: [f64; 2],
        /// Radius (m).
        radius: f64,
        /// Height (m).
        height: f64,
    },
    /// A box, yawed about the vertical axis.
    Wall {
        /// Center (m).
        center: [f64; 3],
        /// Full size along its own x, y, z (m).
        size: [f64; 3],
        /// Yaw about z (rad).
        yaw: f64,
    },
}

/// An obstacle: name, shape, material.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSpec {
    /// Name used in outputs.
    pub name: String,
    /// Shape and placement.
    pub kind: ObstacleKind,
    /// Surface properties.
    pub material: Material,
}

impl ObstacleSpec {
    /// Whether the world point `p` lies inside the obstacle (the ground: below z = 0).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        match &self.kind {
            ObstacleKind::Ground => p.z < 0.0,
            ObstacleKind::Pole {
                base,
                radius,
                height,
            } => (0.0..=*height).contains(&p.z) && (p.x - base[0]).hypot(p.y - base[1]) < *radius,
            ObstacleKind::Wall { center, size, yaw } => {
                let (lx, ly) = in_wall_frame(*yaw, p.x - center[0], p.y - center[1]);
                lx.abs() < size[0] / 2.0
                    && ly.abs() < size[1] / 2.0
                    && (p.z - center[2]).abs() < size[2] / 2.0
            }
        }
    }

    /// Whether the straight path from `a` to `b` passes through the obstacle's interior (the
    /// points [`ObstacleSpec::contains`] holds), found exactly: a foil thinner than any
    /// sampling of the path is crossed as surely as a wall.
    pub fn crossed_by(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        !self.out_of_reach(a, (b - a).norm()) && self.inside_along(a, b).is_some()
    }

    /// The part of the path `a + t (b - a)`, `0 <= t <= 1`, inside the obstacle: the open
    /// interval of `t` (its ends on the surface), `None` where the path stays outside. A path
    /// only touching the surface, or running along it, stays outside.
    fn inside_along(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<(f64, f64)> {
        let d = b - a;
        if d == Vector3::zeros() {
            return self.contains(b).then_some((0.0, 1.0));
        }
        let mut span = (0.0_f64, 1.0_f64);
        let mut clip = |(lo, hi): (f64, f64)| {
            span = (span.0.max(lo), span.1.min(hi));
        };
        match &self.kind {
            ObstacleKind::Ground => clip(within(a.z, d.z, f64::NEG_INFINITY, 0.0)?),
            ObstacleKind::Pole {
                base,
                radius,
                height,
            } => {
                // Within the radius: |p_xy(t) - base|² < r², a quadratic in t.
                let (ex, ey) = (a.x - base[0], a.y - base[1]);
                let qa = d.x * d.x + d.y * d.y;
                let qb = 2.0 * (ex * d.x + ey * d.y);
                let qc = ex * ex + ey * ey - radius * radius;
                if qa == 0.0 {
                    if qc >= 0.0 {
                        return None;
                    }
                } else {
                    let disc = qb * qb - 4.0 * qa * qc;
                    if disc <= 0.0 {
                        return None;
                    }
                    let root = disc.sqrt();
                    clip(((-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)));
                }
                clip(within(a.z, d.z, 0.0, *height)?);
            }
            ObstacleKind::Wall { center, size, yaw } => {
                // The slabs of the box, in its own frame.
                let (lx, ly) = in_wall_frame(*yaw, a.x - center[0], a.y - center[1]);
                let (dx, dy) = in_wall_frame(*yaw, d.x, d.y);
                let h = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
                clip(within(lx, dx, -h[0], h[0])?);
                clip(within(ly, dy, -h[1], h[1])?);
                clip(within(a.z - center[2], d.z, -h[2], h[2])?);
            }
        }
        (span.0 < span.1).then_some(span)
    }

    /// Whether no point within `len` of `a` can lie inside the obstacle: `a` is farther than
    /// `len` from a shape that holds it (the pole's infinite cylinder, the wall's bounding
    /// sphere, the ground's plane), by a margin far above the rounding of the points
    /// [`ObstacleSpec::crossed_by`] tests. Without a square root where it can be left out: this
    /// runs at every step for every obstacle.
    fn out_of_reach(&self, a: &Vector3<f64>, len: f64) -> bool {
        const MARGIN_M: f64 = 1e-6;
        let sq = |x: f64| x * x;
        match &self.kind {
            ObstacleKind::Ground => a.z > len + MARGIN_M,
            ObstacleKind::Pole { base, radius, .. } => {
                sq(a.x - base[0]) + sq(a.y - base[1]) > sq(radius + len + MARGIN_M)
            }
            ObstacleKind::Wall { center, size, .. } => {
                let half_diagonal = 0.5 * Vector3::from(*size).norm();
                (a - Vector3::from(*center)).norm_squared() > sq(half_diagonal + len + MARGIN_M)
            }
        }
    }

    /// The collider shape and its pose in the world.
    pub fn shape_and_pose(&self) -> (SharedShape, Pose) {
        match &self.kind {
            ObstacleKind::Ground => (SharedShape::halfspace(Vec3::Z), Pose::IDENTITY),
            ObstacleKind::Pole {
                base,
                radius,
                height,
            } => (
                SharedShape::cylinder((*height / 2.0) as f32, *radius as f32),
                Pose::from_parts(
                    Vec3::new(base[0] as f32, base[1] as f32, (*height / 2.0) as f32),
                    Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
                ),
            ),
            ObstacleKind::Wall { center, size, yaw } => (
                SharedShape::cuboid(
                    (size[0] / 2.0) as f32,
                    (size[1] / 2.0) as f32,
                    (size[2] / 2.0) as f32,
                ),
                Pose::from_parts(
                    Vec3::new(center[0] as f32, center[1] as f32, center[2] as f32),
                    Quat::from_rotation_z(*yaw as f32),
                ),
            ),
        }
    }

    /// Signed distance from a point to the obstacle's surface (m), negative inside.
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        let (shape, pose) = self.shape_and_pose();
        let proj = shape.project_point(&pose, to_vec3(p), false);
        let d = (from_vec3(proj.point) - p).norm();
        if proj.is_inside { -d } else { d }
    }
}

/// A horizontal vector `(x, y)` (world axes) in the frame of a wall yawed by `yaw` (rad).
fn in_wall_frame(yaw: f64, x: f64, y: f64) -> (f64, f64) {
    let (c, s) = (yaw.cos(), yaw.sin());
    (c * x + s * y, -s * x + c * y)
}

/// The `t` where `x0 + t dx` lies strictly between `lo` and `hi`: an open interval, all of
/// them (`dx = 0` inside), or `None`.
fn within(x0: f64, dx: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    if dx == 0.0 {
        return (lo < x0 && x0 < hi).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (t0, t1) = ((lo - x0) / dx, (hi - x0) / dx);
    Some((t0.min(t1), t0.max(t1)))
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn obstacle(kind: ObstacleKind) -> ObstacleSpec {
        ObstacleSpec {
            name: "o".into(),
            kind,
            material: Material {
                restitution: 0.5,
                friction: 0.3,
            },
        }
    }

    type Segment = (Vector3<f64>, Vector3<f64>);

    /// A ground, a pole and a yawed wall, and random segments among them: from a few
    /// millimetres to a fast tumble's 10 cm.
    fn obstacles_and_segments(n: usize) -> ([ObstacleSpec; 3], Vec<Segment>) {
        let obstacles = [
            obstacle(ObstacleKind::Ground),
            obstacle(ObstacleKind::Pole {
                base: [0.3, -0.2],
                radius: 0.03,
                height: 2.0,
            }),
            obstacle(ObstacleKind::Wall {
                center: [0.1, 0.2, 1.0],
                size: [0.05, 1.0, 2.0],
                yaw: 0.4,
            }),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let segments = (0..n)
            .map(|_| {
                let a = Vector3::new(
                    rng.random_range(-0.6..0.9),
                    rng.random_range(-0.8..0.8),
                    rng.random_range(-0.1..2.2),
                );
                let d = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * rng.random_range(0.0..0.1);
                (a, a + d)
            })
            .collect();
        (obstacles, segments)
    }

    #[test]
    fn the_reach_guard_never_changes_whether_a_segment_crosses_an_obstacle() {
        let (obstacles, segments) = obstacles_and_segments(200_000);
        let (mut crossed, mut guarded) = ([0; 3], [0; 3]);
        for (a, b) in &segments {
            for (i, o) in obstacles.iter().enumerate() {
                let got = o.crossed_by(a, b);
                assert_eq!(got, o.inside_along(a, b).is_some(), "{:?} {a} {b}", o.kind);
                crossed[i] += usize::from(got);
                guarded[i] += usize::from(o.out_of_reach(a, (b - a).norm()));
            }
        }
        // Both answers occur for every obstacle, and the guard decides many segments.
        for i in 0..3 {
            assert!(crossed[i] > 100, "{crossed:?}");
            assert!(guarded[i] > 10_000, "{guarded:?}");
        }
    }

    #[test]
    fn the_inside_of_a_segment_is_exactly_where_its_points_are_inside() {
        // Against the point test: the interval's middle is inside, points just beyond its ends
        // are outside, and no point of a segment found outside is inside (sampled at 0.1 mm).
        let (obstacles, segments) = obstacles_and_segments(100_000);
        let mut found = [0; 3];
        for (a, b) in &segments {
            let at = |t: f64| a + (b - a) * t;
            let len = (b - a).norm();
            for (i, o) in obstacles.iter().enumerate() {
                match o.inside_along(a, b) {
                    Some((lo, hi)) => {
                        found[i] += 1;
                        assert!(o.contains(&at(0.5 * (lo + hi))), "{:?} {a} {b}", o.kind);
                        let eps = 1e-7 / len.max(1e-9);
                        if lo > eps {
                            assert!(!o.contains(&at(lo - eps)), "{:?} {a} {b} {lo}", o.kind);
                        }
                        if hi < 1.0 - eps {
                            assert!(!o.contains(&at(hi + eps)), "{:?} {a} {b} {hi}", o.kind);
                        }
                    }
                    // (Far from the obstacle no point can be inside: the reach guard's test.)
                    None if o.out_of_reach(a, len) => {}
                    None => {
                        let n = (len / 1e-4).ceil().max(1.0) as usize;
                        assert!(
                            (0..=n).all(|k| !o.contains(&at(k as f64 / n as f64))),
                            "{:?} {a} {b}",
                            o.kind
                        );
                    }
                }
            }
        }
        for f in found {
            assert!(f > 50, "{found:?}");
        }
    }

    #[test]
    fn a_foil_thinner_than_a_step_is_crossed_at_every_phase_of_the_step() {
        // A 1 mm wall at x = 3 and 70 mm steps (70 m/s at 1 kHz) starting anywhere within the
        // 70 mm before it: every step that spans the foil crosses it, and one that ends short
        // of it, or starts past it, does not.
        let foil = obstacle(ObstacleKind::Wall {
            center: [3.0, 0.0, 1.0],
            size: [0.001, 2.0, 2.0],
            yaw: 0.0,
        });
        for k in 0..=1400 {
            let x0 = 2.9 + k as f64 * 1e-4;
            let (a, b) = (
                Vector3::new(x0, 0.01, 1.0),
                Vector3::new(x0 + 0.07, 0.0, 1.0),
            );
            let spans = x0 < 2.9995 && x0 + 0.07 > 3.0005;
            let clear = x0 + 0.07 < 2.9995 || x0 > 3.0005;
            if spans {
                assert!(foil.crossed_by(&a, &b), "from {x0}");
            } else if clear {
                assert!(!foil.crossed_by(&a, &b), "from {x0}");
            }
        }
        // Over the top of a pole and beside it: no crossing; through it: one.
        let pole = obstacle(ObstacleKind::Pole {
            base: [0.0, 0.0],
            radius: 0.02,
            height: 1.0,
        });
        let p = |x, y, z| Vector3::new(x, y, z);
        assert!(!pole.crossed_by(&p(-0.1, 0.0, 1.01), &p(0.1, 0.0, 1.01)));
        assert!(!pole.crossed_by(&p(-0.1, 0.021, 0.5), &p(0.1, 0.021, 0.5)));
        assert!(pole.crossed_by(&p(-0.1, 0.019, 0.5), &p(0.1, 0.019, 0.5)));
        // Down through its top face, and a step that stays inside.
        assert!(pole.crossed_by(&p(0.0, 0.0, 1.05), &p(0.0, 0.0, 0.95)));
        assert!(pole.crossed_by(&p(0.0, 0.0, 0.5), &p(0.001, 0.0, 0.5)));
    }
}
