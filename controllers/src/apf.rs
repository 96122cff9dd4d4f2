//! The artificial potential field of eq. (7)-(11) and the obstacles it is built on.
//!
//! The paper's field repels from each point of collision. A flat wall is hit at several points
//! along its face, and between two such points a plain point field has a local minimum that no
//! tangential term escapes (the two tangents cancel). So points of collision closer than
//! `join_m` are taken as one obstacle: the segment spanned by their cluster (its principal
//! axis), and the field repels from the nearest point of that segment (the usual extension of
//! eq. (9)-(10) to a convex obstacle: ρ is the distance to the obstacle). A lone point is a
//! segment of zero length, so for a single pole this is exactly the paper's field. A gap
//! narrower than `join_m` between two points of collision is never tried.
//!
//! Horizontal only: the obstacles are vertical.

use nalgebra::Vector2;

/// Eq. (7)-(11): the velocity command `τ(x) = -∇U = F_att + Σ F_rep` at `x`, with
/// `F_att = -ξ (x - x_goal)` and, for each point `o` within ρ0,
/// `F_rep = η (1/ρ - 1/ρ0) (1/ρ²) ∇ρ`, `∇ρ = (x - o) / ρ`.
pub fn apf_velocity(
    x: &Vector2<f64>,
    goal: &Vector2<f64>,
    pocs: &[Vector2<f64>],
    xi: f64,
    eta: f64,
    rho0: f64,
) -> Vector2<f64> {
    let obstacles: Vec<Obstacle> = pocs.iter().map(|&p| Obstacle::point(p)).collect();
    -xi * (x - goal) + repulsion(x, &obstacles, eta, rho0)
}

/// The potential whose negative gradient is [`apf_velocity`].
pub fn apf_potential(
    x: &Vector2<f64>,
    goal: &Vector2<f64>,
    obstacles: &[Obstacle],
    xi: f64,
    eta: f64,
    rho0: f64,
) -> f64 {
    let mut u = 0.5 * xi * (x - goal).norm_squared();
    for o in obstacles {
        let rho = o.distance(x);
        if rho <= rho0 {
            u += 0.5 * eta * (1.0 / rho - 1.0 / rho0).powi(2);
        }
    }
    u
}

/// Eq. (9)-(11): the sum of the repulsive terms of the obstacles within ρ0 of `x`, with ρ the
/// distance to each obstacle's nearest point.
pub fn repulsion(x: &Vector2<f64>, obstacles: &[Obstacle], eta: f64, rho0: f64) -> Vector2<f64> {
    let mut f = Vector2::zeros();
    for o in obstacles {
        let d = x - o.nearest(x);
        let rho = d.norm();
        if rho > 1e-9 && rho <= rho0 {
            f += eta * (1.0 / rho - 1.0 / rho0) / (rho * rho) * (d / rho);
        }
    }
    f
}

/// An obstacle known from points of collision: the segment `a`-`b` (`a == b` for one point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// One end.
    pub a: Vector2<f64>,
    /// The other end.
    pub b: Vector2<f64>,
}

impl Obstacle {
    /// A single point of collision.
    pub fn point(p: Vector2<f64>) -> Self {
        Self { a: p, b: p }
    }

