//! The wall envelope with damage on, beside the pole's.

use super::{
    broke, broken_count, broken_on_ground, fmt, impact_broke_one, landed, landed_below, named_fast,
    named_right, same_index,
};
use crate::reproduce::Results;
use crate::reproduce::page::{median_of, pct};
use crate::sweep::output::Row;
use crate::sweep::stats::wilson;

/// The wall envelope with damage on: how often a propeller breaks, how fast the fault is named,
/// how many land as shipped and with the flight computer told at the break, against the same
/// runs intact; and the state the response met, beside the pole's.
pub(super) fn wall_paragraph(r: &Results) -> String {
    let d = &r.damage;
    let limit = d.params.crash.ground_speed_mps;
    let rows = &d.wall.rows;
    let one = impact_broke_one(rows);
    let pole = impact_broke_one(&d.envelope.rows);
    let in_impact = rows
        .iter()
        .filter(|x| broken_count(x) > broken_on_ground(x))
        .count();
    // The same runs told at the break (paired by index: the same seeds and approach).
    let oracle = same_index(one.iter().copied(), &d.wall_oracle.rows);
    let oracle_landed = oracle
        .iter()
        .filter(|(_, o)| landed_below(o, limit))
        .count();
    let right = named_right(&one);
    let fast = one.iter().filter(|x| named_fast(x)).count();
    let off = r
        .envelope
        .iter()
        .find(|e| e.0 == "Crazyflie" && e.1 == "wall" && e.2 == "onboard")
        .map(|e| &e.3);
    let intact = match off {
        Some(off) => {
            let same = same_index(one.iter().copied(), &off.rows);
            let survived = same.iter().filter(|(_, o)| o.flag("survived")).count();
            format!(
                "the intact Crazyflie survived {} of them (the runs of `envelope_cf_wall.toml` with the same indexes)",
                pct(&wilson(survived, same.len()))
            )
        }
        None => "the wall envelope without damage was not flown".into(),
    };
    let at = |v: &[&Row], col: &str, digits: usize| fmt(median_of(v.iter().copied(), col), digits);
    let lost: Vec<&Row> = one
        .iter()
        .copied()
        .filter(|x| !x.flag("survived"))
        .collect();
    format!(
        "\nThe wall (`envelope_cf_wall_damage.toml`: the runs of `envelope_cf_wall.toml`, the same seeds, with the consistency detector on board, damage and response as above): {} of {} runs broke a propeller, {in_impact} of them in the impact, {} exactly one there. Of those {}, the fault was named right in {}, within 100 ms of the break in {} ({} ms at the median); {} landed below the crash speed, {} with the flight computer told at the break (`damage/envelope_wall_oracle`, the same runs by index); {intact}. After a wall impact the response began a median {} m up, at {} m/s vertical and {}° of tilt (the pole's: {} m, {} m/s, {}°), the contact after the break lasted {} ms at the median (the pole's: {} ms), and the runs that did not survive first touched the ground at a median of {} m/s.\n",
        rows.iter().filter(|x| broke(x)).count(),
        rows.len(),
        one.len(),
        one.len(),
        pct(&wilson(right.len(), one.len())),
        pct(&wilson(fast, one.len())),
        fmt(1e3 * median_of(right.iter().copied(), "fault_latency_s"), 0),
        pct(&landed(one.iter().copied(), limit)),
        pct(&wilson(oracle_landed, oracle.len())),
        at(&one, "response_height_m", 2),
        at(&one, "response_vz_mps", 2),
        at(&one, "response_tilt_deg", 0),
        at(&pole, "response_height_m", 2),
        at(&pole, "response_vz_mps", 2),
        at(&pole, "response_tilt_deg", 0),
        fmt(1e3 * median_of(one.iter().copied(), "break_contact_s"), 0),
        fmt(1e3 * median_of(pole.iter().copied(), "break_contact_s"), 0),
        at(&lost, "landing_speed_mps", 2),
    )
}
