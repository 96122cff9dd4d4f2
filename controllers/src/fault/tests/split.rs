//! The split of the residual between a rotor gone and a neighbour stalled by the same touch,
//! in a tumble on the detector's own model.

use super::*;

/// A tumble (20 rad/s about x, 10 about y) on the Crazyflie's rotor momentum: from 0.1 s
/// rotor `lost` delivers nothing (its thrust and its spin gone), and its neighbour `stalled`
/// is held at `(1 - short)` of its thrust (its spin at the square root of that) by an obstacle
/// its motor pushes against: the motor's torque `I_p Δω / τ` yaws the airframe against that
/// propeller's spin. With `lost_driven` the lost rotor's motor drives its propeller back too
/// (a propeller held still, not gone). The first declaration.
fn lost_beside_a_stalled(
    lost: usize,
    stalled: usize,
    short: f64,
    lost_driven: bool,
) -> Option<RotorFault> {
    let mut af = airframe();
    af.rotor_momentum_per_sqrt_thrust = MOMENTUM;
    let mut d = FaultDetector::new(reaction_cfg(false), &af);
    let hover = af.mass * 9.81 / 4.0;
    let mut omega = Vector3::new(20.0, 10.0, 0.0);
    let dt = 0.002;
    let cmd = [hover * 1.5; 4];
    let mut first = None;
    for n in 0..150 {
        let t = n as f64 * dt;
        d.update(t, &omega, &cmd);
        first = first.or(d.fault());
        let mut delivered = cmd;
        let mut motors = 0.0;
        if t >= 0.1 {
            delivered[lost] = 0.0;
            delivered[stalled] = (1.0 - short) * cmd[stalled];
            let drive =
                |i: usize, d: &[f64; 4]| MOMENTUM * (cmd[i].sqrt() - d[i].sqrt()) / af.motor_tau;
            motors -= af.rotor_spin[stalled] * drive(stalled, &delivered);
            if lost_driven {
                motors -= af.rotor_spin[lost] * drive(lost, &delivered);
            }
        }
        let rotors = rotor_torque(&af, &delivered);
        let yaw: f64 = (0..4)
            .map(|i| -af.rotor_spin[i] * af.yaw_moment_per_thrust * delivered[i])
            .sum::<f64>()
            + motors;
        euler_step(&af, &mut omega, rotors.push(yaw), &delivered, MOMENTUM, dt);
    }
    first
}

/// Each case `(lost, stalled, short)` of [`lost_beside_a_stalled`] names the lost rotor within
/// the residual's window and the reaction path's 20 ms; with `driven`, the same case with the
/// lost rotor's propeller held still (its motor driving it back) names nothing on that path.
fn named_beside_a_stalled(cases: &[(usize, usize, f64)], driven: bool) {
    for &(lost, stalled, short) in cases {
        let f = lost_beside_a_stalled(lost, stalled, short, false).expect("named");
        assert_eq!(f.rotor, lost, "{lost} beside {stalled} ({short})");
        assert!(
            f.t <= 0.1 + 0.01 + 0.02 + 0.006,
            "{lost} beside {stalled} ({short}): named at {}",
            f.t
        );
        assert!(
            !driven
                || lost_beside_a_stalled(lost, stalled, short, true)
                    .is_none_or(|f| f.t >= 0.1 + 0.06),
            "{lost} beside {stalled} ({short}): a stalled propeller named on the reaction path"
        );
    }
}

#[test]
fn a_blade_gone_beside_a_stalled_propeller_is_named_on_the_reaction_path() {
    // Cases where, in this tumble, the neighbour's missing thrust and spin bend the residual
    // off the lost rotor's signature and shrink the loss its own fit finds under the reaction
    // path's 85 % (0.77-0.85 here): split between the lost rotor and the stalled one, the
    // residual shows the first gone, and the yaw residual the second's motor at work.
    // Its own propeller held still, not gone: its motor's reaction is there too, and the
    // split does not declare it on the reaction path (at most on the slow one).
    named_beside_a_stalled(&[(0, 1, 0.2), (0, 1, 0.4), (1, 0, 0.4), (2, 1, 0.2)], true);
}

#[test]
fn a_split_starts_a_candidate_where_the_lost_rotors_own_fit_does_not_explain() {
    // The neighbour stalled harder: its missing thrust and spin bend the residual more than
    // the naming angle off the lost rotor's signature, or shrink the loss under `min_loss`, so
    // no rotor's own fit explains it; the split (the lost rotor gone, the neighbour short, its
    // motor at work about yaw) names the lost rotor on the reaction path all the same.
    // Both propellers held still, neither gone: both motors' reactions are there, and
    // nothing is named on the reaction path.
    named_beside_a_stalled(&[(0, 1, 0.6), (0, 1, 0.8), (1, 0, 0.8), (2, 1, 0.6)], true);
}

#[test]
fn a_split_takes_the_stalled_propellers_spin_as_short_by_less_than_its_thrust() {
    // A neighbour (or the opposite rotor) stalled hard in a tumble: short by `short` of its
    // thrust, it misses only `1 - sqrt(1 - short)` of its spin, whose gyroscopic torque is as
    // large as the thrust's at 20 rad/s. Split on that model, the lost rotor is named on the
    // reaction path; taking the whole signature short by `short` named these late or named
    // the stalled one (3 beside 1 at 70 % and 80 %: at 162 and 182 ms; 2 with 0 at 90 %: 158 ms;
    // 3 beside 0 at 30 %: not at all).
    named_beside_a_stalled(&[(3, 1, 0.7), (3, 1, 0.8), (2, 0, 0.9), (3, 0, 0.3)], false);
}
