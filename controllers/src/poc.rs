//! Point of collision, eq. (4)-(6), and the map of known obstacles it feeds.

use nalgebra::{UnitQuaternion, Vector2, Vector3};

/// Eq. (4)-(5): the offset from the vehicle to the point of collision, in the world's
/// horizontal plane.
///
/// λ is the angle between the commanded velocity `v_cmd` and the measured acceleration `a`
/// (horizontal components). λ < 90°: the vehicle keeps moving and tilts towards the obstacle,
/// so the POC lies along +a; λ >= 90°: it bounced back, so the POC lies along -a. Either way it
/// lies `epsilon` (center to propeller tip or guard edge) away, on the side the vehicle was
/// flying towards. Returns `None` without a horizontal acceleration.
pub fn poc_offset(v_cmd: &Vector2<f64>, a: &Vector2<f64>, epsilon: f64) -> Option<Vector2<f64>> {
    let an = a.norm();
    if an < 1e-9 {
        return None;
    }
    let dir = a / an;
    let lambda = if v_cmd.norm() < 1e-9 {
        std::f64::consts::PI // hovering: the push comes from the obstacle, which is along -a
    } else {
        v_cmd.angle(a)
    };
    let sign = if lambda < std::f64::consts::FRAC_PI_2 {
        1.0
    } else {
        -1.0
    };
    Some(dir * (sign * epsilon))
}

/// Eq. (6): the point of collision `o = (x + x_e, y + y_e, z)` for a vehicle at `pos_world`
/// with attitude `q_world_body`, commanded velocity `v_cmd_world` and body specific force
/// `accel_body` at the detection.
pub fn estimate_poc(
    pos_world: &Vector3<f64>,
    q_world_body: &UnitQuaternion<f64>,
    v_cmd_world: &Vector3<f64>,
    accel_body: &Vector3<f64>,
    epsilon: f64,
) -> Option<Vector3<f64>> {
    let a_world = q_world_body * accel_body;
    let e = poc_offset(&v_cmd_world.xy(), &a_world.xy(), epsilon)?;
    Some(Vector3::new(
        pos_world.x + e.x,
        pos_world.y + e.y,
        pos_world.z,
    ))
}

/// The points of collision recorded so far: the map of known obstacles.
#[derive(Debug, Clone, Default)]
pub struct PocMap {
    points: Vec<Vector3<f64>>,
}

impl PocMap {
    /// Record a point; one closer than `merge_m` to a known point refines it instead.
    pub fn add(&mut self, p: Vector3<f64>, merge_m: f64) -> usize {
        if let Some(i) = self.points.iter().position(|q| (q - p).norm() < merge_m) {
            self.points[i] = (self.points[i] + p) / 2.0;
            i
        } else {
            self.points.push(p);
            self.points.len() - 1
        }
    }

    /// The known points.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq5_case_lambda_below_90_points_along_a() {
        // Flying +x, still accelerating forward-left: POC along +a.
        let e = poc_offset(&Vector2::new(1.0, 0.0), &Vector2::new(3.0, 4.0), 0.1).unwrap();
        assert!((e - Vector2::new(0.06, 0.08)).norm() < 1e-12);
    }

    #[test]
    fn eq5_case_lambda_at_or_above_90_points_against_a() {
        // Flying +x, pushed back (-x): POC ahead, along -a.
        let e = poc_offset(&Vector2::new(1.0, 0.0), &Vector2::new(-5.0, 0.0), 0.1).unwrap();
        assert!((e - Vector2::new(0.1, 0.0)).norm() < 1e-12);
        // Exactly 90 degrees counts as a bounce.
        let e = poc_offset(&Vector2::new(1.0, 0.0), &Vector2::new(0.0, 2.0), 0.1).unwrap();
        assert!((e - Vector2::new(0.0, -0.1)).norm() < 1e-12);
        // No horizontal acceleration: no estimate.
        assert!(poc_offset(&Vector2::new(1.0, 0.0), &Vector2::zeros(), 0.1).is_none());
    }

    #[test]
    fn eq6_keeps_the_height_and_rotates_the_body_acceleration() {
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        // Body -x is world -y for a vehicle yawed by 90 degrees; flying +y into a wall.
        let o = estimate_poc(
            &Vector3::new(1.0, 2.0, 1.5),
            &yaw,
            &Vector3::new(0.0, 0.5, 0.0),
            &Vector3::new(-30.0, 0.0, 9.81),
            0.12,
        )
        .unwrap();
        assert!((o - Vector3::new(1.0, 2.12, 1.5)).norm() < 1e-9, "{o:?}");
    }

    #[test]
    fn nearby_points_merge() {
        let mut m = PocMap::default();
        assert_eq!(m.add(Vector3::new(1.0, 0.0, 1.0), 0.1), 0);
        assert_eq!(m.add(Vector3::new(1.04, 0.0, 1.0), 0.1), 0);
        assert_eq!(m.add(Vector3::new(2.0, 0.0, 1.0), 0.1), 1);
        assert!((m.points()[0].x - 1.02).abs() < 1e-12);
    }
}
