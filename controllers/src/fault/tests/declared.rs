//! When a declared rotor is kept and when it is withdrawn: steps showing more missing than
//! it gives, failing steps in a row, steps asking it for too little, and the hold's expiry.

use super::judge::judged;
use super::*;

#[test]
fn more_missing_than_the_declared_rotor_gives_withdraws_it_only_under_a_push() {
    // Rotor 0 declared on the reaction path (20 ms of steps explaining the residual, no
    // motor's reaction), then one step points at it with 1.6 times its signature missing. With
    // the accelerometer feeling no push that step says nothing of the rotor (it does not show
    // it delivering); with a push as large as a contact's, a contact can give that torque, and
    // such steps withdraw the declaration as any that do not explain the residual (three in a
    // row, 4 ms).
    let run = |push: f64| {
        let mut af = airframe();
        af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
        let mut d = FaultDetector::new(confirming_cfg(false), &af);
        let hover = af.mass * 9.81 / 4.0;
        d.touch.as_mut().expect("quiet path").modelled = Some(9.81);
        for k in 0..18 {
            let t = k as f64 * 0.002;
            for ts in [t - 0.001, t] {
                d.on_accel(ts, &Vector3::new(push, 0.0, 9.81));
            }
            let fit = if k >= 15 { (1.6, 1.0) } else { (1.0, 1.0) };
            d.judge(
                t,
                &[Some(fit), None, None, None],
                &[k < 15, false, false, false],
                &[hover; 4],
            );
            if k == 14 {
                assert_eq!(d.fault().map(|f| f.rotor), Some(0), "declared by then");
            }
        }
        d
    };
    assert_eq!(run(0.0).fault().map(|f| f.rotor), Some(0));
    let pushed = run(4.0);
    assert!(pushed.fault().is_none());
    assert_eq!(pushed.withdrawn().len(), 1);
}

#[test]
fn a_declared_rotor_outlasts_one_step_that_does_not_explain_the_residual() {
    // Rotor 0 declared on the reaction path (steps 0-10), then steps off it (the residual
    // 90 deg away), then explaining again: one or two steps leave the declaration, three
    // (4 ms from the first to the last) withdraw it.
    let run = |off: &'static [usize]| {
        judged(
            20,
            move |k| {
                let cos = if off.contains(&k) { 0.0 } else { 1.0 };
                [Some((1.0, cos)), None, None, None]
            },
            move |k| [!off.contains(&k), false, false, false],
        )
    };
    let one = run(&[12]);
    assert_eq!(one.fault().map(|f| (f.rotor, f.t)), Some((0, 0.02)));
    assert!(one.withdrawn().is_empty());
    let two = run(&[12, 13]);
    assert_eq!(two.fault().map(|f| (f.rotor, f.t)), Some((0, 0.02)));
    assert!(two.withdrawn().is_empty());
    let three = run(&[12, 13, 14]);
    assert_eq!(three.withdrawn().len(), 1);
    assert_ne!(three.fault().map(|f| f.t), Some(0.02));
}

/// Hover on the detector's own model (no rotor spin): rotor 0 delivers nothing from 0.1 s to
/// `back` and its command from then on, commanded `asked` of its hover share from `back` on.
/// The detector after `seconds`.
fn lost_then_back(back: f64, asked: f64, seconds: f64) -> FaultDetector {
    let af = airframe();
    let mut d = FaultDetector::new(cfg(), &af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::zeros();
    let dt = 0.002;
    for k in 0..(seconds / dt).round() as usize {
        let t = k as f64 * dt;
        let mut cmd = [hover; 4];
        if t >= back {
            cmd[0] = asked * hover;
        }
        d.update(t, &omega, &cmd);
        let mut delivered = cmd;
        if (0.1..back).contains(&t) {
            delivered[0] = 0.0;
        }
        let tau = rotor_torque(&af, &delivered);
        omega.x += tau.x / af.inertia_diag.x * dt;
        omega.y += tau.y / af.inertia_diag.y * dt;
    }
    d
}

#[test]
fn a_declared_rotor_is_withdrawn_only_by_steps_that_ask_it_for_its_hover_share() {
    // Declared (the window and the 30 ms persistence after 0.1 s), then delivering again from
    // 0.15 s: asked for its hover thrust, its steps show it delivering and withdraw it; asked
    // for 70 % of it (over the naming floor of 50 %, under the withdrawal's 100 %), they say
    // nothing of it, and the declaration stands until twice the confirmation hold (0.1 s here)
    // has passed unconfirmed since the rotor first explained the residual.
    let asked_hover = lost_then_back(0.15, 1.0, 0.2);
    assert!(asked_hover.fault().is_none());
    assert_eq!(asked_hover.withdrawn().first().map(|f| f.rotor), Some(0));
    let asked_less = lost_then_back(0.15, 0.7, 0.2);
    assert_eq!(asked_less.fault().map(|f| f.rotor), Some(0));
    assert!(asked_less.confirmed().is_none());
    let expired = lost_then_back(0.15, 0.7, 0.4);
    assert!(expired.fault().is_none() && expired.confirmed().is_none());
    assert_eq!(expired.withdrawn().len(), 1);
}