    /// The point of the obstacle nearest to `x`.
    pub fn nearest(&self, x: &Vector2<f64>) -> Vector2<f64> {
        let ab = self.b - self.a;
        let l2 = ab.norm_squared();
        let s = if l2 > 0.0 {
            ((x - self.a).dot(&ab) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.a + ab * s
    }

    /// Distance from `x` to the obstacle.
    pub fn distance(&self, x: &Vector2<f64>) -> f64 {
        (x - self.nearest(x)).norm()
    }

    /// Distance between the obstacle and the segment `p`-`q` (zero when they cross).
    pub fn distance_to_segment(&self, p: &Vector2<f64>, q: &Vector2<f64>) -> f64 {
        if segments_cross(&self.a, &self.b, p, q) {
            return 0.0;
        }
        let path = Obstacle { a: *p, b: *q };
        self.distance(p)
            .min(self.distance(q))
            .min(path.distance(&self.a))
            .min(path.distance(&self.b))
    }
}

fn cross(u: &Vector2<f64>, v: &Vector2<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Proper crossing of the segments a-b and p-q.
fn segments_cross(a: &Vector2<f64>, b: &Vector2<f64>, p: &Vector2<f64>, q: &Vector2<f64>) -> bool {
    let d1 = cross(&(b - a), &(p - a));
    let d2 = cross(&(b - a), &(q - a));
    let d3 = cross(&(q - p), &(a - p));
    let d4 = cross(&(q - p), &(b - p));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// The obstacles of a set of points of collision: points closer than `join_m` (transitively)
/// form one cluster, and each cluster is the segment between its extreme points along its
/// principal axis.
pub fn obstacles(points: &[Vector2<f64>], join_m: f64) -> Vec<Obstacle> {
    let n = points.len();
    let mut cluster: Vec<usize> = (0..n).collect();
    // Single linkage by repeated relabelling (the maps hold a handful of points).
    let mut changed = true;
    while changed {
        changed = false;
        for i in 0..n {
            for j in 0..n {
                if cluster[j] < cluster[i] && (points[i] - points[j]).norm() < join_m {
                    cluster[i] = cluster[j];
                    changed = true;
                }
            }
        }
    }
    let mut out = Vec::new();
    for c in 0..n {
        let members: Vec<Vector2<f64>> = (0..n)
            .filter(|&i| cluster[i] == c)
            .map(|i| points[i])
            .collect();
        if members.is_empty() {
            continue;
        }
        let mean = members.iter().sum::<Vector2<f64>>() / members.len() as f64;
        // Principal axis of the 2x2 covariance.
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in &members {
            let d = p - mean;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let axis = Vector2::new(theta.cos(), theta.sin());
        let (lo, hi) = members
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let s = (p - mean).dot(&axis);
                (lo.min(s), hi.max(s))
            });
        out.push(Obstacle {
            a: mean + axis * lo,
            b: mean + axis * hi,
        });
    }
    out
}

/// The first obstacle (nearest to `x`) that the straight path `x`-`goal` passes closer than
/// `clearance` to.
pub fn blocking(
    x: &Vector2<f64>,
    goal: &Vector2<f64>,
    obstacles: &[Obstacle],
    clearance: f64,
) -> Option<Obstacle> {
    obstacles
        .iter()
        .filter(|o| o.distance_to_segment(x, goal) <= clearance)
        .min_by(|a, b| a.distance(x).total_cmp(&b.distance(x)))
        .copied()
}

/// The sense (+1 counter-clockwise, -1 clockwise) of the shorter way from `x` around
/// `obstacle` to `goal`, passing its ends; `None` when both ways are equally long (a goal
/// straight behind a single point).
pub fn shorter_sense(x: &Vector2<f64>, goal: &Vector2<f64>, obstacle: &Obstacle) -> Option<f64> {
    let near = obstacle.nearest(x);
    let n = (x - near).try_normalize(1e-9)?;
    let t = Vector2::new(-n.y, n.x);
    let via = |e: &Vector2<f64>| (e - x).norm() + (goal - e).norm();
    let (la, lb) = (via(&obstacle.a), via(&obstacle.b));
    let (sa, sb) = ((obstacle.a - near).dot(&t), (obstacle.b - near).dot(&t));
    // The sense that reaches each end first; an end at the nearest point goes by the goal.
    let sense_of = |s: f64| {
        if s.abs() > 1e-6 {
            s.signum()
        } else {
            (goal - x).dot(&t).signum()
        }
    };
    if (la - lb).abs() > 1e-6 {
        let s = if la < lb { sense_of(sa) } else { sense_of(sb) };
        return Some(s);
    }
    let g = (goal - x).dot(&t);
    (g.abs() > 1e-6 * (goal - x).norm().max(1e-9)).then(|| g.signum())
}

/// The unit tangent of sense `sense` around `obstacle` at `x`.
pub fn tangent(x: &Vector2<f64>, obstacle: &Obstacle, sense: f64) -> Option<Vector2<f64>> {
    let n = (x - obstacle.nearest(x)).try_normalize(1e-9)?;
    Some(Vector2::new(-n.y, n.x) * sense)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    fn fd_gradient(u: impl Fn(Vector2<f64>) -> f64, x: Vector2<f64>) -> Vector2<f64> {
        let h = 1e-6;
        v(
            (u(x + v(h, 0.0)) - u(x - v(h, 0.0))) / (2.0 * h),
            (u(x + v(0.0, h)) - u(x - v(0.0, h))) / (2.0 * h),
        )
    }

    #[test]
    fn apf_gradient_matches_finite_differences() {
        let goal = v(3.0, 0.5);
        let pocs = [v(1.0, 0.0), v(1.2, 0.3)];
        let obs: Vec<Obstacle> = pocs.iter().map(|&p| Obstacle::point(p)).collect();
        for x in [v(0.8, 0.1), v(1.1, -0.2), v(0.2, 0.9)] {
            let vel = apf_velocity(&x, &goal, &pocs, 1.0, 0.02, 0.4);
            let grad = fd_gradient(|p| apf_potential(&p, &goal, &obs, 1.0, 0.02, 0.4), x);
            assert!(
                (vel + grad).norm() < 1e-5 * (1.0 + vel.norm()),
                "at {x:?}: {vel:?} vs -{grad:?}"
            );
        }
    }

    #[test]
    fn segment_field_is_the_gradient_of_its_potential() {
        let goal = v(0.0, 1.0);
        let obs = [Obstacle {
            a: v(-0.4, 0.0),
            b: v(0.4, 0.0),
        }];
        // Beside the face, past an end, and diagonal.
        for x in [v(0.1, -0.2), v(0.6, 0.1), v(-0.55, -0.25)] {
            let vel = -(x - goal) + repulsion(&x, &obs, 0.05, 0.5);
            let grad = fd_gradient(|p| apf_potential(&p, &goal, &obs, 1.0, 0.05, 0.5), x);
            assert!((vel + grad).norm() < 1e-5 * (1.0 + vel.norm()), "at {x:?}");
        }
        // Facing the wall, the repulsion is along its normal.
        let f = repulsion(&v(0.2, -0.2), &obs, 0.05, 0.5);
        assert!(f.y < 0.0 && f.x.abs() < 1e-12, "{f:?}");
    }

    #[test]
    fn nearby_points_join_into_a_wall_and_far_ones_stay_apart() {
        let pts = [v(0.0, 0.0), v(0.42, 0.01), v(0.2, -0.01), v(3.0, 0.0)];
        let obs = obstacles(&pts, 0.6);
        assert_eq!(obs.len(), 2);
        let wall = obs.iter().find(|o| (o.a - o.b).norm() > 0.1).unwrap();
        let (lo, hi) = (wall.a.x.min(wall.b.x), wall.a.x.max(wall.b.x));
        assert!(
            (lo - 0.0).abs() < 0.01 && (hi - 0.42).abs() < 0.01,
            "{wall:?}"
        );
        let pole = obs.iter().find(|o| (o.a - o.b).norm() < 1e-9).unwrap();
        assert_eq!(pole.a, v(3.0, 0.0));
        // A point between the two wall points is inside the wall: no gap.
        assert!(wall.distance(&v(0.3, 0.0)) < 0.01);
    }

    #[test]
    fn path_clearance_and_crossing() {
        let wall = Obstacle {
            a: v(-0.5, 0.0),
            b: v(0.5, 0.0),
        };
        assert_eq!(wall.distance_to_segment(&v(0.0, -1.0), &v(0.0, 1.0)), 0.0);
        let d = wall.distance_to_segment(&v(0.8, -1.0), &v(0.8, 1.0));
        assert!((d - 0.3).abs() < 1e-12);
        assert!(blocking(&v(0.8, -1.0), &v(0.8, 1.0), &[wall], 0.2).is_none());
        assert_eq!(
            blocking(&v(0.8, -1.0), &v(0.8, 1.0), &[wall], 0.4),
            Some(wall)
        );
    }

    #[test]
    fn the_shorter_way_goes_round_the_nearer_end() {
        let wall = Obstacle {
            a: v(0.0, 0.0),
            b: v(0.4, 0.0),
        };
        // Below the wall, near its right end, goal straight above the middle: round the right
        // end, i.e. moving +x below the wall, which is counter-clockwise.
        let x = v(0.3, -0.3);
        let s = shorter_sense(&x, &v(0.2, 1.0), &wall).unwrap();
        let t = tangent(&x, &wall, s).unwrap();
        assert!(t.x > 0.99, "{t:?}");
        // Near the left end: the other way.
        let x = v(0.05, -0.3);
        let s = shorter_sense(&x, &v(0.2, 1.0), &wall).unwrap();
        assert!(tangent(&x, &wall, s).unwrap().x < -0.99);
        // A single point dead ahead of the goal: no preference.
        let p = Obstacle::point(v(0.0, 0.0));
        assert_eq!(shorter_sense(&v(0.0, -0.3), &v(0.0, 1.0), &p), None);
        // Goal off to the right of a point: the way on that side.
        let s = shorter_sense(&v(0.0, -0.3), &v(0.5, 1.0), &p).unwrap();
        assert!(tangent(&v(0.0, -0.3), &p, s).unwrap().x > 0.99);
    }
}
