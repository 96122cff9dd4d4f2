//! The static part of a recording: ground, obstacles, mission points, the vehicle's colliders,
//! and the styles of the time series.

use fcr_sim::vehicle::Geometry;
use fcr_sim::{ObstacleKind, World};
use nalgebra::{UnitQuaternion, Vector3};
use rerun::RecordingStream;

use super::recorder::{ORANGE, RED, ROTORS, ROTORS_LIGHT, STEEL, XYZ, XYZ_LIGHT, f3, quat};
use crate::config::Scenario;

/// Log everything that does not change during a run.
pub(super) fn log_static_scene(
    rec: &RecordingStream,
    sc: &Scenario,
    world: &World,
    velocity_vehicle: bool,
) -> rerun::RecordingStreamResult<()> {
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    log_ground(rec, sc)?;
    log_obstacles(rec, sc)?;
    log_mission(rec, sc)?;
    for part in world.parts() {
        log_part(rec, sc, part)?;
    }
    rec.log_static(
        "world/vehicle/thrust",
        &rerun::Arrows3D::update_fields().with_colors(ROTORS),
    )?;
    rec.log_static(
        "world/setpoint",
        &rerun::Points3D::update_fields()
            .with_radii([0.01])
            .with_colors([[40u8, 160, 220]]),
    )?;
    for (path, names, colors) in series_styles(velocity_vehicle) {
        rec.log_static(
            path,
            &rerun::SeriesLines::new()
                .with_names(names)
                .with_colors(colors),
        )?;
    }
    Ok(())
}

/// Ground: a thin slab under the region the mission and the obstacles cover.
fn log_ground(rec: &RecordingStream, sc: &Scenario) -> rerun::RecordingStreamResult<()> {
    let mut lo = sc.start.position;
    let mut hi = sc.start.position;
    for p in sc.mission.waypoints.iter().chain([&sc.mission.goal]) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    for o in &sc.obstacles {
        let c = match &o.kind {
            ObstacleKind::Pole { base, .. } => Vector3::new(base[0], base[1], 0.0),
            ObstacleKind::Wall { center, .. } => Vector3::from(*center),
            ObstacleKind::Ground => continue,
        };
        lo = lo.inf(&c);
        hi = hi.sup(&c);
    }
    let center = (lo + hi) / 2.0;
    let half = (hi - lo) / 2.0 + Vector3::new(0.5, 0.5, 0.0);
    rec.log_static(
        "world/ground",
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [(center.x as f32, center.y as f32, -0.005)],
            [(half.x as f32, half.y as f32, 0.005)],
        )
        .with_colors([[70u8, 80, 70, 160]])
        .with_fill_mode(rerun::FillMode::Solid),
    )
}

/// The goal and the waypoints, labelled.
fn log_mission(rec: &RecordingStream, sc: &Scenario) -> rerun::RecordingStreamResult<()> {
    rec.log_static(
        "world/mission/goal",
        &rerun::Points3D::new([f3(&sc.mission.goal)])
            .with_radii([0.03])
            .with_colors([[40u8, 200, 40]])
            .with_labels(["goal"]),
    )?;
    if !sc.mission.waypoints.is_empty() {
        rec.log_static(
            "world/mission/waypoints",
            &rerun::Points3D::new(sc.mission.waypoints.iter().map(f3))
                .with_radii([0.02])
                .with_colors([[40u8, 160, 220]])
                .with_labels((1..=sc.mission.waypoints.len()).map(|i| format!("waypoint {i}"))),
        )?;
    }
    Ok(())
}

/// One of the vehicle's parts as its colliders, in the body frame, under
/// `world/vehicle/<part>`: its boxes, disks and capsules, the body labelled with the vehicle's
/// name.
fn log_part(
    rec: &RecordingStream,
    sc: &Scenario,
    part: &fcr_sim::vehicle::Part,
) -> rerun::RecordingStreamResult<()> {
    let path = format!("world/vehicle/{}", part.kind.name());
    let body = part.kind == fcr_sim::vehicle::PartKind::Body;
    let color = if body { [40u8, 40, 40] } else { ORANGE };
    let mut boxes = (vec![], vec![]);
    let mut disks = (vec![], vec![], vec![]);
    let mut caps = (vec![], vec![], vec![]);
    for prim in &part.primitives {
        let t = prim.pose_body.translation;
        match prim.geometry {
            Geometry::Cuboid { half_extents } => {
                boxes.0.push([t.x, t.y, t.z]);
                boxes.1.push(half_extents.map(|x| x as f32));
            }
            Geometry::Disk { radius, thickness } => {
                disks.0.push([t.x, t.y, t.z]);
                disks.1.push(thickness as f32);
                disks.2.push(radius as f32);
            }
            Geometry::Capsule { a, b, radius } => {
                caps.0.push(a.map(|x| x as f32));
                caps.1.push(b.map(|x| x as f32));
                caps.2.push(radius as f32);
            }
        }
    }
    if !boxes.0.is_empty() {
        let mut b = rerun::Boxes3D::from_centers_and_half_sizes(boxes.0, boxes.1)
            .with_colors([color])
            .with_fill_mode(rerun::FillMode::Solid);
        if body {
            b = b.with_labels([sc.vehicle.params.name.clone()]);
        }
        rec.log_static(path.as_str(), &b)?;
    }
    if !disks.0.is_empty() {
        rec.log_static(
            path.as_str(),
            &rerun::Cylinders3D::from_lengths_and_radii(disks.1, disks.2)
                .with_centers(disks.0)
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        )?;
    }
    if !caps.0.is_empty() {
        rec.log_static(
            path.as_str(),
            &rerun::Capsules3D::from_endpoints_and_radii(caps.0, caps.1, caps.2)
                .with_colors([color]),
        )?;
    }
    Ok(())
}

