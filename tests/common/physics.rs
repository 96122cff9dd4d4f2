//! The physics tests' vehicle and steel world.

use std::path::Path;

use fcr::config::load_vehicle;
use fcr_sim::params::{Material, VehicleParams};
use fcr_sim::{ObstacleKind, ObstacleSpec, World};
use nalgebra::{UnitQuaternion, Vector3};

pub fn crazyflie() -> VehicleParams {
    let mut p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    // Kinematics checks: no air drag.
    p.drag.linear_n_per_mps = [0.0; 3];
    p.drag.quadratic_n_per_mps2 = [0.0; 3];
    p
}

pub const STEEL: Material = Material {
    restitution: 1.0,
    friction: 0.5,
};

/// A level vehicle among `obstacles` at `pos` moving at `vel`, over a steel ground.
pub fn level_world(
    p: &VehicleParams,
    obstacles: &[ObstacleSpec],
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    dt: f64,
) -> World {
    World::new(
        p,
        STEEL,
        obstacles,
        pos,
        UnitQuaternion::identity(),
        vel,
        dt,
    )
}

/// A steel pole 2 m high with its axis at `base`.
pub fn steel_pole(base: [f64; 2], radius: f64) -> ObstacleSpec {
    ObstacleSpec {
        name: "pole".into(),
        kind: ObstacleKind::Pole {
            base,
            radius,
            height: 2.0,
        },
        material: STEEL,
    }
}
