//! Unit tests of the rotor fault detector: its slow path on the detector's own model, in a
//! tumble, and its quiet path with the accelerometer.

use super::*;
use crate::config::euler_step;

fn airframe() -> AirframeModel {
    crate::config::test_airframe()
}

fn cfg() -> FaultConfig {
    FaultConfig {
        window_s: 0.01,
        min_loss: 0.5,
        max_angle_deg: 30.0,
        persistence_s: 0.03,
        respond_after_s: 0.1,
        respond: false,
        descent_mps: 0.3,
        descent_gain_per_s: 5.0,
        quiet: None,
        reaction: None,
        spin: None,
    }
}

/// The roll/pitch torque of the rotor thrusts `delivered` (N m).
fn rotor_torque(af: &AirframeModel, delivered: &[f64; 4]) -> Vector2<f64> {
    (0..4)
        .map(|i| Vector2::new(af.rotor_pos_body[i].y, -af.rotor_pos_body[i].x) * delivered[i])
        .sum()
}

/// The airframe's response to a rotor that delivers `fraction` of its command from 0.1 s
/// on, integrated exactly as the detector's model assumes.
fn fly(lost: Option<usize>, fraction: f64) -> Option<RotorFault> {
    fly_lifted(lost, fraction, 0.0)
}

/// [`fly`] with the ground near until `lifted` (s).
fn fly_lifted(lost: Option<usize>, fraction: f64, lifted: f64) -> Option<RotorFault> {
    let af = airframe();
    let mut d = FaultDetector::new(cfg(), &af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::zeros();
    let dt = 0.002;
    for k in 0..200 {
        let t = k as f64 * dt;
        let cmd = [hover; 4];
        d.near_ground(t < lifted);
        d.update(t, &omega, &cmd);
        let mut delivered = cmd;
        if let Some(i) = lost
            && t >= 0.1
        {
            delivered[i] *= fraction;
        }
        let tau = rotor_torque(&af, &delivered);
        omega.x += tau.x / af.inertia_diag.x * dt;
        omega.y += tau.y / af.inertia_diag.y * dt;
    }
    d.fault()
}

#[test]
fn a_lost_rotor_is_named_within_the_window_and_the_persistence() {
    for i in 0..4 {
        let f = fly(Some(i), 0.0).expect("fault found");
        assert_eq!(f.rotor, i);
        assert!(f.t >= 0.1 && f.t <= 0.1 + 0.01 + 0.03 + 0.005, "at {}", f.t);
        assert!((f.loss - 1.0).abs() < 0.15, "loss {}", f.loss);
    }
}

/// A tumbling airframe (20 rad/s about x, 10 about y) with the Crazyflie's rotor momentum
/// (`I_p / sqrt(k_f)` = 1.1e-7 / sqrt(2.2e-8)): rotor `lost` stops at 0.1 s, its thrust
/// and its spin gone, integrated with Euler's equation and the rotors' gyroscopic torque.
/// `modelled`: whether the detector knows the rotors' momentum.
fn tumble(lost: usize, modelled: bool) -> Option<RotorFault> {
    let k = 1.1e-7 / 2.2e-8f64.sqrt();
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = if modelled { k } else { 0.0 };
    let mut d = FaultDetector::new(cfg(), &af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::new(20.0, 10.0, 0.0);
    let dt = 0.002;
    // Commands that hold the tumble: each rotor near hover, all asked alike.
    let cmd = [hover * 1.5; 4];
    for n in 0..200 {
        let t = n as f64 * dt;
        d.update(t, &omega, &cmd);
        let stopped = t >= 0.1;
        let delivered: [f64; 4] =
            std::array::from_fn(|i| if stopped && i == lost { 0.0 } else { cmd[i] });
        let rotors = rotor_torque(&af, &delivered);
        euler_step(&af, &mut omega, rotors.push(0.0), &delivered, k, dt);
    }
    d.fault()
}

#[test]
fn a_rotor_lost_in_a_tumble_is_named_once_its_spin_is_in_the_model() {
    for i in 0..4 {
        let f = tumble(i, true).expect("fault found");
        assert_eq!(f.rotor, i, "rotor {i}");
        assert!(f.t >= 0.1 && f.t <= 0.1 + 0.01 + 0.03 + 0.005, "at {}", f.t);
        assert!((f.loss - 1.0).abs() < 0.15, "loss {}", f.loss);
    }
    // Without the rotors' momentum the stopped rotor's gyroscopic torque, as large as its
    // thrust's at this tumble, turns the residual off its arm.
    assert!(
        (0..4).any(|i| tumble(i, false).is_none_or(|f| f.rotor != i)),
        "the momentum changes nothing"
    );
}

/// The Crazyflie's rotor momentum per square root of thrust, `I_p / sqrt(k_f)`.
const MOMENTUM: f64 = 7.416e-4;

/// The vehicle file's loss and quiet path.
fn quiet_cfg() -> FaultConfig {
    FaultConfig {
        min_loss: 0.7,
        quiet: Some(QuietConfig {
            persistence_s: 0.01,
            touch_window_s: 0.1,
            horizon_s: 1.0,
            contact_mps2: 2.5,
        }),
        ..cfg()
    }
}

/// Hover on the detector's own model with the accelerometer: from `at` on, rotor `lost`
/// delivers nothing (its thrust gone from body z too) or, with `lost` None, a contact's
/// torque as large as rotor 0's thrust's pushes the airframe (the thrust untouched).
/// `push(t)`: a body-x specific force the accelerometer feels besides (m/s²).
/// `momentum`: the rotors' `I_p / sqrt(k_f)`, in the airframe and in the detector's model.
fn hover_felt(
    lost: Option<usize>,
    at: f64,
    push: impl Fn(f64) -> f64,
    momentum: f64,
) -> FaultDetector {
    let mut fraction = [1.0; 4];
    if let Some(i) = lost {
        fraction[i] = 0.0;
    }
    hover_with(quiet_cfg(), at, fraction, lost.is_none(), push, momentum)
}

/// [`hover_felt`] with the detector's settings `cfg`: from `at` on, rotor i delivers
/// `fraction[i]` of its command and, with `contact`, a contact's torque as large as rotor 0's
/// thrust's turns the airframe. About yaw, the propellers' drag torques.
fn hover_with(
    cfg: FaultConfig,
    at: f64,
    fraction: [f64; 4],
    contact: bool,
    push: impl Fn(f64) -> f64,
    momentum: f64,
) -> FaultDetector {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = momentum;
    let mut d = FaultDetector::new(cfg, &af);
    let hover = af.mass * 9.81 / 4.0;
    let arm = |i: usize| Vector2::new(af.rotor_pos_body[i].y, -af.rotor_pos_body[i].x);
    let mut omega = Vector3::zeros();
    let dt = 0.002;
    for k in 0..1000 {
        let t = k as f64 * dt;
        let cmd = [hover; 4];
        let mut delivered = cmd;
        let mut torque = Vector2::zeros();
        if t >= at {
            delivered = std::array::from_fn(|i| cmd[i] * fraction[i]);
            if contact {
                torque = -arm(0) * hover;
            }
        }
        let felt = Vector3::new(push(t), 0.0, delivered.iter().sum::<f64>() / af.mass);
        d.on_accel(t, &felt);
        d.update(t, &omega, &cmd);
        // Euler's equation with the rotors' gyroscopic torque, as the detector models it.
        let rotors = rotor_torque(&af, &delivered) + torque;
        let yaw: f64 = (0..4)
            .map(|i| -af.rotor_spin[i] * af.yaw_moment_per_thrust * delivered[i])
            .sum();
        euler_step(&af, &mut omega, rotors.push(yaw), &delivered, momentum, dt);
    }
    d
}

#[test]
fn the_touch_bound_is_the_spin_a_70_percent_loss_takes_over_the_radius() {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
    let d = FaultDetector::new(quiet_cfg(), &af);
    // 7.416e-4 sqrt(0.0662 N) (1 - sqrt(0.3)) / (0.023 m 0.027 kg) = 0.139 m/s.
    let hover = 0.027 * 9.81 / 4.0;
    assert!(
        (d.touch_change(hover) - 0.139).abs() < 1e-3,
        "{}",
        d.touch_change(hover)
    );
    // No spin modelled: nothing rules a touch out, and the quiet path never answers.
    let d = FaultDetector::new(quiet_cfg(), &airframe());
    assert_eq!(d.touch_change(hover), f64::INFINITY);
    let d = hover_felt(Some(0), 1.5, |_| 0.0, 0.0);
    let c = d.confirmed().expect("confirmed");
    assert!(c >= 1.5 + 0.1, "confirmed at {c}");
}

#[test]
fn a_rotor_lost_with_no_touch_felt_is_answered_after_the_quiet_persistence() {
    for i in 0..4 {
        let d = hover_felt(Some(i), 1.5, |_| 0.0, MOMENTUM);
        let f = d.fault().expect("fault found");
        assert_eq!(f.rotor, i);
        // The residual's 10 ms window, then the 10 ms quiet persistence.
        assert!(
            f.t >= 1.5 + 0.01 && f.t <= 1.5 + 0.01 + 0.01 + 0.005,
            "at {}",
            f.t
        );
        assert_eq!(d.confirmed(), Some(f.t));
    }
    // A touch felt 1.2 s before, beyond the 1 s horizon, changes nothing: 50 ms of 4 m/s^2,
    // a mean of 2 m/s^2 over the 0.1 s window against the bound of 1.39.
    let c = pushed_then_lost(0.3..0.35, 4.0);
    assert!(c.is_some_and(|c| c <= QUIET_BY), "{c:?}");
}

/// Answered on the quiet path by then: the loss at 1.5 s, its window and quiet persistence.
const QUIET_BY: f64 = 1.5 + 0.025;

/// When rotor 0, lost at 1.5 s, is confirmed after a push of `level` (m/s², body x) over
/// `span` (s).
fn pushed_then_lost(span: std::ops::Range<f64>, level: f64) -> Option<f64> {
    hover_felt(
        Some(0),
        1.5,
        move |t| if span.contains(&t) { level } else { 0.0 },
        MOMENTUM,
    )
    .confirmed()
}

#[test]
fn a_touch_within_the_horizon_or_a_torque_without_a_thrust_loss_waits_for_confirmation() {
    // The same touch 0.7 s before the loss: the quiet path is shut, and the fault is
    // confirmed `respond_after_s` after the rotor first explained the residual.
    let c = pushed_then_lost(0.8..0.85, 4.0).expect("confirmed");
    assert!(c >= 1.5 + 0.1, "confirmed at {c}");
    // A touch too light to have stalled a propeller (a mean of 1 m/s^2) does not shut it.
    let c = pushed_then_lost(0.8..0.85, 2.0);
    assert!(c.is_some_and(|c| c <= QUIET_BY), "{c:?}");
    // A contact beginning with the loss: its push (4 m/s^2 on body x, the rotor lost as
    // well) shuts the quiet path before the window's mean has grown.
    let onset = |t: f64| if t >= 1.5 { 4.0 } else { 0.0 };
    let d = hover_felt(Some(0), 1.5, onset, MOMENTUM);
    assert!(
        d.confirmed().is_some_and(|c| c >= 1.5 + 0.1),
        "{:?}",
        d.confirmed()
    );
    // A contact's torque that looks like rotor 0 lost (the torque of the first case), with
    // all the thrust there: no shortfall on body z, so the quiet path does not answer. (In
    // the tumble that follows, the torque without the stopped rotor's spin soon stops
    // looking like rotor 0, and the slow path withdraws it.)
    let d = hover_felt(None, 1.5, |_| 0.0, MOMENTUM);
    assert!(
        d.confirmed().is_none_or(|c| c >= 1.5 + 0.1),
        "{:?} {:?}",
        d.fault(),
        d.confirmed()
    );
}

#[test]
fn a_small_loss_and_no_loss_are_not_faults() {
    assert_eq!(fly(None, 1.0), None);
    assert_eq!(fly(Some(2), 0.7), None);
}

/// Hover on the Crazyflie's rotor momentum; rotor `lost` stops at 0.1 s. A blade gone
/// (`stalled` false) delivers nothing from then on. A propeller stalled (`stalled` true) is
/// held still for [`HELD_S`] (a rub) and then driven back up, its thrust ~ spin², its motor
/// at its torque limit all along; that torque yaws the airframe against the propeller's spin
/// unless `reaction` is false. Integrated about all
/// three axes; the detector declares on its reaction path after 20 ms.
/// How long [`spin_up`]'s stalled propeller is held still (s).
const HELD_S: f64 = 0.04;

/// The vehicle file's slow path (70 % for 60 ms, confirmed after 0.15 s) and reaction path
/// (85 % for 20 ms), confirming on that path with `confirm`; no quiet path.
fn reaction_cfg(confirm: bool) -> FaultConfig {
    FaultConfig {
        min_loss: 0.7,
        persistence_s: 0.06,
        respond_after_s: 0.15,
        reaction: Some(ReactionConfig {
            persistence_s: 0.02,
            min_loss: 0.85,
            confirm,
        }),
        ..cfg()
    }
}

fn spin_up(lost: usize, stalled: bool, reaction: bool) -> Option<RotorFault> {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
    let mut d = FaultDetector::new(reaction_cfg(false), &af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::zeros();
    let dt = 0.002;
    for n in 0..100 {
        let t = n as f64 * dt;
        let cmd = [hover; 4];
        d.update(t, &omega, &cmd);
        let since = t - 0.1;
        let mut delivered = cmd;
        let mut motor = 0.0;
        if since >= 0.0 {
            if stalled {
                // At the motor's torque limit, rest to full speed (1.45 hover speed on the
                // Crazyflie) in 2.5 τ: I_p ω_max / (2.5 τ), with I_p ω = MOMENTUM sqrt(T).
                let rate = 1.45 / (2.5 * af.motor_tau);
                let spin = ((since - HELD_S) * rate).clamp(0.0, 1.0);
                delivered[lost] = hover * spin * spin;
                if reaction && spin < 1.0 {
                    motor = MOMENTUM * hover.sqrt() * rate;
                }
            } else {
                delivered[lost] = 0.0;
            }
        }
        let rotors = rotor_torque(&af, &delivered);
        let yaw: f64 = (0..4)
            .map(|i| -af.rotor_spin[i] * af.yaw_moment_per_thrust * delivered[i])
            .sum::<f64>()
            - af.rotor_spin[lost] * motor;
        // The propellers' spin, I_p ω = MOMENTUM sqrt(T), turns with the airframe.
        euler_step(&af, &mut omega, rotors.push(yaw), &delivered, MOMENTUM, dt);
    }
    d.fault()
}

#[test]
fn a_blade_gone_is_named_on_the_reaction_path_and_a_stalled_propeller_is_not() {
    for i in 0..4 {
        // No motor's reaction: declared 20 ms after the residual's window, well before the
        // 60 ms persistence.
        let f = spin_up(i, false, true).expect("a blade gone is named");
        assert_eq!(f.rotor, i);
        assert!(
            f.t <= 0.1 + 0.01 + 0.02 + 0.005,
            "blade gone named at {}",
            f.t
        );
        // The motor driving the stalled propeller back yaws the airframe: not declared on
        // that path (at most on the slow one, after its 60 ms).
        assert!(
            spin_up(i, true, true).is_none_or(|f| f.t >= 0.1 + 0.06),
            "stalled rotor {i} named on the reaction path"
        );
        // The same spin-up with no reaction felt would be named as a blade gone: the yaw
        // test is what keeps it out.
        let f = spin_up(i, true, false).expect("without the reaction it looks like a blade gone");
        assert!(f.t < 0.1 + 0.06, "at {}", f.t);
    }
}

/// The vehicle file's detector with its quiet path, the reaction path confirming with
/// `confirm`.
fn confirming_cfg(confirm: bool) -> FaultConfig {
    FaultConfig {
        quiet: quiet_cfg().quiet,
        ..reaction_cfg(confirm)
    }
}

#[test]
fn a_blade_gone_after_a_touch_is_confirmed_on_the_reaction_path_unless_more_thrust_is_missing() {
    // A touch 0.7 s before the loss shuts the quiet path (as above).
    let touched = |t: f64| if (0.8..0.85).contains(&t) { 4.0 } else { 0.0 };
    for i in 0..4 {
        let mut fraction = [1.0; 4];
        fraction[i] = 0.0;
        // No motor's reaction and one rotor's thrust missing on body z: confirmed with the
        // declaration, 20 ms after the residual's window.
        let d = hover_with(
            confirming_cfg(true),
            1.5,
            fraction,
            false,
            touched,
            MOMENTUM,
        );
        let f = d.fault().expect("declared");
        assert_eq!(f.rotor, i);
        assert!(f.t <= 1.5 + 0.01 + 0.02 + 0.005, "declared at {}", f.t);
        assert_eq!(d.confirmed(), Some(f.t));
        // Without `confirm`, the same declaration waits out a touch's stall.
        let d = hover_with(
            confirming_cfg(false),
            1.5,
            fraction,
            false,
            touched,
            MOMENTUM,
        );
        assert_eq!(d.fault().map(|f| f.rotor), Some(i));
        assert!(
            d.confirmed().is_some_and(|c| c >= 1.5 + 0.15),
            "{:?}",
            d.confirmed()
        );
        // A neighbour 45 % short as well (the residual 24 deg off rotor i's, so rotor i is
        // still named): 1.45 rotors' thrust missing on body z, more than rotor i's 1.3 at
        // most, so the reaction path declares but does not confirm.
        fraction[(i + 1) % 4] = 0.55;
        let d = hover_with(
            confirming_cfg(true),
            1.5,
            fraction,
            false,
            touched,
            MOMENTUM,
        );
        // (In the tumble that follows, uncontrolled, it is withdrawn later.)
        let f = d
            .withdrawn()
            .first()
            .copied()
            .or(d.fault())
            .expect("declared");
        assert_eq!(f.rotor, i);
        assert!(f.t <= 1.5 + 0.01 + 0.02 + 0.005, "declared at {}", f.t);
        assert!(
            d.confirmed().is_none_or(|c| c >= 1.5 + 0.15),
            "{:?}",
            d.confirmed()
        );
    }
}

#[test]
fn a_reaction_path_that_confirms_needs_the_quiet_paths_record() {
    let cfg = FaultConfig {
        quiet: None,
        ..confirming_cfg(true)
    };
    let (field, msg) = cfg.validate(500.0).expect_err("refused");
    assert_eq!(field, "reaction.confirm");
    assert!(msg.contains("[controller.fault.quiet]"), "{msg}");
    assert_eq!(confirming_cfg(true).validate(500.0), Ok(()));
}

/// Hover on the detector's own model (no rotor momentum) until `until`: `schedule(t, hover)`
/// gives the commands, the thrusts delivered and a further roll/pitch torque at `t`.
fn fly_with(
    af: &AirframeModel,
    until: f64,
    schedule: impl Fn(f64, f64) -> ([f64; 4], [f64; 4], Vector2<f64>),
) -> FaultDetector {
    let mut d = FaultDetector::new(cfg(), af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::zeros();
    let dt = 0.002;
    for k in 0..=(until / dt).round() as usize {
        let t = k as f64 * dt;
        let (cmd, delivered, extra) = schedule(t, hover);
        d.update(t, &omega, &cmd);
        let tau = rotor_torque(af, &delivered) + extra;
        omega.x += tau.x / af.inertia_diag.x * dt;
        omega.y += tau.y / af.inertia_diag.y * dt;
    }
    d
}

/// Rotor 0 lost at 0.1 s; over 0.12-0.124 s (within its persistence) a torque across its
/// signature turns the residual `angle_deg` off it, over the 10 ms window that holds the
/// 4 ms pulse whole.
fn lost_and_knocked(angle_deg: f64) -> FaultDetector {
    let af = airframe();
    let arm0 = Vector2::new(af.rotor_pos_body[0].y, -af.rotor_pos_body[0].x);
    let across = Vector2::new(-arm0.y, arm0.x);
    fly_with(&af, 0.3, |t, hover| {
        let cmd = [hover; 4];
        let mut delivered = cmd;
        let mut extra = Vector2::zeros();
        if t >= 0.1 {
            delivered[0] = 0.0;
        }
        if (0.12..0.124 - 1e-9).contains(&t) {
            // The window's mean holds 4 ms of it against 10 ms of the rotor's.
            extra = across * hover * angle_deg.to_radians().tan() * 0.010 / 0.004;
        }
        (cmd, delivered, extra)
    })
}

#[test]
fn a_candidate_is_kept_while_the_residual_is_nearer_it_than_a_neighbour() {
    // Named within 30 deg; kept at 40 deg (nearer rotor 0 than either neighbour, 90 deg
    // away): declared after the window and the 30 ms persistence as without the knock.
    let d = lost_and_knocked(40.0);
    let f = d.fault().expect("declared");
    assert_eq!(f.rotor, 0);
    assert!(f.t <= 0.1 + 0.01 + 0.03 + 0.005, "declared at {}", f.t);
    assert!(d.withdrawn().is_empty());
    // At 55 deg the residual is nearer a neighbour's arm: the candidate is dropped, and the
    // persistence starts over once the knock has left the window.
    let f = lost_and_knocked(55.0).fault().expect("declared later");
    assert_eq!(f.rotor, 0);
    assert!(f.t >= 0.124 + 0.03, "declared at {}", f.t);
}

#[test]
fn a_declared_rotor_is_not_withdrawn_over_steps_that_say_nothing_of_it() {
    // Motors without lag, so that the commands are what the rotors are asked for at once.
    let mut af = airframe();
    af.motor_tau = 1e-4;
    // Rotor 0 lost at 0.1 s and declared 40 ms later; over 0.15-0.2 s it is asked for 30 % of
    // hover (too little to say anything of it), and over 0.15-0.18 s rotor 1 delivers nothing
    // either, so rotor 1 explains the residual; from 0.2 s rotor 0 is asked for hover again.
    let d = fly_with(&af, 0.3, |t, hover| {
        let mut cmd = [hover; 4];
        if (0.15..0.2).contains(&t) {
            cmd[0] = 0.3 * hover;
        }
        let mut delivered = cmd;
        if t >= 0.1 {
            delivered[0] = 0.0;
        }
        if (0.15..0.18).contains(&t) {
            delivered[1] = 0.0;
        }
        (cmd, delivered, Vector2::zeros())
    });
    let f = d.fault().expect("declared");
    assert_eq!(f.rotor, 0);
    assert!(f.t <= 0.1 + 0.01 + 0.03 + 0.005, "declared at {}", f.t);
    assert!(d.withdrawn().is_empty(), "{:?}", d.withdrawn());
    // Confirmed once rotor 0 explains the residual again, `respond_after_s` (0.1 s) after it
    // first did.
    let c = d.confirmed().expect("confirmed");
    assert!((0.2..=0.215).contains(&c), "confirmed at {c}");
}

mod declared;
mod judge;
mod split;

/// Rotor 2 lost at 0.1 s, as in [`fly`], with the ground near until `lifted` (s): the steps
/// there name nothing, and the first ones after it name the rotor.
fn lost_near_ground(lifted: f64) -> Option<RotorFault> {
    fly_lifted(Some(2), 0.0, lifted)
}

#[test]
fn nothing_is_named_while_the_ground_may_be_touching_the_airframe() {
    assert!(lost_near_ground(1.0).is_none());
    let f = lost_near_ground(0.2).expect("named once off the ground");
    assert_eq!(f.rotor, 2);
    assert!(f.t >= 0.2 && f.t <= 0.2 + 0.03 + 0.005, "at {}", f.t);
    // The same flight never near the ground names it as soon as ever.
    let free = lost_near_ground(0.0).expect("named");
    assert!(free.t < 0.2, "at {}", free.t);
}
