//! The judge's candidate and reaction-path streak, fed fits directly (see the parent
//! module).

use super::*;

/// A detector with the reaction path ([`reaction_cfg`]) on the Crazyflie's rotor momentum, fed
/// rate steps of 2 ms through `judge` with the fits given: `fit(k)`
/// the (loss, cosine) of each rotor at step k (`None`: inconclusive), `unloaded(k)` whether
/// each showed no motor's reaction.
pub(super) fn judged(
    steps: usize,
    fit: impl Fn(usize) -> [Option<(f64, f64)>; 4],
    unloaded: impl Fn(usize) -> [bool; 4],
) -> FaultDetector {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
    let mut d = FaultDetector::new(reaction_cfg(false), &af);
    let hover = af.mass * 9.81 / 4.0;
    for k in 0..steps {
        d.judge(k as f64 * 0.002, &fit(k), &unloaded(k), &[hover; 4]);
    }
    d
}

#[test]
fn a_rotor_named_again_after_a_withdrawal_starts_its_reaction_streak_over() {
    // Rotor 0 explains the residual with no reaction felt for 6 ms, then one step turns the
    // residual 90 deg off it (the candidate is dropped), then it explains it again from step 4
    // on: declared on the reaction path 20 ms later, not after the slow path's 60 ms.
    let off = |k: usize| k == 3;
    let d = judged(
        30,
        |k| {
            let cos = if off(k) { 0.0 } else { 1.0 };
            [Some((1.0, cos)), None, None, None]
        },
        |k| [!off(k), false, false, false],
    );
    let f = d.fault().expect("declared");
    assert_eq!(f.rotor, 0);
    assert!((f.t - (0.008 + 0.02)).abs() < 1e-9, "declared at {}", f.t);
}

#[test]
fn beyond_naming_angle_a_candidate_is_kept_only_while_no_other_rotor_explains() {
    // Rotor 0 named at step 0; from step 5 the residual lies 40 deg off it. With no other
    // rotor explaining, it is kept and declared after the 60 ms persistence.
    let c40 = 40f64.to_radians().cos();
    let fits = |other: bool| {
        move |k: usize| {
            let c0 = if k >= 5 { c40 } else { 1.0 };
            let c1 = if other && k >= 5 { 0.95 } else { 0.0 };
            [Some((1.0, c0)), Some((1.0, c1)), None, None]
        }
    };
    let d = judged(40, fits(false), |_| [false; 4]);
    assert_eq!(d.fault().map(|f| (f.rotor, f.t)), Some((0, 0.06)));
    // Where rotor 1 explains it then (within 30 deg), rotor 1 takes over from step 5 and is
    // declared 60 ms after.
    let d = judged(40, fits(true), |_| [false; 4]);
    let f = d.fault().expect("declared");
    assert_eq!(f.rotor, 1);
    assert!((f.t - (0.01 + 0.06)).abs() < 1e-9, "declared at {}", f.t);
}

#[test]
fn a_reaction_streak_runs_on_over_steps_that_say_nothing_of_its_rotor() {
    // Rotor 0 explains the residual over steps 0-5 (10 ms, the residual's window) with no
    // motor's reaction felt, then every step is inconclusive for every rotor (asked for too
    // little, say, in a tumble): declared on the reaction path's 20 ms, at a step that says
    // nothing.
    let fits = |k: usize| [(k <= 5).then_some((1.0, 1.0)), None, None, None];
    let d = judged(40, fits, |k| [k <= 5, false, false, false]);
    assert_eq!(d.fault().map(|f| f.rotor), Some(0));
    assert!((d.fault().unwrap().t - 0.02).abs() < 1e-9);
    // Its conclusive steps must span a window at least: over 8 ms (steps 0-4), the steps
    // that say nothing declare nothing.
    let short = |k: usize| [(k <= 4).then_some((1.0, 1.0)), None, None, None];
    let d = judged(40, short, |k| [k <= 4, false, false, false]);
    assert!(d.fault().is_none());
    // Not confirmed over such steps: confirmation asks for a step of its own that still
    // shows it missing once `respond_after_s` has passed.
    let d = judged(200, fits, |k| [k <= 5, false, false, false]);
    assert!(d.fault().is_some() && d.confirmed().is_none());
    // With a motor's reaction felt, time alone declares nothing: a stalled propeller spins up
    // over the steps that say nothing of it, and the slow path needs a step that still shows
    // its loss once its persistence has passed.
    let d = judged(200, fits, |_| [false; 4]);
    assert!(d.fault().is_none());
    let later = |k: usize| [(k <= 4 || k == 50).then_some((1.0, 1.0)), None, None, None];
    let d = judged(200, later, |_| [false; 4]);
    assert_eq!(d.fault().map(|f| (f.rotor, f.t)), Some((0, 0.1)));
}

#[test]
fn a_reaction_streak_holds_the_paths_loss_on_its_mean() {
    // Rotor 0 explains the residual with no motor's reaction felt at every step (`update`
    // tells the judge so for fits down to naming's loss), its loss 1.0 but 0.8 at one step
    // (under the path's 0.85, over naming's 0.7): the streak runs on through that step and
    // declares on the path's 20 ms.
    let dip = |k: usize| if k == 4 { 0.8 } else { 1.0 };
    let d = judged(
        40,
        |k| [Some((dip(k), 1.0)), None, None, None],
        |_| [true; 4],
    );
    let f = d.fault().expect("declared");
    assert_eq!(f.rotor, 0);
    assert!((f.t - 0.02).abs() < 1e-9, "declared at {}", f.t);
    // At 0.8 every step, the mean stays under the path's loss: only the slow path's 60 ms.
    let d = judged(40, |_| [Some((0.8, 1.0)), None, None, None], |_| [true; 4]);
    assert_eq!(d.fault().map(|f| (f.rotor, f.t)), Some((0, 0.06)));
}

#[test]
fn a_step_counts_towards_the_streak_down_to_namings_loss_where_no_reaction_is_felt() {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
    let d = FaultDetector::new(reaction_cfg(false), &af);
    let hover = [af.mass * 9.81 / 4.0; 4];
    // Rotor 0 fits 0.8 (under the path's 0.85, over naming's 0.7), rotor 1 0.6, rotor 3 1.0;
    // no yaw residual: a blade gone's drag torque missing (k_m T, 4e-4 N m at most here) lies
    // within the tolerance (half a stalled propeller's motor torque, 8e-4 N m).
    let fits = [Some((0.8, 1.0)), Some((0.6, 1.0)), None, Some((1.0, 1.0))];
    assert_eq!(
        d.unloaded_fits(0.85, &fits, 0.0, &hover),
        [false, false, false, true]
    );
    assert_eq!(
        d.unloaded_fits(0.7, &fits, 0.0, &hover),
        [true, false, false, true]
    );
    // A motor's reaction against rotor 0's spin (1.6e-3 N m, a stalled propeller driven back)
    // rules rotor 0 out at any loss.
    let reaction = -af.rotor_spin[0] * 1.6e-3;
    assert!(!d.unloaded_fits(0.7, &fits, reaction, &hover)[0]);
}
