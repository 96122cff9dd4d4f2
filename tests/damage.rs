//! Propeller damage against analytic cases and in flights at a pole: which strikes break a
//! propeller, what the outcome and the sweep's columns count, and what a response could reach.
//! A motor failing without a collision is in `motor_failure.rs`.

use std::path::Path;

mod common;

use common::physics::{STEEL, crazyflie_with_damage};

use fcr::config::load_vehicle;
use fcr::{Flight, load_scenario};
use fcr_sim::params::VehicleParams;
use fcr_sim::world::BreakCause;
use fcr_sim::{ObstacleKind, ObstacleSpec, World};
use nalgebra::{UnitQuaternion, Vector3};

/// The vehicle at heading 45 deg (M1, front right, leads on +x) flying at `speed` along +x at a
/// pole 5 mm ahead of M1's disk; every step's applied thrusts and the breaks.
fn strike(p: &VehicleParams, speed: f64) -> (Vec<[f64; 4]>, World) {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let com = Vector3::new(0.0, 0.0, 1.0);
    let hub = com + q * Vector3::from(p.rotors.positions_m[0]);
    let r_pole = 0.03;
    let pole = ObstacleSpec {
        name: "pole".into(),
        kind: ObstacleKind::Pole {
            base: [hub.x + p.rotors.radius_m + r_pole + 0.005, 0.0],
            radius: r_pole,
            height: 2.0,
        },
        material: STEEL,
    };
    let mut w = World::new(
        p,
        STEEL,
        &[pole],
        com,
        q,
        Vector3::new(speed, 0.0, 0.0),
        1e-3,
    );
    let hover = p.hover_thrust_per_rotor();
    let applied = (0..60)
        .map(|_| {
            w.step(&[hover; 4], &Vector3::zeros());
            w.applied_thrusts()
        })
        .collect();
    (applied, w)
}

#[test]
fn a_strike_at_the_breaking_speed_leaves_the_rotor_its_fraction_from_then_on() {
    let p = crazyflie_with_damage();
    let hover = p.hover_thrust_per_rotor();
    let (applied, w) = strike(&p, 2.0);
    let breaks = w.rotor_breaks();
    assert_eq!(breaks.len(), 1, "{breaks:?}");
    let b = breaks[0];
    assert_eq!(b.rotor, 0, "M1 leads");
    let BreakCause::Strike { normal_speed, .. } = b.cause else {
        panic!("{:?}", b.cause)
    };
    assert!(
        normal_speed >= p.damage.break_normal_speed_mps && normal_speed <= 2.0 + 1e-9,
        "normal speed {normal_speed}"
    );
    // The break's step: its start time is b.t, step k ends at (k + 1) dt.
    let k_break = (b.t / 1e-3).round() as usize;
    for (k, a) in applied.iter().enumerate() {
        let want0 = if k >= k_break { 0.25 * hover } else { hover };
        assert_eq!(a[0], want0, "step {k}: M1 {}", a[0]);
        assert_eq!(&a[1..], &[hover; 3], "step {k}");
    }
}

#[test]
fn a_strike_below_the_breaking_speed_breaks_nothing() {
    let p = crazyflie_with_damage();
    let hover = p.hover_thrust_per_rotor();
    let (applied, w) = strike(&p, 1.0);
    assert!(
        w.contacts().iter().any(|c| c.obstacle == 1),
        "the rotor touched the pole"
    );
    assert!(w.rotor_breaks().is_empty(), "{:?}", w.rotor_breaks());
    assert!(applied.iter().all(|a| a == &[hover; 4]));
    // With damage off, the same 2 m/s strike breaks nothing either.
    let mut off = p.clone();
    off.damage.enabled = false;
    let (applied, w) = strike(&off, 2.0);
    assert!(w.rotor_breaks().is_empty());
    assert!(applied.iter().all(|a| a == &[hover; 4]));
}