/// A time series' style: (entity path, line names, line colors).
type SeriesStyle = (&'static str, Vec<String>, Vec<[u8; 3]>);

/// The time series' styles, in the order they are logged. A velocity-command vehicle plots
/// its velocity and commands, a low-level one its attitude and targets.
fn series_styles(velocity_vehicle: bool) -> Vec<SeriesStyle> {
    let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let rotors = |what: &str| {
        (0..4)
            .map(|i| format!("rotor{i} {what}"))
            .collect::<Vec<_>>()
    };
    let (actual, target) = if velocity_vehicle {
        (
            ("plots/velocity/actual", names(&["vx", "vy", "vz"])),
            (
                "plots/velocity/command",
                names(&["vx command", "vy command", "vz command"]),
            ),
        )
    } else {
        (
            ("plots/attitude/actual", names(&["roll", "pitch", "yaw"])),
            (
                "plots/attitude/target",
                names(&["roll target", "pitch target", "yaw target"]),
            ),
        )
    };
    vec![
        (
            "plots/position/actual",
            names(&["x", "y", "z"]),
            XYZ.to_vec(),
        ),
        (
            "plots/position/setpoint",
            names(&["x setpoint", "y setpoint", "z setpoint"]),
            XYZ_LIGHT.to_vec(),
        ),
        (actual.0, actual.1, XYZ.to_vec()),
        (target.0, target.1, XYZ_LIGHT.to_vec()),
        (
            "plots/rotors/command",
            rotors("command"),
            ROTORS_LIGHT.to_vec(),
        ),
        (
            "plots/rotors/delivered",
            rotors("delivered"),
            ROTORS.to_vec(),
        ),
        ("plots/imu/accel", names(&["ax", "ay", "az"]), XYZ.to_vec()),
        ("plots/imu/gyro", names(&["gx", "gy", "gz"]), XYZ.to_vec()),
        (
            "plots/imu/thrust_command",
            names(&["thrust command / mass"]),
            vec![[200, 200, 200]],
        ),
        (
            "plots/detector/statistic",
            names(&["|a_xy|", "|z residual|"]),
            vec![XYZ[0], XYZ[2]],
        ),
        (
            "plots/detector/threshold",
            names(&["xy threshold", "z threshold"]),
            vec![XYZ_LIGHT[0], XYZ_LIGHT[2]],
        ),
        (
            "plots/contact/recovery_phase",
            names(&[
                "recovery phase (0 nominal, 1 stabilize, 2 retreat, 3 replan, 4 land, 5 landed)",
            ]),
            vec![[40, 160, 220]],
        ),
        ("plots/contact/force", names(&["|F| contact"]), vec![RED]),
    ]
}

/// The scenario's obstacles under `world/obstacles/<name>`, solid, of their true size.
pub(crate) fn log_obstacles(
    rec: &RecordingStream,
    sc: &Scenario,
) -> rerun::RecordingStreamResult<()> {
    for o in &sc.obstacles {
        let path = format!("world/obstacles/{}", o.name);
        match &o.kind {
            ObstacleKind::Pole {
                base,
                radius,
                height,
            } => rec.log_static(
                path,
                &rerun::Cylinders3D::from_lengths_and_radii([*height as f32], [*radius as f32])
                    .with_centers([(base[0] as f32, base[1] as f32, (*height / 2.0) as f32)])
                    .with_colors([STEEL])
                    .with_fill_mode(rerun::FillMode::Solid)
                    .with_labels([o.name.clone()]),
            )?,
            ObstacleKind::Wall { center, size, yaw } => rec.log_static(
                path,
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [(center[0] as f32, center[1] as f32, center[2] as f32)],
                    [(
                        (size[0] / 2.0) as f32,
                        (size[1] / 2.0) as f32,
                        (size[2] / 2.0) as f32,
                    )],
                )
                .with_quaternions([quat(&UnitQuaternion::from_euler_angles(0.0, 0.0, *yaw))])
                .with_colors([STEEL])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_labels([o.name.clone()]),
            )?,
            ObstacleKind::Ground => {}
        }
    }
    Ok(())
}
