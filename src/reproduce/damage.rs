//! The broken-propeller studies: the pole damage envelope and the motor failures, with the fault
//! response off, answered at once, or confirmed on the reaction path, and what the last costs
//! with damage off; the wall damage envelope, as shipped and with the flight computer told.

use super::{Options, Study, load, study, study_with_vehicle};
use crate::config::Scenario;

/// The broken-propeller studies.
pub struct Damage {
    /// `envelope_cf_pole_damage.toml` (the same runs as the pole envelope, damage on).
    pub envelope: Study,
    /// `cf_motor_failure.toml`: M1 fails in hover at 1 m.
    pub motor_failure: Study,
    /// The envelope with damage, the fault detected but not responded to.
    pub envelope_no_response: Study,
    /// The motor failures, the fault detected but not responded to.
    pub motor_failure_no_response: Study,
    /// The motor failures with the fault named, and answered, at once
    /// ([`fault_named_at_once`]).
    pub motor_failure_at_once: Study,
    /// The envelope with damage, a declaration on the reaction path answered at once
    /// ([`reaction_confirms`]).
    pub envelope_confirming: Study,
    /// What that costs with damage off: the Crazyflie's pole and wall envelopes (on board)
    /// flown with it.
    pub off_confirming: [Study; 2],
    /// The envelope with damage, the flight computer told of the first break as it happens
    /// (the scenario's `fault_oracle`): the response apart from detection.
    pub envelope_oracle: Study,
    /// The envelope with damage, told of the first break [`ORACLE_DELAYS_S`] after it (the
    /// scenario's `fault_oracle_delay_s`): how fast a detector must answer.
    pub envelope_oracle_delayed: Vec<(f64, Study)>,
    /// The motor failures, told of the failure as it happens.
    pub motor_failure_oracle: Study,
    /// `envelope_cf_wall_damage.toml` (the same runs as the wall envelope, damage on).
    pub wall: Study,
    /// The wall envelope with damage, the flight computer told of the first break as it happens.
    pub wall_oracle: Study,
    /// The vehicle's parameters (damage on).
    pub params: fcr_sim::VehicleParams,
    /// `cf_motor_failure.toml` itself (the failure, the height, the stack's fault settings).
    pub failure: Scenario,
}

/// Fly the broken-propeller studies.
pub(super) fn studies(o: &Options) -> Result<Damage, String> {
    Ok(Damage {
        envelope: study(
            o,
            "envelope_cf_pole_damage.toml",
            "damage/envelope_pole",
            None,
            Some("onboard"),
            40,
        )?,
        motor_failure: study(
            o,
            "cf_motor_failure.toml",
            "damage/motor_failure",
            None,
            None,
            10,
        )?,
        envelope_no_response: study_with_vehicle(
            o,
            "envelope_cf_pole_damage.toml",
            "damage/envelope_pole_no_response",
            (None, Some("onboard")),
            40,
            no_fault_response,
        )?,
        motor_failure_no_response: study_with_vehicle(
            o,
            "cf_motor_failure.toml",
            "damage/motor_failure_no_response",
            (None, None),
            10,
            no_fault_response,
        )?,
        motor_failure_at_once: study_with_vehicle(
            o,
            "cf_motor_failure.toml",
            "damage/motor_failure_at_once",
            (None, None),
            10,
            fault_named_at_once,
        )?,
        envelope_confirming: study_with_vehicle(
            o,
            "envelope_cf_pole_damage.toml",
            "damage/envelope_pole_reaction_confirm",
            (None, Some("onboard")),
            40,
            reaction_confirms,
        )?,
        off_confirming: {
            let [(pole, pole_dir), (wall, wall_dir)] = OFF_CONFIRMING;
            let on_board = (None, Some("onboard"));
            [
                study_with_vehicle(o, pole, pole_dir, on_board, 40, reaction_confirms)?,
                study_with_vehicle(o, wall, wall_dir, on_board, 40, reaction_confirms)?,
            ]
        },
        envelope_oracle: oracle_study(
            o,
            "envelope_cf_pole_damage.toml",
            "damage/envelope_pole_oracle",
            Some("onboard"),
            40,
            0.0,
        )?,
        envelope_oracle_delayed: ORACLE_DELAYS_S
            .iter()
            .map(|&d| {
                let dir = format!("damage/envelope_pole_oracle_{:.0}ms", d * 1e3);
                let study = oracle_study(
                    o,
                    "envelope_cf_pole_damage.toml",
                    &dir,
                    Some("onboard"),
                    40,
                    d,
                );
                study.map(|s| (d, s))
            })
            .collect::<Result<_, _>>()?,
        motor_failure_oracle: oracle_study(
            o,
            "cf_motor_failure.toml",
            "damage/motor_failure_oracle",
            None,
            10,
            0.0,
        )?,
        wall: study(o, WALL, "damage/envelope_wall", None, Some("onboard"), 40)?,
        wall_oracle: oracle_study(
            o,
            WALL,
            "damage/envelope_wall_oracle",
            Some("onboard"),
            40,
            0.0,
        )?,
        params: load(o, "envelope_cf_pole_damage.toml")?.vehicle.params,
        failure: load(o, "cf_motor_failure.toml")?,
    })
}

