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
                let (dx, dy) = (p.x - center[0], p.y - center[1]);
                let (c, s) = (yaw.cos(), yaw.sin());
                let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
                lx.abs() < size[0] / 2.0
                    && ly.abs() < size[1] / 2.0
                    && (p.z - center[2]).abs() < size[2] / 2.0
            }
        }
    }

    /// Whether the straight path from `a` (excluded: the previous step's end, tested then) to
    /// `b` passes through the obstacle, tested at points at most `step` apart.
    pub fn crossed_by(&self, a: &Vector3<f64>, b: &Vector3<f64>, step: f64) -> bool {
        !self.out_of_reach(a, (b - a).norm()) && self.sampled_crossing(a, b, step)
    }

    /// [`ObstacleSpec::crossed_by`] without its reach guard: every point tested.
    fn sampled_crossing(&self, a: &Vector3<f64>, b: &Vector3<f64>, step: f64) -> bool {
        let n = ((b - a).norm() / step).ceil().clamp(1.0, 1e4) as usize;
        (1..=n).any(|k| self.contains(&(a + (b - a) * (k as f64 / n as f64))))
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

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn the_reach_guard_never_changes_whether_a_segment_crosses_an_obstacle() {
        let obstacle = |kind| ObstacleSpec {
            name: "o".into(),
            kind,
            material: Material {
                restitution: 0.5,
                friction: 0.3,
            },
        };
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
        let (mut crossed, mut guarded) = ([0; 3], [0; 3]);
        for _ in 0..200_000 {
            let a = Vector3::new(
                rng.random_range(-0.6..0.9),
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.1..2.2),
            );
            // Steps from a few millimetres to a fast tumble's 10 cm.
            let d = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * rng.random_range(0.0..0.1);
            let b = a + d;
            for (i, o) in obstacles.iter().enumerate() {
                let got = o.crossed_by(&a, &b, 0.002);
                assert_eq!(
                    got,
                    o.sampled_crossing(&a, &b, 0.002),
                    "{:?} {a} {b}",
                    o.kind
                );
                crossed[i] += usize::from(got);
                guarded[i] += usize::from(o.out_of_reach(&a, d.norm()));
            }
        }
        // Both answers occur for every obstacle, and the guard decides many segments.
        for i in 0..3 {
            assert!(crossed[i] > 100, "{crossed:?}");
            assert!(guarded[i] > 10_000, "{guarded:?}");
        }
    }
}
