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
    p.drag.rotor_kg_per_rad = [0.0; 3];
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

/// A world with no obstacles, the vehicle level and still at `height_m`, stepped at `dt`.
pub fn at_rest(p: &VehicleParams, height_m: f64, dt: f64) -> World {
    level_world(
        p,
        &[],
        Vector3::new(0.0, 0.0, height_m),
        Vector3::zeros(),
        dt,
    )
}

/// The Crazyflie with damage on (a quarter of a broken rotor's thrust left) and without the
/// blade-spin model, so that a rotor's applied thrust is its delivered thrust times its health.
pub fn crazyflie_with_damage() -> VehicleParams {
    let mut p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    p.rotors.prop_inertia_kgm2 = 0.0;
    p.damage.enabled = true;
    p.damage.broken_thrust_fraction = 0.25;
    p
}