/// A vehicle that does not answer its failed motor falls from its 1 m hover and strikes the
/// ground at well over the breaking speed: the propeller that breaks there is listed with the
/// ground as what it struck, and `runs.csv` counts it apart, so that a run's own loss (the
/// impact's, or here the failure's) is told from what its crash broke afterwards.
#[test]
fn a_propeller_broken_on_the_ground_is_counted_apart_from_the_loss_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let vehicle = std::fs::read_to_string("vehicles/crazyflie2.toml").unwrap();
    assert!(vehicle.contains("\nrespond = true\n"));
    std::fs::write(
        dir.path().join("v.toml"),
        vehicle.replacen("\nrespond = true\n", "\nrespond = false\n", 1),
    )
    .unwrap();
    let scenario = std::fs::read_to_string("scenarios/cf_motor_failure.toml").unwrap();
    assert!(scenario.contains("vehicle = \"../vehicles/crazyflie2.toml\""));
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        scenario.replacen(
            "vehicle = \"../vehicles/crazyflie2.toml\"",
            "vehicle = \"v.toml\"",
            1,
        ) + "\n[damage]\nenabled = true\n",
    )
    .unwrap();
    let sc = load_scenario(&path).unwrap();
    let failure = sc.motor_failure.expect("the scenario fails a motor");
    let mut f = Flight::new(&sc, sc.seed);
    while !f.finished() {
        f.step();
    }
    let o = f.outcome();
    assert!(!o.survived, "{:?}", o.crash_reason);
    assert_eq!(o.rotors_broken.len(), 2, "{:?}", o.rotors_broken);
    let (lost, struck) = (&o.rotors_broken[0], &o.rotors_broken[1]);
    assert_eq!((lost.rotor, lost.cause), (failure.rotor + 1, "failure"));
    assert!(lost.obstacle.is_none() && !lost.on_ground);
    assert_eq!(struck.cause, "strike");
    assert_eq!(struck.obstacle.as_deref(), Some("ground"));
    assert!(struck.on_ground);
    let speed = struck.normal_speed_mps.unwrap();
    assert!(speed >= sc.vehicle.params.damage.break_normal_speed_mps);
    // No obstacle but the ground: nothing holds the vehicle after either break.
    assert_eq!((lost.contact_after_s, struck.contact_after_s), (0.0, 0.0));

    let out = dir.path().join("sweep");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args([
            "sweep",
            path.to_str().unwrap(),
            "--runs",
            "1",
            "--jobs",
            "1",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = text.lines().map(|l| l.split(',').collect::<Vec<_>>());
    let header = lines.next().unwrap();
    let row = lines.next().unwrap();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("rotors_broken_on_ground"), "1");
    assert_eq!(col("break_contact_s"), "0");
    assert_eq!(col("others_struck"), "0");
    // The sweep's run 0 flies its own seed: it too breaks a propeller only in its crash.
    assert_eq!(col("rotors_broken"), "2");
}

