//! Physics against analytic cases: hover balance, free fall, contact normal on a yawed wall,
//! and the time and point of a head-on pole contact.

use std::path::Path;

use fcr::closed_loop::{Observer, TickView};
use fcr::config::load_vehicle;
use fcr_sim::params::{Material, VehicleParams};
use fcr_sim::{GRAVITY, ObstacleKind, ObstacleSpec, World};
use nalgebra::{UnitQuaternion, Vector3};

fn crazyflie() -> VehicleParams {
    let mut p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    // Kinematics checks: no air drag.
    p.drag.linear_n_per_mps = [0.0; 3];
    p.drag.quadratic_n_per_mps2 = [0.0; 3];
    p
}

const STEEL: Material = Material {
    restitution: 1.0,
    friction: 0.5,
};

#[test]
fn free_fall_follows_half_g_t_squared() {
    let p = crazyflie();
    let z0 = 10.0;
    let dt = 1e-3;
    let mut w = World::new(
        &p,
        STEEL,
        &[],
        Vector3::new(0.0, 0.0, z0),
        UnitQuaternion::identity(),
        Vector3::zeros(),
        dt,
    );
    for _ in 0..1000 {
        w.step(&[0.0; 4], &Vector3::zeros());
    }
    let t = w.state().t;
    let fallen = z0 - w.state().pos_world.z;
    let expected = 0.5 * GRAVITY * t * t;
    let rel = (fallen - expected).abs() / expected;
    assert!(
        rel < 0.005,
        "fell {fallen} m in {t} s, expected {expected} m ({:.3} %)",
        rel * 100.0
    );
}

/// Records the delivered thrust of every tick.
struct ThrustLog(Vec<(f64, f64, Vector3<f64>)>);
impl Observer for ThrustLog {
    fn on_tick(&mut self, v: &TickView<'_>) {
        self.0
            .push((v.state.t, v.rotor_thrusts.iter().sum(), v.state.pos_world));
    }
}

#[test]
fn hover_thrust_equals_weight_and_position_holds() {
    let sc = fcr::load_scenario(Path::new("scenarios/cf_hover.toml")).unwrap();
    let mut log = ThrustLog(Vec::new());
    let out = fcr::run(&sc, sc.seed, &mut log);
    assert!(out.survived);
    assert!(
        (out.flight_time_s - 10.0).abs() < 1e-9,
        "hover must last 10 s"
    );
    let weight = sc.vehicle.params.body.mass_kg * GRAVITY;
    let late: Vec<f64> = log
        .0
        .iter()
        .filter(|(t, _, _)| *t > 5.0)
        .map(|x| x.1)
        .collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    let rel = (mean - weight).abs() / weight;
    assert!(
        rel < 0.01,
        "mean thrust {mean} N vs weight {weight} N ({:.2} %)",
        rel * 100.0
    );
    let start = sc.start.position;
    let worst = log
        .0
        .iter()
        .map(|(_, _, p)| (p - start).norm())
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "hover drifted {worst} m from the start");
}

fn hover_and_slide(
    p: &VehicleParams,
    obstacle: ObstacleSpec,
    start: Vector3<f64>,
    vel: Vector3<f64>,
    steps: usize,
) -> World {
    let dt = 1e-3;
    let mut w = World::new(
        p,
        STEEL,
        &[obstacle],
        start,
        UnitQuaternion::identity(),
        vel,
        dt,
    );
    let hover = [p.hover_thrust_per_rotor(); 4];
    for _ in 0..steps {
        w.step(&hover, &Vector3::zeros());
        if !w.contacts().is_empty() {
            break;
        }
    }
    w
}

#[test]
fn yawed_wall_contact_normal_is_the_wall_normal() {
    let p = crazyflie();
    for yaw_deg in [0.0f64, 30.0, -50.0, 75.0] {
        let yaw = yaw_deg.to_radians();
        // The wall's local +y face normal in the world.
        let n = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
        let wall = ObstacleSpec {
            name: "wall".into(),
            kind: ObstacleKind::Wall {
                center: [0.0, 0.0, 1.0],
                size: [2.0, 0.1, 2.0],
                yaw,
            },
            material: STEEL,
        };
        let start = Vector3::new(0.0, 0.0, 1.0) + n * 0.5;
        let w = hover_and_slide(&p, wall, start, -n * 1.0, 2000);
        let c = w
            .contacts()
            .first()
            .expect("the vehicle must touch the wall");
        let got = Vector3::from(c.normal);
        let angle = got.angle(&n).to_degrees();
        assert!(
            angle < 1.0,
            "yaw {yaw_deg}: normal {got:?} vs wall normal {n:?}: {angle} deg"
        );
    }
}

#[test]
fn head_on_pole_contact_time_and_point_match_kinematics() {
    let p = crazyflie();
    let (r_pole, x_pole, v) = (0.03, 1.0, 1.0);
    let pole = ObstacleSpec {
        name: "pole".into(),
        kind: ObstacleKind::Pole {
            base: [x_pole, 0.0],
            radius: r_pole,
            height: 2.0,
        },
        material: STEEL,
    };
    let w = hover_and_slide(
        &p,
        pole,
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(v, 0.0, 0.0),
        2000,
    );
    let c = w
        .contacts()
        .first()
        .expect("the vehicle must touch the pole");
    // The front rotor disks (hub at x = +a, y = ±a, radius r) reach the pole first: their
    // centers are r + R from the pole axis when x_pole - x_hub = sqrt((r + R)² - a²).
    let a = p.rotors.positions_m[0][0];
    let r = p.rotors.radius_m;
    let dx = ((r + r_pole).powi(2) - a * a).sqrt();
    let x_com = x_pole - dx - a;
    let t_expected = x_com / v;
    assert!(
        (c.t_start - t_expected).abs() <= 1e-3 + 1e-9,
        "touch at {} s, kinematics {t_expected} s",
        c.t_start
    );
    let hub = Vector3::new(x_com + a, a.copysign(c.point[1]), 0.0);
    let axis = Vector3::new(x_pole, 0.0, 0.0);
    let mut expected = axis + (hub - axis).normalize() * r_pole;
    expected.z = c.point[2];
    let got = Vector3::from(c.point);
    assert!(
        (got - expected).norm() < 0.005,
        "point {got:?}, kinematics {expected:?}"
    );
    assert!(
        (c.point[2] - (1.0 + p.rotors.positions_m[0][2])).abs() < 0.005,
        "contact height {}",
        c.point[2]
    );
}
