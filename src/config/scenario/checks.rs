//! The checks of a scenario's start, mission and obstacles: numbers finite and in range, names
//! unique, the start clear of every obstacle and above the ground.

use fcr_sim::ObstacleSpec;
use nalgebra::Vector3;

use super::{FieldError, ScenarioToml, finite_pos, finite3, start_velocity};
use crate::config::obstacle::obstacle;
use crate::config::vehicle_file::Vehicle;
use crate::error::InputError;

/// The start's and the mission's numbers.
pub(super) fn check_start_and_mission(
    err: &FieldError,
    t: &ScenarioToml,
) -> Result<(), InputError> {
    finite3(err, "start.position_m", &t.start.position_m)?;
    if let Some(v) = &t.start.velocity_mps {
        start_velocity(&err, v)?;
    }
    for (field, v) in [
        ("start.roll_deg", t.start.roll_deg),
        ("start.pitch_deg", t.start.pitch_deg),
    ] {
        if !(-180.0..=180.0).contains(&v) {
            return Err(err(
                field,
                format!("expected -180 <= angle <= 180 degrees, got {v}"),
            ));
        }
    }
    if t.mission.yaw_deg.is_some_and(|y| !y.is_finite()) {
        return Err(err("mission.yaw_deg", "expected a finite number".into()));
    }
    if !t.start.yaw_deg.is_finite() {
        return Err(err("start.yaw_deg", "expected a finite number".into()));
    }
    let m = &t.mission;
    finite3(err, "mission.goal_m", &m.goal_m)?;
    for (i, w) in m.waypoints_m.iter().enumerate() {
        finite3(err, &format!("mission.waypoints_m[{i}]"), w)?;
    }
    finite_pos(err, "mission.cruise_speed_mps", m.cruise_speed_mps)?;
    finite_pos(err, "mission.max_accel_mps2", m.max_accel_mps2)?;
    at_least_zero(
        err,
        "mission.initial_speed_mps",
        m.initial_speed_mps,
        "a speed",
    )?;
    finite_pos(err, "mission.max_lead_m", m.max_lead_m)?;
    finite_pos(err, "mission.goal_tolerance_m", m.goal_tolerance_m)?;
    at_least_zero(err, "mission.goal_hold_s", m.goal_hold_s, "a finite number")?;
    Ok(())
}

/// `v` finite and at least zero, or an error naming `field` and what it expected (`what`).
fn at_least_zero(err: &FieldError, field: &str, v: f64, what: &str) -> Result<(), InputError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("expected {what} >= 0, got {v}")))
    }
}

/// The obstacles, each name used once.
pub(super) fn named_obstacles(
    err: &FieldError,
    t: &ScenarioToml,
) -> Result<Vec<ObstacleSpec>, InputError> {
    let mut obstacles = Vec::with_capacity(t.obstacles.len());
    for (i, o) in t.obstacles.iter().enumerate() {
        obstacles.push(obstacle(&err, i, o)?);
    }
    for (i, a) in obstacles.iter().enumerate() {
        if let Some(j) = obstacles[..i].iter().position(|b| b.name == a.name) {
            // Point at a name that is written: an obstacle without one takes its default
            // (`pole1`, ...), which may clash with an earlier obstacle's own.
            let (k, also) = if t.obstacles[i].name.is_some() {
                (i, String::new())
            } else {
                (j, format!(", the default name of obstacles[{i}]"))
            };
            return Err(err(
                &format!("obstacles[{k}].name"),
                format!("the name `{}` is used twice{also}", a.name),
            ));
        }
    }
    Ok(obstacles)
}

/// Start, waypoints and goal must leave the vehicle `clearance` (m) from every obstacle.
pub(super) fn check_clearance(
    err: &FieldError,
    t: &ScenarioToml,
    obstacles: &[ObstacleSpec],
    clearance: f64,
) -> Result<(), InputError> {
    let m = &t.mission;
    let mut points = vec![("start.position_m".to_string(), t.start.position_m)];
    points.extend(
        m.waypoints_m
            .iter()
            .enumerate()
            .map(|(i, w)| (format!("mission.waypoints_m[{i}]"), *w)),
    );
    points.push(("mission.goal_m".to_string(), m.goal_m));
    for (field, p) in &points {
        let p = Vector3::from(*p);
        if p.z < 0.0 {
            return Err(err(field, format!("z = {} m is below the ground", p.z)));
        }
        for o in obstacles {
            let d = o.signed_distance(&p);
            if d < clearance {
                let where_ = if d < -5e-4 {
                    "inside".to_string()
                } else if d < 5e-4 {
                    "on the surface of".to_string()
                } else {
                    format!("{d:.3} m from")
                };
                return Err(err(
                    field,
                    format!(
                        "the point lies {where_} obstacle `{}`; the vehicle needs {clearance:.3} m of clearance",
                        o.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The vehicle starts above the ground, or resting on it, at its start attitude: not in it.
pub(super) fn check_above_ground(
    err: &FieldError,
    t: &ScenarioToml,
    vehicle: &Vehicle,
) -> Result<(), InputError> {
    let q = nalgebra::UnitQuaternion::from_euler_angles(
        t.start.roll_deg.to_radians(),
        t.start.pitch_deg.to_radians(),
        t.start.yaw_deg.to_radians(),
    );
    let depth = fcr_sim::vehicle::depth_below_center(&vehicle.params, &q);
    let z = t.start.position_m[2];
    // A millimetre of tolerance: a file may round the resting height.
    if z - depth < -1e-3 {
        return Err(err(
            "start.position_m",
            format!(
                "z = {z} m puts the vehicle {:.3} m into the ground (at its start attitude it reaches {depth:.3} m below its center of mass): expected z >= {depth:.3} m",
                depth - z
            ),
        ));
    }
    Ok(())
}