/// The wall envelope with damage on.
const WALL: &str = "envelope_cf_wall_damage.toml";

/// The delays of the oracle's answer after the break that the results page flies: up to the
/// Crazyflie's `respond_after_s` (0.15 s), when its detector answers after an impact.
pub const ORACLE_DELAYS_S: [f64; 4] = [0.025, 0.05, 0.1, 0.15];

/// Sweep `file` with the flight computer told of a lost rotor `delay_s` after it is lost
/// (`fault_oracle = true`, `fault_oracle_delay_s`), the detector's data path overridden by
/// `data`.
fn oracle_study(
    o: &Options,
    file: &str,
    dir: &str,
    data: Option<&str>,
    quick_runs: u64,
    delay_s: f64,
) -> Result<Study, String> {
    let mut sc = load(o, file)?;
    crate::config::override_detector(&mut sc, None, data)?;
    sc.fault_oracle = true;
    sc.fault_oracle_delay_s = delay_s;
    super::run_study(o, sc, file, dir, quick_runs)
}

/// The vehicle file with the flight computer's response to a rotor fault off (detection only).
fn no_fault_response(t: &mut toml::Table) -> Result<(), String> {
    t.get_mut("controller")
        .and_then(|c| c.get_mut("fault"))
        .and_then(|f| f.as_table_mut())
        .ok_or("the Crazyflie vehicle file has no [controller.fault]")?
        .insert("respond".into(), toml::Value::Boolean(false));
    Ok(())
}

/// The vehicle file with a declaration on the fault detector's reaction path answered at once
/// (`[controller.fault] reaction.confirm = true`).
fn reaction_confirms(t: &mut toml::Table) -> Result<(), String> {
    t.get_mut("controller")
        .and_then(|c| c.get_mut("fault"))
        .and_then(|f| f.get_mut("reaction"))
        .and_then(|r| r.as_table_mut())
        .ok_or("the Crazyflie vehicle file has no [controller.fault] reaction path")?
        .insert("confirm".into(), toml::Value::Boolean(true));
    Ok(())
}

/// The damage-off envelopes flown with [`reaction_confirms`]: (scenario, results directory),
/// each compared with the on-board envelope of [`super::ENVELOPE`] from the same file.
pub const OFF_CONFIRMING: [(&str, &str); 2] = [
    (
        "envelope_cf_pole.toml",
        "damage/envelope_pole_off_reaction_confirm",
    ),
    (
        "envelope_cf_wall.toml",
        "damage/envelope_wall_off_reaction_confirm",
    ),
];

/// The window (in rate-loop steps) of the fault detector that names a fault at once.
pub const AT_ONCE_WINDOW_STEPS: f64 = 2.0;

/// The vehicle file with a fault detector that names a fault as soon as it can and responds at
/// once: a window of [`AT_ONCE_WINDOW_STEPS`] rate-loop steps, no persistence, no
/// confirmation (and no quiet or reaction path). What the response could do if detection cost nothing.
fn fault_named_at_once(t: &mut toml::Table) -> Result<(), String> {
    let c = t
        .get_mut("controller")
        .and_then(|c| c.as_table_mut())
        .ok_or("the Crazyflie vehicle file has no [controller]")?;
    let rate_hz = c
        .get("rates")
        .and_then(|r| r.get("rate_hz"))
        .and_then(toml::Value::as_float)
        .ok_or("the Crazyflie vehicle file has no controller.rates.rate_hz")?;
    let f = c
        .get_mut("fault")
        .and_then(|f| f.as_table_mut())
        .ok_or("the Crazyflie vehicle file has no [controller.fault]")?;
    for (k, v) in [
        ("window_s", AT_ONCE_WINDOW_STEPS / rate_hz),
        ("persistence_s", 0.0),
        ("respond_after_s", 0.0),
    ] {
        f.insert(k.into(), toml::Value::Float(v));
    }
    // Nothing to wait for: no quiet or reaction path either.
    f.remove("quiet");
    f.remove("reaction");
    Ok(())
}