/// The outcome of a bundled scenario flown with propeller damage on, its text edited first
/// (each `(from, to)` once).
fn flown_with_damage(file: &str, edits: &[(&str, &str)]) -> fcr::outcome::Outcome {
    let path = Path::new(file);
    let mut text = std::fs::read_to_string(path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{file} has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    let text = text.replacen("[start]", "[damage]\nenabled = true\n\n[start]", 1);
    let sc = fcr::config::parse_scenario(path, &text).unwrap();
    let mut f = Flight::new(&sc, sc.seed);
    while !f.finished() {
        f.step();
    }
    f.outcome()
}

/// A propeller that breaks on a pole: the outcome says how long the vehicle stayed on the pole
/// after the break, at least the struck propeller's own contact, which began at the break, and
/// no later than the end of the last contact with the pole that began within that span.
#[test]
fn the_contact_after_a_break_spans_the_strike_and_the_touches_that_follow_it() {
    let o = flown_with_damage(
        "scenarios/cf_pole_propeller.toml",
        &[("cruise_speed_mps = 1.0", "cruise_speed_mps = 2.5")],
    );
    let b = o
        .rotors_broken
        .iter()
        .find(|b| b.obstacle.as_deref() == Some("pole"))
        .expect("a propeller broke on the pole");
    let on_pole: Vec<_> = o
        .collisions
        .iter()
        .filter(|c| c.obstacle == "pole")
        .collect();
    let own = on_pole
        .iter()
        .find(|c| (c.t - b.t_s).abs() < 1e-9 && c.part == format!("rotor{}", b.rotor - 1))
        .expect("the strike's own contact began at the break");
    let own_end = own.duration_s.expect("the contact ended");
    assert!(
        b.contact_after_s >= own_end - 1e-9,
        "{} < {own_end}",
        b.contact_after_s
    );
    let latest = on_pole
        .iter()
        .filter(|c| c.t <= b.t_s + b.contact_after_s + 1e-9)
        .map(|c| c.t + c.duration_s.unwrap_or(f64::INFINITY) - b.t_s)
        .fold(0.0, f64::max);
    assert!(
        b.contact_after_s <= latest + 1e-9,
        "{} > {latest}",
        b.contact_after_s
    );
    assert!(b.contact_after_s < 0.5, "{}", b.contact_after_s);
    // Where it left the pole: the first step's end at or after the contact's, tipped by it.
    let free = b.free.expect("off the pole within the record");
    let left = b.t_s + b.contact_after_s;
    assert!(
        free.t_s >= left - 1e-6 && free.t_s < left + 0.002,
        "{free:?} at {left}"
    );
    assert!(free.tilt_deg > 5.0 && free.height_m > 0.5, "{free:?}");
}

/// The head-on pole impact meets both front propellers: where the first to break is one of
/// them, the outcome counts the other as struck within 0.1 s of the break, and no rear one
/// (they never touch the pole); the propeller strike of `cf_pole_propeller.toml` meets one.
#[test]
fn a_head_on_impact_strikes_the_other_front_propeller_too() {
    let fly = |file: &str, speed: &str| {
        flown_with_damage(
            file,
            &[
                ("cruise_speed_mps = 1.0", speed),
                ("max_accel_mps2 = 1.0", "max_accel_mps2 = 3.0"),
            ],
        )
    };
    // At 2.5 m/s, reached before the pole: both front propellers strike it at 1.9-2.1 m/s.
    let o = fly("scenarios/cf_pole_headon.toml", "cruise_speed_mps = 2.5");
    let b = o.rotors_broken.first().expect("a propeller broke");
    assert_eq!(b.obstacle.as_deref(), Some("pole"));
    let on_pole: std::collections::BTreeSet<&str> = o
        .collisions
        .iter()
        .filter(|c| c.obstacle == "pole" && c.part.starts_with("rotor"))
        .map(|c| c.part.as_str())
        .collect();
    // The front propellers are rotor0 and rotor3 (M1 and M4, at +x), flying along +x.
    assert_eq!(
        on_pole,
        ["rotor0", "rotor3"].into(),
        "propellers on the pole: {on_pole:?}"
    );
    assert!(
        [1, 4].contains(&b.rotor),
        "the first to break: M{}",
        b.rotor
    );
    assert_eq!(b.others_struck, 1);
    let o = fly("scenarios/cf_pole_propeller.toml", "cruise_speed_mps = 2.5");
    let b = o.rotors_broken.first().expect("a propeller broke");
    let others = o
        .collisions
        .iter()
        .filter(|c| c.obstacle == "pole" && c.part.starts_with("rotor"))
        .filter(|c| c.part != format!("rotor{}", b.rotor - 1))
        .count();
    assert_eq!((others, b.others_struck), (0, 0));
}

/// What a response could still reach: with the underside at the ground plane, falling at
/// 5 m/s, the touch is at once and at that speed, whatever the thrust; upright and still 1 m
/// up, two rotors stop the fall; upside down and still, the tilt loop rights the airframe
/// before the ground (it touches down slower than a free fall), and three rotors' thrust then
/// brakes harder than two's.
#[test]
fn the_reach_of_a_response_follows_the_state_it_starts_from() {
    let p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    let under = p.body.half_extents_m[2];
    let state = |height_m: f64, vz_mps: f64, tilt_deg: f64| fcr::reach::FreeState {
        t_s: 1.0,
        height_m,
        vz_mps,
        tilt_deg,
        tilt_rate_radps: 0.0,
    };
    let at_ground = fcr::reach::Reach::of(&state(under, -5.0, 0.0), &p);
    assert!(
        (at_ground.two_rotors_mps - 5.0).abs() < 0.01,
        "{at_ground:?}"
    );
    assert!(
        (at_ground.three_rotors_mps - 5.0).abs() < 0.01,
        "{at_ground:?}"
    );
    assert!(!at_ground.within_two_rotors());
    let still = fcr::reach::Reach::of(&state(1.0, 0.0, 0.0), &p);
    assert_eq!((still.two_rotors_mps, still.three_rotors_mps), (0.0, 0.0));
    let flipped = fcr::reach::Reach::of(&state(1.0, 0.0, 180.0), &p);
    assert!(
        flipped.three_rotors_mps < flipped.two_rotors_mps && flipped.two_rotors_mps > 0.0,
        "{flipped:?}"
    );
    assert!(flipped.two_rotors_mps < (2.0 * fcr_sim::GRAVITY * (1.0 - under)).sqrt());
}
