//! The damage part of a sweep's summary: broken propellers, the fault detector's naming of
//! them, and the landings after (from the damage columns of `runs.csv`).

use serde::Serialize;

use super::{Rate, wilson};
use crate::sweep::output::Row;

/// How late after the break a fault may be named and still count as in time (s): the fault
/// detector's goal.
pub const NAMED_WITHIN_S: f64 = 0.1;

/// Propellers a run broke.
pub fn broken_count(x: &Row) -> usize {
    x.num("rotors_broken").map_or(0, |n| n as usize)
}

/// Of those, the ones broken on the ground (in the crash or the landing after the impact).
pub fn broken_on_ground(x: &Row) -> usize {
    x.num("rotors_broken_on_ground").map_or(0, |n| n as usize)
}

/// Whether a run broke a propeller (or failed a motor).
pub fn broke(x: &Row) -> bool {
    broken_count(x) > 0
}

/// Whether a run lost exactly one rotor before the ground, to the impact or the failure: the
/// goals' runs, where "the right rotor" is one rotor and three are left to fly on. Propellers
/// broken on the ground later (in a crash, or a landing) are what the response led to, so they
/// do not take a run out: counting every break would drop the crashes that broke a second
/// propeller on the ground and keep the landings.
pub fn broke_one(x: &Row) -> bool {
    broken_count(x).saturating_sub(broken_on_ground(x)) == 1
}

/// Whether the fault was named right within [`NAMED_WITHIN_S`] of its rotor's break.
pub fn named_fast(x: &Row) -> bool {
    x.flag("fault_correct")
        && x.num("fault_latency_s")
            .is_some_and(|l| l <= NAMED_WITHIN_S)
}

/// `summary.json`'s `damage`, for sweeps with damage or a motor failure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DamageSummary {
    /// Runs that broke a propeller (or failed a motor), anywhere, over all flown runs.
    pub broke: Rate,
    /// Runs that lost exactly one rotor before the ground (`rotors_broken -
    /// rotors_broken_on_ground == 1`): the impact's or the failure's, not the crash's.
    pub lost_one: usize,
    /// Of `lost_one`: the broken rotor named right within [`NAMED_WITHIN_S`] of its break.
    pub named_in_time: Rate,
    /// Of `lost_one`: the median time from the break to the naming of the right rotor (s;
    /// null where none was named).
    pub named_median_s: Option<f64>,
    /// Of `lost_one`: survived, with a first ground touch after the break (under the crash
    /// speed, or the run would have crashed).
    pub landed: Rate,
    /// The median speed of the first ground touch after the break over all of `lost_one` that
    /// touched the ground, crashes included (m/s; null where none did).
    pub landing_median_mps: Option<f64>,
    /// Declarations of intact rotors withdrawn before they were confirmed, over all runs.
    pub false_faults_withdrawn: usize,
    /// Runs that ended with an intact rotor declared.
    pub false_faults_at_end: usize,
}

/// The median ([`super::median`]), `None` of nothing.
fn median(v: Vec<f64>) -> Option<f64> {
    (!v.is_empty()).then(|| super::median(v))
}

/// The damage summary of the flown rows `flown`; `None` without the damage columns.
pub fn damage_summary(flown: &[&Row]) -> Option<DamageSummary> {
    // Only sweeps with damage or a motor failure have the column.
    flown.first()?.get("rotors_broken")?;
    let lost_one: Vec<&Row> = flown.iter().copied().filter(|r| broke_one(r)).collect();
    let named: Vec<f64> = lost_one
        .iter()
        .filter(|r| r.flag("fault_correct"))
        .filter_map(|r| r.num("fault_latency_s"))
        .collect();
    let in_time = lost_one.iter().filter(|r| named_fast(r)).count();
    let landings: Vec<f64> = lost_one
        .iter()
        .filter_map(|r| r.num("landing_speed_mps"))
        .collect();
    let landed = lost_one
        .iter()
        .filter(|r| r.flag("survived") && r.num("landing_speed_mps").is_some())
        .count();
    Some(DamageSummary {
        broke: wilson(flown.iter().filter(|r| broke(r)).count(), flown.len()),
        lost_one: lost_one.len(),
        named_in_time: wilson(in_time, lost_one.len()),
        named_median_s: median(named),
        landed: wilson(landed, lost_one.len()),
        landing_median_mps: median(landings),
        false_faults_withdrawn: flown
            .iter()
            .filter_map(|r| r.num("false_faults_withdrawn"))
            .sum::<f64>() as usize,
        false_faults_at_end: flown
            .iter()
            .filter(|r| r.get("fault_correct") == Some("false"))
            .count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(
        broken: &str,
        on_ground: &str,
        fault: (&str, &str),
        survived: bool,
        landing: &str,
    ) -> Row {
        Row::from_pairs(&[
            ("survived", survived.to_string()),
            ("rotors_broken", broken.into()),
            ("rotors_broken_on_ground", on_ground.into()),
            ("fault_correct", fault.0.into()),
            ("fault_latency_s", fault.1.into()),
            ("landing_speed_mps", landing.into()),
            ("false_faults_withdrawn", "1".into()),
        ])
    }

    #[test]
    fn the_damage_summary_counts_runs_that_lost_one_rotor_before_the_ground() {
        let rows = [
            // Lost one, named in time, landed softly.
            row("1", "0", ("true", "0.05"), true, "0.8"),
            // Lost one and another on the ground: named late, crashed.
            row("2", "1", ("true", "0.2"), false, "2.5"),
            // Lost two before the ground: not counted among those that lost one.
            row("2", "0", ("true", "0.03"), false, "3.0"),
            // Nothing broke, an intact rotor left declared.
            row("0", "0", ("false", ""), true, ""),
        ];
        let flown: Vec<&Row> = rows.iter().collect();
        let d = damage_summary(&flown).expect("damage columns");
        assert_eq!((d.broke.k, d.broke.n), (3, 4));
        assert_eq!(d.lost_one, 2);
        assert_eq!((d.named_in_time.k, d.named_in_time.n), (1, 2));
        assert_eq!((d.landed.k, d.landed.n), (1, 2));
        assert_eq!(d.named_median_s, Some(0.2));
        assert_eq!(d.landing_median_mps, Some(2.5));
        assert_eq!((d.false_faults_withdrawn, d.false_faults_at_end), (4, 1));
        // Without the damage columns there is no damage summary.
        let plain = Row::from_pairs(&[("survived", "true".into())]);
        assert!(damage_summary(&[&plain]).is_none());
    }
}
