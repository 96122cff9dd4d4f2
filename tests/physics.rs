//! Physics against analytic cases: hover balance, free fall, rotor drag, contact normal on a yawed wall,
//! the time and point of a head-on pole contact, and a propeller on a pole (its push through
//! the hub, a broken one's strike, the impulse it takes to stop its spin). Contact-layer checks
//! are in `contact_physics.rs`.

use std::path::Path;

use fcr::closed_loop::{Observer, TickView};
use fcr::config::load_vehicle;
use fcr_sim::params::VehicleParams;
use fcr_sim::{GRAVITY, ObstacleKind, ObstacleSpec, World};
use nalgebra::{UnitQuaternion, Vector3};

mod common;

use common::physics::{STEEL, crazyflie, level_world, steel_pole};

#[test]
fn free_fall_follows_half_g_t_squared() {
    let p = crazyflie();
    let z0 = 10.0;
    let dt = 1e-3;
    let mut w = level_world(&p, &[], Vector3::new(0.0, 0.0, z0), Vector3::zeros(), dt);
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
    let mut w = level_world(p, &[obstacle], start, vel, dt);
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
fn rotor_drag_slows_a_hovering_crazyflie_at_forsters_rate() {
    // Förster 2015: F = -K (Σ ω_i) v_body. Level at hover thrust (weight balanced, no torque),
    // each rotor turns at sqrt(T / k_f), so the velocity decays as exp(-K_i Σω t / m) per axis.
    let p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    let hover = p.hover_thrust_per_rotor();
    let omega_sum = 4.0 * (hover / p.rotors.thrust_coefficient_n_per_radps2).sqrt();
    let k = Vector3::from(p.drag.rotor_kg_per_rad);
    // The vehicle file's figure at hover: 6.37e-3 N per m/s horizontally, 7.16e-3 vertically.
    assert!(
        (k.x * omega_sum / 6.37e-3 - 1.0).abs() < 2e-3,
        "{}",
        k.x * omega_sum
    );
    assert!(
        (k.z * omega_sum / 7.16e-3 - 1.0).abs() < 2e-3,
        "{}",
        k.z * omega_sum
    );
    let v0 = Vector3::new(1.5, -0.8, 0.0);
    let dt = 1e-3;
    let mut w = level_world(&p, &[], Vector3::new(0.0, 0.0, 5.0), v0, dt);
    for _ in 0..500 {
        w.step(&[hover; 4], &Vector3::zeros());
    }
    let t = w.state().t;
    let v = w.state().vel_world;
    for i in 0..2 {
        let expected = v0[i] * (-k[i] * omega_sum * t / p.body.mass_kg).exp();
        // The drop (about 11 % over 0.5 s) within 1 % of it.
        let (lost, lost_expected) = (v0[i] - v[i], v0[i] - expected);
        assert!(
            (lost / lost_expected - 1.0).abs() < 0.01,
            "axis {i}: {} m/s after {t} s, expected {expected}",
            v[i]
        );
    }
    assert!(
        v.z.abs() < 1e-3,
        "hover thrust holds the height: v_z {}",
        v.z
    );
    // Rotors delivering nothing drag nothing.
    assert_eq!(fcr_sim::vehicle::rotor_speed_sum(&p, &[0.0; 4]), 0.0);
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
    let pole = steel_pole([x_pole, 0.0], r_pole);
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

#[test]
fn a_spinning_propeller_on_a_pole_pushes_against_its_blades_through_the_hub() {
    // Heading 45 deg puts the front-right propeller (M1, clockwise) on +x: its hub at
    // (d, 0, h) with d = 0.046 m. A pole 2 mm into the disk's leading edge, the vehicle at rest.
    let p = crazyflie();
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let com = Vector3::new(0.0, 0.0, 1.0);
    let hub = com + q * Vector3::from(p.rotors.positions_m[0]);
    let (r_pole, depth) = (0.03, 0.002);
    let x_pole = hub.x + p.rotors.radius_m + r_pole - depth;
    let pole = steel_pole([x_pole, 0.0], r_pole);
    let dt = 1e-3;
    let mut w = World::new(&p, STEEL, &[pole], com, q, Vector3::zeros(), dt);
    let hover = p.hover_thrust_per_rotor();
    w.step(&[hover; 4], &Vector3::zeros());
    let c = w.contact_wrench();
    let rec = &w.contacts()[0];
    // At rest the normal force is the layer's k δ.
    let f_n = rec.peak_force;
    let k = p.contact.stiffness;
    assert!(
        (f_n / (k * depth) - 1.0).abs() < 0.05,
        "normal force {f_n} N vs k δ = {} N",
        k * depth
    );
    let n = Vector3::from(rec.normal);
    let f_t = c.force - n * c.force.dot(&n);
    // The blade (clockwise, moving -y at the leading edge at ~40 m/s) is pushed back: friction
    // mu F_n against the blade, whatever the airframe's own velocity (zero here).
    let mu = (p.contact.rotor.friction * STEEL.friction).sqrt();
    assert!(
        (f_t.norm() / (mu * f_n) - 1.0).abs() < 1e-3,
        "tangential {} N vs mu F_n = {} N",
        f_t.norm(),
        mu * f_n
    );
    assert!(f_t.y > 0.99 * f_t.norm(), "friction along +y, got {f_t:?}");
    // It reaches the airframe at the hub: the yaw torque is that of the normal force at the
    // contact point plus the friction at the hub, not the friction at the contact point.
    let point = Vector3::from(rec.point);
    let at_hub = (point - com).cross(&(n * f_n)).z + (hub - com).cross(&f_t).z;
    let at_point = (point - com).cross(&(n * f_n + f_t)).z;
    assert!(
        (c.torque.z - at_hub).abs() < 0.01 * at_hub.abs(),
        "yaw torque {} N m: at the hub {at_hub}, at the point {at_point}",
        c.torque.z
    );
    // The moment about the rotor axis went into slowing the propeller, less one step of the
    // motor's recovery, I Δω / τ.
    let b = w.blades()[0].expect("blade strikes modelled for the Crazyflie");
    let moment = (point - hub).cross(&f_t).z.abs();
    let inertia = p.rotors.prop_inertia_kgm2;
    let lost = moment * dt / inertia * (1.0 - dt / p.motor.tau_s);
    assert!(
        (b.deficit / lost - 1.0).abs() < 0.01,
        "propeller lost {} rad/s, the moment takes {lost} rad/s",
        b.deficit
    );
    // A slower propeller pushes less: the thrust applied follows the square of its speed,
    // from T = k_f ω² at hover; the other rotors are untouched.
    let omega = (hover / p.rotors.thrust_coefficient_n_per_radps2).sqrt();
    let applied = w.applied_thrusts();
    let expected = hover * ((omega - lost) / omega).powi(2);
    assert!(
        applied[0] < hover && (applied[0] / expected - 1.0).abs() < 1e-3,
        "struck rotor applies {} N, expected {expected} N",
        applied[0]
    );
    assert!(applied[1..].iter().all(|&t| t == hover), "{applied:?}");
}

#[test]
fn a_broken_propeller_strikes_with_what_is_left_of_it() {
    // The pole of the test above, 2 mm into M1's disk, the vehicle at rest, M1 broken first.
    let p = crazyflie();
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let com = Vector3::new(0.0, 0.0, 1.0);
    let hub = com + q * Vector3::from(p.rotors.positions_m[0]);
    let r_pole = 0.03;
    let x_pole = hub.x + p.rotors.radius_m + r_pole - 0.002;
    let dt = 1e-3;
    let hover = p.hover_thrust_per_rotor();
    let struck = |share: f64| {
        let pole = steel_pole([x_pole, 0.0], r_pole);
        let mut w = World::new(&p, STEEL, &[pole], com, q, Vector3::zeros(), dt);
        w.break_propeller(0, share);
        w.step(&[hover; 4], &Vector3::zeros());
        let rec = w.contacts()[0].clone();
        let n = Vector3::from(rec.normal);
        let c = w.contact_wrench();
        let f_t = c.force - n * c.force.dot(&n);
        let b = w.blades()[0].expect("blade strikes modelled for the Crazyflie");
        (f_t, b, rec)
    };
    // Blade gone: nothing spins there, so nothing meets the pole at blade speed. The airframe
    // is at rest, so there is no friction at all, and no spin to lose.
    let (f_t, b, _) = struck(0.0);
    assert!(f_t.norm() < 1e-9, "friction of a blade gone: {f_t:?}");
    assert_eq!(b.deficit, 0.0);
    assert_eq!(b.angular_momentum(), 0.0);
    // Half a blade left: it strikes at blade speed (mu F_n against it) and, with half the
    // inertia, loses twice the spin the whole propeller would for the same moment.
    let (f_t, b, rec) = struck(0.5);
    let mu = (p.contact.rotor.friction * STEEL.friction).sqrt();
    assert!(
        (f_t.norm() / (mu * rec.peak_force) - 1.0).abs() < 1e-3,
        "tangential {} N vs mu F_n = {} N",
        f_t.norm(),
        mu * rec.peak_force
    );
    let moment = (Vector3::from(rec.point) - hub).cross(&f_t).z.abs();
    let lost = moment * dt / (0.5 * p.rotors.prop_inertia_kgm2) * (1.0 - dt / p.motor.tau_s);
    assert!(
        (b.deficit / lost - 1.0).abs() < 0.01,
        "half a propeller lost {} rad/s, the moment takes {lost} rad/s",
        b.deficit
    );
    assert!(
        (b.angular_momentum() / (b.spin * 0.5 * p.rotors.prop_inertia_kgm2 * b.omega()) - 1.0)
            .abs()
            < 1e-12
    );
}

/// The fault detector's quiet path rests on this: an obstacle that takes spin from a propeller
/// does it through a force in the rotor plane at most the propeller's radius out, so the
/// airframe gets at least `I_p Δω / R` of impulse in that plane (the accelerometer's body-xy
/// velocity change). Checked at every step of impacts on M1's disk from a slow touch to a hard
/// blow, one of which stalls the propeller past the 70 % thrust loss the detector names.
#[test]
fn a_propeller_loses_spin_only_with_an_impulse_in_its_plane() {
    let p = crazyflie();
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let com = Vector3::new(0.0, 0.0, 1.0);
    let hub = com + q * Vector3::from(p.rotors.positions_m[0]);
    let r_pole = 0.03;
    let dt = 1e-4;
    let hover = p.hover_thrust_per_rotor();
    let radius = p.rotors.radius_m;
    let mut deepest_stall: f64 = 0.0;
    for speed in [0.2, 0.5, 1.0, 2.0] {
        // The pole 1 mm ahead of M1's disk, along +x.
        let pole = steel_pole([hub.x + radius + r_pole + 0.001, hub.y], r_pole);
        let mut w = World::new(
            &p,
            STEEL,
            &[pole],
            com,
            q,
            Vector3::new(speed, 0.0, 0.0),
            dt,
        );
        let mut impulse = Vector3::zeros();
        for _ in 0..1000 {
            w.step(&[hover; 4], &Vector3::zeros());
            let z = w.state().q_world_body * Vector3::z();
            let f = w.contact_wrench().force;
            impulse += (f - z * f.dot(&z)) * dt;
            let b = w.blades()[0].expect("blade strikes modelled for the Crazyflie");
            let spin_taken = p.rotors.prop_inertia_kgm2 * b.deficit;
            assert!(
                spin_taken <= radius * impulse.norm() * (1.0 + 1e-9) + 1e-15,
                "{speed} m/s, t = {}: {spin_taken:e} N m s of spin lost, {:e} N s in the rotor plane",
                w.state().t,
                impulse.norm()
            );
            deepest_stall = deepest_stall.max(b.deficit / b.omega_cmd);
        }
    }
    // Thrust ~ spin^2: 70 % of it lost is 1 - sqrt(0.3) = 45 % of the spin.
    assert!(
        deepest_stall >= 1.0 - 0.3f64.sqrt(),
        "no impact stalled the propeller past 70 % of its thrust ({deepest_stall})"
    );
}
