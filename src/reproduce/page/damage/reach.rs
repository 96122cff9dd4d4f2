//! What any response could still reach after an impact broke one propeller, beside what the
//! shipped one did: the vertical motion upright at once, and a tilt loop through the motors'
//! lag from where the vehicle left the pole ([`crate::reach`]).

use super::{fmt, landed_below};
use crate::reach::slowest_touchdown;
use crate::reproduce::page::{median_of, pct};
use crate::sweep::output::Row;
use crate::sweep::stats::{Rate, wilson};

/// How many of the runs whose impact broke one propeller any response could still have landed below
/// the crash speed: from the state at the break, and when the response began, with the vehicle
/// upright at once and the remaining rotors' thrust, two of them (what holds the vehicle at
/// hover on the rotors left) or all three at their limit (no attitude holds that; a bound).
pub(super) fn reach_paragraph(
    one: &[&Row],
    p: &fcr_sim::params::VehicleParams,
    landed_one: Rate,
) -> String {
    let g = fcr_sim::GRAVITY;
    let limit = p.crash.ground_speed_mps;
    let lift = |n: f64| n * p.motor.thrust_max_n / p.body.mass_kg - g;
    let (a2, a3) = (lift(2.0), lift(3.0));
    // The ground is touched when the underside reaches it.
    let under = p.body.half_extents_m[2];
    let reachable = |at: &str, a: f64| {
        let states: Vec<(f64, f64)> = one
            .iter()
            .filter_map(|x| {
                Some((
                    x.num(&format!("{at}_height_m"))? - under,
                    x.num(&format!("{at}_vz_mps"))?,
                ))
            })
            .collect();
        let k = states
            .iter()
            .filter(|(h, vz)| slowest_touchdown(*h, *vz, a) < limit)
            .count();
        (k, states.len())
    };
    let (b2, nb) = reachable("break", a2);
    let (b3, _) = reachable("break", a3);
    let (r2, nr) = reachable("response", a2);
    let (r3, _) = reachable("response", a3);
    let median_at = |col: &str| fmt(median_of(one.iter().copied(), col), 2);
    // Landed, by the tilt when the response began (bins of 30 degrees).
    let by_tilt: Vec<String> = [(0.0, 30.0), (30.0, 60.0), (60.0, 90.0), (90.0, 180.1)]
        .iter()
        .map(|&(lo, hi)| {
            let bin: Vec<&&Row> = one
                .iter()
                .filter(|x| {
                    x.num("response_tilt_deg")
                        .is_some_and(|t| t >= lo && t < hi)
                })
                .collect();
            let k = bin.iter().filter(|x| landed_below(x, limit)).count();
            format!("{lo:.0}-{:.0}°: {k} of {}", hi.min(180.0), bin.len())
        })
        .collect();
    let abs_yaw: Vec<f64> = one
        .iter()
        .filter_map(|x| x.num("response_yaw_rate_radps").map(f64::abs))
        .collect();
    let tilt_loop = tilt_loop_sentence(one, p);
    format!(
        "\nWhat any response could still reach: upright at once, with the thrust of the two rotors that hold the vehicle at hover on the rotors left (2 x {} N: {:.2} m/s² up beyond gravity) or of all three at their limit ({:.2} m/s²; no attitude holds that, so a bound), the slowest first touch of the ground from the center of mass's height (less the body's {} m half height) and vertical speed. At the break (a median of {} m up, {} m/s vertical): {b2} of {nb} runs whose impact broke one propeller could land below {limit} m/s with two rotors' thrust, {b3} with three's. When the response began (a median of {} m up, {} m/s; {nr} runs answered): {r2} with two, {r3} with three; {} landed. Landed, by the body's tilt from the vertical when the response began, {}; the body yaw rate then was {} rad/s at the median. {tilt_loop}\n",
        p.motor.thrust_max_n,
        a2,
        a3,
        under,
        median_at("break_height_m"),
        median_at("break_vz_mps"),
        median_at("response_height_m"),
        median_at("response_vz_mps"),
        pct(&landed_one),
        by_tilt.join(", "),
        fmt(crate::sweep::stats::median(abs_yaw), 1),
    )
}

/// From the state when the vehicle left the pole after the break (`free_*`), how many of the
/// runs whose impact broke one propeller a tilt loop could land below the crash speed
/// ([`crate::reach::touchdowns`]): the torque of one rotor's whole thrust range at the shortest
/// arm about the larger roll/pitch inertia, through the motors' lag, and two rotors' thrust.
fn tilt_loop_sentence(one: &[&Row], p: &fcr_sim::params::VehicleParams) -> String {
    let limit = p.crash.ground_speed_mps;
    let (plant, _) = crate::reach::plants(p);
    let arm = crate::reach::shortest_arm(p);
    // Each run with its touchdowns on two rotors' thrust and on three's.
    let starts: Vec<(&Row, (f64, f64))> = one
        .iter()
        .filter_map(|x| {
            let f = crate::reach::FreeState {
                t_s: 0.0,
                height_m: x.num("free_height_m")?,
                vz_mps: x.num("free_vz_mps")?,
                tilt_deg: x.num("free_tilt_deg")?,
                tilt_rate_radps: x.num("free_tilt_rate_radps")?,
            };
            Some((*x, crate::reach::touchdowns(&f, p)))
        })
        .collect();
    let reach: Vec<bool> = starts.iter().map(|(_, (two, _))| *two < limit).collect();
    let could = reach.iter().filter(|&&r| r).count();
    let could_three = starts
        .iter()
        .filter(|(_, (_, three))| *three < limit)
        .count();
    // Of those it could land, how many the shipped response did.
    let did = starts
        .iter()
        .zip(&reach)
        .filter(|((x, ..), r)| **r && landed_below(x, limit))
        .count();
    let median = |col: &str, digits: usize| fmt(median_of(one.iter().copied(), col), digits);
    format!(
        "From where the vehicle left the pole after the break (`free_*`: {} runs; a median of {} m up, {} m/s vertical, {}° of tilt, tipping at {} rad/s), a tilt loop on one axis with the torque of a rotor's whole thrust range at the {:.3} m arm ({:.0} rad/s²), which reaches the airframe through the motors' {:.0} ms lag, and two rotors' thrust along the body axis while it points above the horizon, could land {} below {limit} m/s, with the best of {} pairs of gains for each run (`src/reach.rs`); the response landed {did} of those. Not a bound: a loop that knows the lag can do better, but two rotors torque about one body axis only and their difference takes from their thrust. With all three rotors' thrust (which no attitude holds on them) the same loop could land {}.",
        starts.len(),
        median("free_height_m", 2),
        median("free_vz_mps", 2),
        median("free_tilt_deg", 0),
        median("free_tilt_rate_radps", 1),
        arm,
        plant.alpha,
        1e3 * plant.tau,
        pct(&wilson(could, starts.len())),
        crate::reach::GAIN_KP.len() * crate::reach::GAIN_KD.len(),
        pct(&wilson(could_three, starts.len())),
    )
}
