//! A motor that fails in flight, without any collision: the rotor delivers its fraction from the
//! next step on and keeps the spin of that thrust; the fault detector names it and the three
//! rotors left land the vehicle (`cf_motor_failure.toml`).

use std::path::Path;

use fcr::config::load_vehicle;
use fcr::{Flight, load_scenario};
use fcr_sim::world::BreakCause;
use nalgebra::Vector3;

mod common;

use common::physics::{at_rest, crazyflie_with_damage};

/// Flight `seed` of `sc`, flown to its end.
fn flown(sc: &fcr::Scenario, seed: u64) -> Flight {
    let mut f = Flight::new(sc, seed);
    while !f.finished() {
        f.step();
    }
    f
}

#[test]
fn a_failed_motor_delivers_its_fraction_from_the_next_step() {
    let p = crazyflie_with_damage();
    let hover = p.hover_thrust_per_rotor();
    let mut w = at_rest(&p, 1.0, 1e-3);
    for _ in 0..5 {
        w.step(&[hover; 4], &Vector3::zeros());
    }
    w.fail_rotor(2, 0.4);
    w.step(&[hover; 4], &Vector3::zeros());
    assert_eq!(w.applied_thrusts(), [hover, hover, 0.4 * hover, hover]);
    let b = w.rotor_breaks()[0];
    assert_eq!((b.rotor, b.cause), (2, BreakCause::Failure));
    assert!((b.t - 0.005).abs() < 1e-12);
    // Failing it again changes nothing.
    w.fail_rotor(2, 0.0);
    w.step(&[hover; 4], &Vector3::zeros());
    assert_eq!(w.applied_thrusts()[2], 0.4 * hover);
}

#[test]
fn a_failed_motor_turns_its_whole_propeller_at_the_speed_of_its_thrust() {
    // The vehicle file as it is: the propellers' spin modelled.
    let p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    let hover = p.hover_thrust_per_rotor();
    let mut w = at_rest(&p, 1.0, 1e-3);
    w.step(&[hover; 4], &Vector3::zeros());
    w.fail_rotor(2, 0.4);
    w.step(&[hover; 4], &Vector3::zeros());
    assert_eq!(w.applied_thrusts()[2], 0.4 * hover);
    // sqrt(0.4) of its neighbour's momentum, with all of its inertia (a broken blade keeps 0.4
    // of its inertia at full speed instead).
    let blade = |i: usize| w.blades()[i].expect("the Crazyflie's blades are modelled");
    let (failed, intact) = (blade(2), blade(1));
    let ratio = failed.angular_momentum().abs() / intact.angular_momentum().abs();
    assert!((ratio - 0.4f64.sqrt()).abs() < 1e-12, "{ratio}");
    assert_eq!(failed.spinning_inertia(), intact.spinning_inertia());
    let mut broken = at_rest(&p, 1.0, 1e-3);
    broken.step(&[hover; 4], &Vector3::zeros());
    broken.break_propeller(2, 0.4);
    broken.step(&[hover; 4], &Vector3::zeros());
    let b = broken.blades()[2].unwrap();
    let ratio = b.angular_momentum().abs() / blade(1).angular_momentum().abs();
    assert!((ratio - 0.4).abs() < 1e-12, "{ratio}");
    assert_eq!(broken.rotor_breaks()[0].cause, BreakCause::Broken);
}

/// The motor-failure scenario with the vehicle file as it is: no touch was felt, so the fault
/// is named and answered on the quiet path, 20 ms after the failure (the residual's 10 ms
/// window and the 10 ms quiet persistence), and the three rotors left land the vehicle under
/// the crash speed.
#[test]
fn the_fault_detector_names_the_failed_motor_and_the_vehicle_lands() {
    let sc = load_scenario(Path::new("scenarios/cf_motor_failure.toml")).unwrap();
    let failure = sc.motor_failure.expect("the scenario fails a motor");
    let limit = sc.vehicle.params.crash.ground_speed_mps;
    for seed in 1..=5 {
        let f = flown(&sc, seed);
        let o = f.outcome();
        assert_eq!(o.rotors_broken.len(), 1, "seed {seed}");
        assert_eq!(o.rotors_broken[0].rotor, failure.rotor + 1);
        // No contact: the vehicle was free at the failure, level and still at 1 m.
        let free = o.rotors_broken[0].free.expect("the state at the failure");
        assert!(
            (free.t_s - o.rotors_broken[0].t_s - sc.dt()).abs() < 1e-9,
            "{free:?}"
        );
        assert!(
            (free.height_m - 1.0).abs() < 0.02 && free.vz_mps.abs() < 0.05,
            "{free:?}"
        );
        assert!(
            free.tilt_deg < 3.0 && free.tilt_rate_radps.abs() < 0.5,
            "{free:?}"
        );
        // From there two rotors' thrust (0.284 N against the 0.265 N weight) stops the fall.
        let reach = o.rotors_broken[0]
            .reach
            .expect("what a response could reach");
        assert_eq!(reach.two_rotors_mps, 0.0, "{reach:?}");
        assert_eq!(reach.three_rotors_mps, 0.0, "{reach:?}");
        let fault = o
            .fault
            .as_ref()
            .unwrap_or_else(|| panic!("seed {seed}: no fault"));
        assert_eq!(fault.rotor, failure.rotor + 1, "seed {seed}: {fault:?}");
        assert!(fault.correct);
        let latency = fault.latency_s.unwrap();
        assert!(
            latency > 0.0 && latency <= 0.021,
            "seed {seed}: latency {latency}"
        );
        assert_eq!(fault.response_s, Some(fault.t_s), "seed {seed}: {fault:?}");
        assert!(o.survived, "seed {seed}: {:?}", o.crash_reason);
        let landing = o.landing_speed_mps.expect("landed");
        assert!(landing < limit, "seed {seed}: landed at {landing} m/s");
    }
}

/// `cf_motor_failure.toml` with the top-level `keys` added.
fn motor_failure_with(keys: &str) -> fcr::Scenario {
    let path = Path::new("scenarios/cf_motor_failure.toml");
    let text = std::fs::read_to_string(path).unwrap().replacen(
        "[start]",
        &format!("{keys}\n\n[start]"),
        1,
    );
    fcr::config::parse_scenario(path, &text).unwrap()
}

/// Told of the failure as it happens (the scenario's `fault_oracle`), the flight computer
/// responds at the first rate-loop step from the failure on, and every seed lands slower than
/// with the detector's answer 20 ms later: the fall those 20 ms add, g/4 from the one rotor's
/// missing quarter of the thrust and the tilt the rotor opposite it gives meanwhile, is not
/// taken back by the two rotors' 7 % of spare thrust.
#[test]
fn told_of_the_failure_at_once_the_response_begins_then_and_lands_slower() {
    let detected = load_scenario(Path::new("scenarios/cf_motor_failure.toml")).unwrap();
    let told = motor_failure_with("fault_oracle = true");
    assert!(told.fault_oracle && !detected.fault_oracle);
    let failure = told.motor_failure.expect("the scenario fails a motor");
    let step = 1.0 / told.vehicle.stack.rates.rate_hz;
    let limit = told.vehicle.params.crash.ground_speed_mps;
    let fly = |sc: &fcr::Scenario, seed: u64| {
        let f = flown(sc, seed);
        (f.fault_response_began(), f.outcome())
    };
    for seed in 1..=5 {
        let (began, o) = fly(&told, seed);
        let began = began.unwrap_or_else(|| panic!("seed {seed}: no response"));
        assert!(
            began >= failure.at_s - 1e-9 && began < failure.at_s + step + 1e-9,
            "seed {seed}: response at {began} s, the failure at {} s",
            failure.at_s
        );
        assert!(o.survived, "seed {seed}: {:?}", o.crash_reason);
        let landing = o.landing_speed_mps.expect("landed");
        let (_, late) = fly(&detected, seed);
        let late = late.landing_speed_mps.expect("landed");
        assert!(
            landing < late && late < limit,
            "seed {seed}: {landing} m/s told at once, {late} m/s detected"
        );
    }
}

/// With the fault named within a few ms and answered at once, or 20 ms after the failure, the
/// three rotors left land the hover failure under the crash speed: the unbalanced momentum of
/// their spin turns the tilt rate onto the diagonal they hold (the results page's
/// `damage/motor_failure_at_once`).
#[test]
fn a_motor_failure_answered_at_once_lands_under_the_crash_speed() {
    // At once, and 20 ms after the failure (a 10 ms window and 10 ms of persistence).
    for (window_steps, persistence_s, latest_s) in [(2.0, 0.0, 0.01), (5.0, 0.01, 0.025)] {
        motor_failure_answered(window_steps, persistence_s, latest_s);
    }
}

fn motor_failure_answered(window_steps: f64, persistence_s: f64, latest_s: f64) {
    let mut sc = load_scenario(Path::new("scenarios/cf_motor_failure.toml")).unwrap();
    let rate_hz = sc.vehicle.stack.rates.rate_hz;
    let fault = sc.vehicle.stack.fault.as_mut().expect("[controller.fault]");
    fault.window_s = window_steps / rate_hz;
    fault.persistence_s = persistence_s;
    fault.respond_after_s = persistence_s;
    fault.quiet = None;
    let limit = sc.vehicle.params.crash.ground_speed_mps;
    for seed in 1..=5 {
        let f = flown(&sc, seed);
        let o = f.outcome();
        let fault = o.fault.as_ref().expect("fault named");
        assert!(fault.correct, "seed {seed}: {fault:?}");
        assert!(
            fault.latency_s.unwrap() <= latest_s,
            "seed {seed}: {fault:?}"
        );
        assert!(o.survived, "seed {seed}: {:?}", o.crash_reason);
        let landing = o.landing_speed_mps.expect("landed");
        assert!(landing < limit, "seed {seed}: landed at {landing} m/s");
    }
}

/// The cause the results page gives for the hover failure's crash: with M1 failed and M3, its
/// opposite, spinning down with the motors' lag, M3 alone tips the airframe about the M2-M4
/// diagonal with the angular impulse T_hover L tau (1 - e^(-t/tau)) / I, 13 rad/s in the end. M2
/// and M4 give half of M3's thrust each, so that the yaw torques cancel and nothing turns the
/// rate about other axes.
#[test]
fn the_rotor_opposite_a_failed_one_tips_the_airframe_by_its_spin_down_impulse() {
    let mut p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    p.rotors.prop_inertia_kgm2 = 0.0;
    let hover = p.hover_thrust_per_rotor();
    let dt = 1e-3;
    let tau = p.motor.tau_s;
    let mut w = at_rest(&p, 2.0, dt);
    w.fail_rotor(0, 0.0);
    let alpha = 1.0 - (-dt / tau).exp();
    let mut t3 = hover;
    let steps = 300;
    for _ in 0..steps {
        w.step(&[hover, 0.5 * t3, t3, 0.5 * t3], &Vector3::zeros());
        t3 -= alpha * t3;
    }
    let hub = Vector3::from(p.rotors.positions_m[2]);
    let arm = hub.xy().norm();
    // The M2-M4 diagonal, the axis M3 pushes about.
    let axis = Vector3::new(hub.y, -hub.x, 0.0).normalize();
    let j = fcr_sim::vehicle::inertia_matrix(&p);
    let inertia = axis.dot(&(j * axis));
    let t = steps as f64 * dt;
    let expected = hover * arm * tau * (1.0 - (-t / tau).exp()) / inertia;
    let omega = w.state().omega_body;
    assert!(
        (omega.dot(&axis) - expected).abs() < 0.02 * expected,
        "rate about the M2-M4 diagonal {} rad/s, expected {expected} rad/s (omega {omega:?})",
        omega.dot(&axis)
    );
    assert!(expected > 12.0, "{expected} rad/s");
    // Nothing about the other axes.
    assert!(
        (omega - axis * omega.dot(&axis)).norm() < 0.01 * expected,
        "{omega:?}"
    );
}

/// A failed motor is a stopped rotor: no thrust and no spin. Commanded at hover, it flies
/// the airframe exactly as an intact rotor commanded to nothing does (whose propeller stands
/// still), the three others' unbalanced angular momentum turning the tumble the same way.
#[test]
fn a_failed_rotor_keeps_neither_its_thrust_nor_its_spin() {
    let p = load_vehicle(Path::new("vehicles/crazyflie2.toml"))
        .unwrap()
        .params;
    assert!(p.rotors.prop_inertia_kgm2 > 0.0);
    let hover = p.hover_thrust_per_rotor();
    let (mut failed, mut stopped) = (at_rest(&p, 2.0, 1e-3), at_rest(&p, 2.0, 1e-3));
    failed.fail_rotor(0, 0.0);
    for _ in 0..300 {
        failed.step(&[hover, hover, hover, hover], &Vector3::zeros());
        stopped.step(&[0.0, hover, hover, hover], &Vector3::zeros());
    }
    let (a, b) = (failed.state().omega_body, stopped.state().omega_body);
    assert!(a.norm() > 10.0, "the airframe tumbles: {a:?}");
    assert!(
        (a - b).norm() < 1e-9 * a.norm(),
        "failed {a:?}, stopped {b:?}"
    );
}

/// Told of the failure `fault_oracle_delay_s` after it, the flight computer responds at the first
/// rate-loop step from then on, and not before.
#[test]
fn a_delayed_oracle_starts_the_response_its_delay_after_the_failure() {
    let sc = motor_failure_with("fault_oracle = true\nfault_oracle_delay_s = 0.05");
    let failure = sc.motor_failure.expect("the scenario fails a motor");
    let step = 1.0 / sc.vehicle.stack.rates.rate_hz;
    for seed in 1..=3 {
        let f = flown(&sc, seed);
        let began = f
            .fault_response_began()
            .unwrap_or_else(|| panic!("seed {seed}: no response"));
        let due = failure.at_s + 0.05;
        assert!(
            began >= due - 1e-9 && began < due + step + 1e-9,
            "seed {seed}: response at {began} s, due at {due} s"
        );
    }
}
