//! The results page's broken-propeller section and goals.

use std::fmt::Write as _;

mod reach;
mod wall;

use super::{median_of, pct};
use crate::print::fixed as fmt;
use crate::reproduce::Results;
use crate::sweep::output::Row;
use crate::sweep::stats::{
    NAMED_WITHIN_S, Rate, broke, broke_one, broken_count, broken_on_ground, named_fast, wilson,
};
use statrs::statistics::{Data, OrderStatistics};

/// The runs whose impact broke one propeller in `rows` (see [`broke_one`]).
fn impact_broke_one(rows: &[Row]) -> Vec<&Row> {
    rows.iter().filter(|x| broke_one(x)).collect()
}

/// Those of `rows` whose fault was named right (at any time).
fn named_right<'a>(rows: &[&'a Row]) -> Vec<&'a Row> {
    rows.iter()
        .copied()
        .filter(|x| x.flag("fault_correct"))
        .collect()
}

/// Whether a run survived and first touched the ground after the break under `limit` (m/s).
fn landed_below(x: &Row, limit: f64) -> bool {
    x.flag("survived") && x.num("landing_speed_mps").is_some_and(|v| v < limit)
}

/// The runs that survived and first touched the ground after the break under `limit` (m/s).
fn landed<'a>(rows: impl IntoIterator<Item = &'a Row>, limit: f64) -> Rate {
    let (mut k, mut n) = (0, 0);
    for x in rows {
        n += 1;
        k += usize::from(landed_below(x, limit));
    }
    wilson(k, n)
}

/// What the broken-propeller studies measured for the goals: (breaks named right within
/// 100 ms, of the runs whose impact broke one propeller; motor failures landed below the crash speed;
/// runs whose impact broke one propeller landed below it).
pub(super) fn damage_figures(r: &Results) -> (Rate, Rate, Rate) {
    let limit = r.damage.params.crash.ground_speed_mps;
    let broken: Vec<&Row> = r
        .damage
        .envelope
        .rows
        .iter()
        .filter(|x| broke_one(x))
        .collect();
    (
        wilson(
            broken.iter().filter(|x| named_fast(x)).count(),
            broken.len(),
        ),
        landed(&r.damage.motor_failure.rows, limit),
        landed(broken.iter().copied(), limit),
    )
}

/// Each of `rows` with the row of `other` that has its `index` (the same seed and sampled
/// values in a sweep of the same scenario), where there is one.
fn same_index<'a>(
    rows: impl Iterator<Item = &'a Row>,
    other: &'a [Row],
) -> Vec<(&'a Row, &'a Row)> {
    let by_index: std::collections::HashMap<&str, &Row> = other
        .iter()
        .filter_map(|x| Some((x.get("index")?, x)))
        .collect();
    rows.filter_map(|x| Some((x, *by_index.get(x.get("index")?)?)))
        .collect()
}

/// Rate as a table cell, `-` without trials.
fn cell(x: Rate) -> String {
    if x.n == 0 { "-".into() } else { pct(&x) }
}

/// The 0.5 m/s bin of a run's measured impact speed (bin `b` holds `[0.5 b, 0.5 b + 0.5)`).
fn speed_bin(x: &Row) -> Option<i64> {
    x.num("impact_speed_mps").map(|v| (v / 0.5).floor() as i64)
}

/// Median, smallest and largest of a column, to two decimals.
fn spread(rows: &[Row], col: &str) -> (String, String, String) {
    let v: Vec<f64> = rows.iter().filter_map(|x| x.num(col)).collect();
    (
        fmt(median_of(rows, col), 2),
        fmt(v.iter().copied().fold(f64::NAN, f64::min), 2),
        fmt(v.iter().copied().fold(f64::NAN, f64::max), 2),
    )
}

/// Broken propellers: the pole envelope with damage off and on, by impact speed, and motor
/// failures in hover.
pub(super) fn damage_section(r: &Results) -> String {
    let d = &r.damage;
    let p = &d.params;
    let limit = p.crash.ground_speed_mps;
    let fault = d.failure.vehicle.stack.fault;
    let confirm_s = fault.map_or(f64::NAN, |f| f.respond_after_s);
    let off = r
        .envelope
        .iter()
        .find(|e| e.0 == "Crazyflie" && e.1 == "pole" && e.2 == "onboard")
        .map(|e| &e.3);
    let mut md = format!(
        "\n## Broken propellers\n\nThe pole envelope of the Crazyflie (`envelope_cf_pole_damage.toml`: the runs of `envelope_cf_pole.toml`, the same seeds, with the consistency detector on board) with propeller damage on: a propeller breaks where a touch of it (the pole or the ground) begins at {} m/s normal speed or faster at the contact point, and delivers {:.0} % of its thrust from then on (assumed: the vehicle file's `[damage]`). The on-board fault detector (`[controller.fault]`) names the rotor from the gyro and the rotor commands; once the fault has held {confirm_s} s (a touch can stall an intact propeller for as long), or its quiet persistence where no touch was felt (`[controller.fault.quiet]`, below), at any attitude, the flight computer gives up that rotor and yaw, {how} and descends. A landing counts below the crash speed when the run survived and its first ground touch after the break came under {limit} m/s. Bins of 0.5 m/s of the measured impact speed; damage off is the envelope above.\n\n| impact speed (m/s) | collided | survival, damage off | survival, damage on | propeller broken | fault named right (of broken) | within 100 ms | median latency (ms) | median landing speed of broken (m/s) |\n|---|---|---|---|---|---|---|---|---|\n",
        p.damage.break_normal_speed_mps,
        100.0 * p.damage.broken_thrust_fraction,
        how = match fault.and_then(|f| f.spin).map(|s| s.max_opposite_thrust_n) {
            Some(Some(_)) => {
                "holds the thrust axis on the two rotors beside it by a reduced-attitude LQR about the spin their drag torques give the airframe, with the rotor opposite it as a second input that pushes one way only, used where the LQR asks it for thrust and stopped otherwise (`[controller.fault.spin]`),"
            }
            Some(None) => {
                "holds the thrust axis on the two rotors beside it, the one opposite stopped, by a reduced-attitude LQR about the spin their drag torques give the airframe (`[controller.fault.spin]`),"
            }
            None => "holds the thrust axis on the other three",
        }
    );
    let on_rows = &d.envelope.rows;
    let survival = |v: &[&Row]| wilson(v.iter().filter(|x| x.flag("survived")).count(), v.len());
    for b in 0..=on_rows.iter().filter_map(speed_bin).max().unwrap_or(0) {
        let on: Vec<&Row> = on_rows.iter().filter(|x| speed_bin(x) == Some(b)).collect();
        if on.is_empty() {
            continue;
        }
        let off_b: Vec<&Row> = off
            .map(|s| s.rows.iter().filter(|x| speed_bin(x) == Some(b)).collect())
            .unwrap_or_default();
        let broken: Vec<&Row> = on.iter().copied().filter(|x| broke(x)).collect();
        let right = named_right(&broken);
        let fast = right.iter().filter(|x| named_fast(x)).count();
        let _ = writeln!(
            md,
            "| {:.1}-{:.1} | {} | {} | {} | {} | {} | {} | {} | {} |",
            b as f64 * 0.5,
            b as f64 * 0.5 + 0.5,
            on.len(),
            cell(survival(&off_b)),
            cell(survival(&on)),
            cell(wilson(broken.len(), on.len())),
            cell(wilson(right.len(), broken.len())),
            cell(wilson(fast, right.len())),
            fmt(1e3 * median_of(right.iter().copied(), "fault_latency_s"), 0),
            fmt(median_of(broken.iter().copied(), "landing_speed_mps"), 2),
        );
    }
    let (false_faults, withdrawn_runs, withdrawn) = false_faults(on_rows);
    let (named_one, failures_landed, one_landed) = damage_figures(r);
    let without = &d.envelope_no_response.rows;
    let broken_landed = landed(on_rows.iter().filter(|x| broke(x)), limit);
    let broken_landed_without = landed(without.iter().filter(|x| broke(x)), limit);
    let one_landed_without = landed(without.iter().filter(|x| broke_one(x)), limit);
    let one = impact_broke_one(on_rows);
    let one_right = wilson(
        one.iter().filter(|x| x.flag("fault_correct")).count(),
        one.len(),
    );
    let on_ground = |x: &&Row| broken_on_ground(x) > 0;
    let ground_runs = on_rows.iter().filter(on_ground).count();
    let ground_landed = on_rows
        .iter()
        .filter(|x| on_ground(x) && landed_below(x, limit))
        .count();
    let ground_one = one.iter().copied().filter(on_ground).count();
    let _ = write!(
        md,
        "\nFalse faults (a rotor named that did not break) with damage on: {false_faults} of {} runs at the end of the run; {withdrawn_runs} runs named an intact rotor for a while ({withdrawn} declarations, withdrawn before they were confirmed, so the flight went on unchanged). Propellers broken per run: {}; {ground_runs} runs broke one or more on the ground after the impact ({ground_landed} of them landed below the crash speed). The goals count the runs whose impact broke one propeller: there the right rotor is one rotor, and three are left to fly on. A propeller broken on the ground later, in the crash or the landing the response led to, does not take a run out of them ({ground_one} of them broke more on the ground). Of those, the fault was named right in {}, within 100 ms of the break in {}; {} landed below the crash speed with the response, {} with the fault detected but not responded to (`damage/envelope_pole_no_response`, the vehicle file's `respond = false`). Of all the runs that broke a propeller, {} landed below it with the response, {} without.\n",
        on_rows.len(),
        per_count(on_rows),
        pct(&one_right),
        pct(&named_one),
        pct(&one_landed),
        pct(&one_landed_without),
        pct(&broken_landed),
        pct(&broken_landed_without),
    );
    if let Some(f) = fault {
        md.push_str(&contact_paragraph(&one, &f));
    }
    md.push_str(&others_paragraph(&one));
    if let Some(off) = off {
        md.push_str(&intact_paragraph(&one, &off.rows, limit));
    }
    md.push_str(&reach::reach_paragraph(&one, p, one_landed));
    md.push_str(&confirming_paragraph(
        r,
        confirm_s,
        (one_landed, broken_landed),
    ));
    md.push_str(&failure_paragraph(r, failures_landed, confirm_s));
    md.push_str(&oracle_paragraph(
        r,
        &one,
        (one_landed, broken_landed),
        confirm_s,
    ));
    md.push_str(&wall::wall_paragraph(r));
    md
}

/// False faults of `rows`: the runs that end with an intact rotor declared, the runs that
/// declared one for a while, and those declarations (withdrawn before they were confirmed).
fn false_faults(rows: &[Row]) -> (usize, usize, f64) {
    let at_end = rows
        .iter()
        .filter(|x| x.get("fault_correct") == Some("false"))
        .count();
    let withdrawn_of = |x: &Row| x.num("false_faults_withdrawn").unwrap_or(0.0);
    let runs = rows.iter().filter(|x| withdrawn_of(x) > 0.0).count();
    (at_end, runs, rows.iter().map(withdrawn_of).sum())
}

/// Runs of `rows` by the propellers they broke, 1 to 4, with how many of each survived.
fn per_count(rows: &[Row]) -> String {
    (1..=4)
        .map(|k| {
            let v: Vec<&Row> = rows.iter().filter(|x| broken_count(x) == k).collect();
            format!(
                "{k} in {} ({} survived)",
                v.len(),
                v.iter().filter(|x| x.flag("survived")).count()
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// How long the contact after the break hides the lost rotor from the fault detector, and how
/// soon after its end the detector named the rotor, in the runs whose impact broke one.
fn contact_paragraph(one: &[&Row], f: &fcr_controllers::fault::FaultConfig) -> String {
    let contact: Vec<f64> = one
        .iter()
        .filter_map(|x| x.num("break_contact_s"))
        .collect();
    let n = contact.len();
    let ms = |x: f64| fmt(1e3 * x, 0);
    // The earliest a name can come once the contact has left the residual's window: the
    // window, then the reaction path's persistence (the slow path's where there is none).
    let persistence = f.reaction.map_or(f.persistence_s, |r| r.persistence_s);
    let after = f.window_s + persistence;
    let in_time = contact
        .iter()
        .filter(|&&c| c + after <= NAMED_WITHIN_S + 1e-9)
        .count();
    let mut data = Data::new(contact);
    let named_soon = one
        .iter()
        .filter(|x| {
            x.flag("fault_correct")
                && x.num("fault_latency_s")
                    .zip(x.num("break_contact_s"))
                    .is_some_and(|(l, c)| l - c <= after + 1e-9)
        })
        .count();
    format!(
        "\nThe contact hides the loss for a while. While the vehicle is on the pole the residual holds the contact's torque: a rotor can be named once the detector's {} ms window has left the contact behind and the rotor has held the reaction path's {} ms persistence, {} ms after the contact's end at the earliest. After the break, the vehicle stayed on the pole for a median of {} ms (quartiles {} and {}; 95th percentile {} ms; `break_contact_s`) in the {n} runs whose impact broke one propeller. In {} of them the contact ended early enough for a name within {} ms of the break; the detector named the right rotor within {} ms of the contact's end in {}.\n",
        ms(f.window_s),
        ms(persistence),
        ms(after),
        ms(data.median()),
        ms(data.lower_quartile()),
        ms(data.upper_quartile()),
        ms(data.percentile(95)),
        pct(&wilson(in_time, n)),
        ms(NAMED_WITHIN_S),
        ms(after),
        pct(&wilson(named_soon, n)),
    )
}

/// How fast the broken rotor is named where the impact struck another propeller too, against
/// where it struck none, in the runs whose impact broke one.
fn others_paragraph(one: &[&Row]) -> String {
    let (with, alone): (Vec<&Row>, Vec<&Row>) = one
        .iter()
        .copied()
        .partition(|x| x.num("others_struck").is_some_and(|n| n > 0.0));
    let fast = |rows: &[&Row]| wilson(rows.iter().filter(|x| named_fast(x)).count(), rows.len());
    format!(
        "
A second propeller struck is what the detector waits out. A struck propeller stays more than 70 % short of its thrust for tens of milliseconds while its motor spins it back up, so a touch that breaks one and strikes another leaves two rotors short at once; the roll and pitch residual is then explained by the pair of them, the body-z shortfall is the same whether the first is gone or only stopped, and only the yaw reaction of a motor driving its propeller back (the second's, and the first's where it is only stopped) tells the two apart. In {} of the {} runs whose impact broke one propeller another propeller touched the pole within {} ms of the break (`others_struck`); the right rotor was named within {} ms of the break in {} of those, and in {} of the {} where the impact struck no other.\n",
        with.len(),
        one.len(),
        fmt(1e3 * crate::outcome::OTHERS_STRUCK_WITHIN_S, 0),
        fmt(1e3 * NAMED_WITHIN_S, 0),
        pct(&fast(&with)),
        pct(&fast(&alone)),
        alone.len(),
    )
}

/// The response told of the lost rotor as it is lost (`fault_oracle`), and told later: what it
/// lands after an impact, against the shipped vehicle's runs whose impact broke one
/// (`shipped_one`) and its `(broke one, broke any)` landed rates (the same runs: the flights
/// are the same until the first break), by impact speed, and after the hover failure.
fn oracle_paragraph(
    r: &Results,
    shipped_one: &[&Row],
    (one_before, any_before): (Rate, Rate),
    confirm_s: f64,
) -> String {
    let d = &r.damage;
    let limit = d.params.crash.ground_speed_mps;
    let told = &d.envelope_oracle.rows;
    let shipped = &d.envelope.rows;
    let any = landed(told.iter().filter(|x| broke(x)), limit);
    let one = impact_broke_one(told);
    let one_landed = landed(one.iter().copied(), limit);
    let mut bins = Vec::new();
    for b in 0..=told.iter().filter_map(speed_bin).max().unwrap_or(0) {
        let of = |rows: &[Row]| {
            landed(
                rows.iter().filter(|x| broke(x) && speed_bin(x) == Some(b)),
                limit,
            )
        };
        let (with, without) = (of(told), of(shipped));
        if with.n > 0 {
            bins.push(format!(
                "{:.1}-{:.1} m/s: {} of {} ({} as shipped)",
                b as f64 * 0.5,
                b as f64 * 0.5 + 0.5,
                with.k,
                with.n,
                without.k
            ));
        }
    }
    let mut delayed = vec![format!("at once {}", pct(&one_landed))];
    for (delay, study) in &d.envelope_oracle_delayed {
        let rate = landed(study.rows.iter().filter(|x| broke_one(x)), limit);
        delayed.push(format!("{:.0} ms {}", delay * 1e3, pct(&rate)));
    }
    let named_latency: Vec<f64> = shipped_one
        .iter()
        .filter(|x| x.flag("fault_correct"))
        .filter_map(|x| x.num("fault_latency_s"))
        .collect();
    let named_median = format!("{:.0}", crate::sweep::stats::median(named_latency) * 1e3);
    let mf = &d.motor_failure_oracle.rows;
    let (land, land_min, land_max) = spread(mf, "landing_speed_mps");
    format!(
        "
Told of the lost rotor as it is lost (the scenario's `fault_oracle = true`: the flight computer responds at the first rate-loop step from the first break, in place of the fault detector's confirmation; the detector still runs): the response apart from detection. After an impact (`damage/envelope_pole_oracle`), {} of the runs that broke a propeller landed below the crash speed ({} as shipped; the flights are the same until the first break), {} of those whose impact broke one. Told later (`fault_oracle_delay_s`, `damage/envelope_pole_oracle_*ms`), landed of the runs whose impact broke one, by the delay from the break: {}; as shipped {}, where the detector names the broken rotor {named_median} ms after the break at the median and, after an impact, answers once the rotor has held {confirm_s} s. Landed of the runs that broke a propeller, by impact speed: {}. In the hover failure (`damage/motor_failure_oracle`): landing speed {land} m/s at the median ({land_min} to {land_max}); {} landed below {limit} m/s.\n",
        pct(&any),
        pct(&any_before),
        pct(&one_landed),
        delayed.join(", "),
        pct(&one_before),
        bins.join("; "),
        pct(&landed(mf, limit)),
    )
}

/// The reaction path's declaration answered at once (`reaction.confirm`): what it lands with
/// damage on, against the shipped vehicle's `(broke one, broke any)` landed rates, and what its
/// false answers change with damage off.
fn confirming_paragraph(
    r: &Results,
    confirm_s: f64,
    (one_before, any_before): (Rate, Rate),
) -> String {
    let d = &r.damage;
    let limit = d.params.crash.ground_speed_mps;
    let rows = &d.envelope_confirming.rows;
    let one = impact_broke_one(rows);
    let named = wilson(one.iter().filter(|x| named_fast(x)).count(), one.len());
    let one_landed = landed(one.iter().copied(), limit);
    let any_landed = landed(rows.iter().filter(|x| broke(x)), limit);
    let mut cost = Vec::new();
    for ((file, dir), study) in crate::reproduce::OFF_CONFIRMING
        .iter()
        .zip(&d.off_confirming)
    {
        // The shipped envelope flown from the same file with the detector on board.
        let shipped = crate::reproduce::ENVELOPE
            .iter()
            .find(|e| e.2 == *file && e.3 == Some("onboard"))
            .and_then(|e| {
                r.envelope
                    .iter()
                    .find(|s| s.0 == e.0 && s.1 == e.1 && s.2 == "onboard")
            })
            .map(|s| &s.3);
        let Some(shipped) = shipped else {
            cost.push(format!("`{file}`: no shipped envelope to compare with"));
            continue;
        };
        let matched = same_index(study.rows.iter(), &shipped.rows);
        let changed: Vec<&(&Row, &Row)> = matched.iter().filter(|(x, y)| x != y).collect();
        let survived = |with: bool| {
            changed
                .iter()
                .filter(|(x, y)| if with { x } else { y }.flag("survived"))
                .count()
        };
        cost.push(format!(
            "`{file}` (`{dir}`): {} of {} rows differ, {} of them survived as shipped and {} with it",
            changed.len(),
            matched.len(),
            survived(false),
            survived(true),
        ));
    }
    format!(
        "
Answering on the reaction path at once (`damage/envelope_pole_reaction_confirm`: the vehicle file's `reaction.confirm = true`, a declaration confirmed once its rotor has shown no motor's reaction for the path's persistence and the body-z specific force falls short by no more than that rotor's thrust, instead of waiting {confirm_s} s): named right within 100 ms in {} of the runs whose impact broke one propeller; {} of those landed below the crash speed ({} as shipped), and {} of all the runs that broke a propeller ({} as shipped). With damage off, a declaration that names a stalled intact propeller is then answered too: {}. The shipped vehicle keeps `confirm = false`: a declaration is answered only once it has held its {confirm_s} s, longer than a touch can stall an intact propeller.\n",
        pct(&named),
        pct(&one_landed),
        pct(&one_before),
        pct(&any_landed),
        pct(&any_before),
        cost.join("; "),
    )
}

/// The runs whose impact broke one propeller against the same runs (same seeds, the same approach) with
/// damage off, and how the ones that did not land ended.
fn intact_paragraph(one: &[&Row], off_rows: &[Row], limit: f64) -> String {
    let intact = same_index(one.iter().copied(), off_rows);
    let intact_survived: Vec<&(&Row, &Row)> = intact
        .iter()
        .filter(|(_, off)| off.flag("survived"))
        .collect();
    let both = intact_survived
        .iter()
        .filter(|(on, _)| landed_below(on, limit))
        .count();
    let landed_not_intact = intact
        .iter()
        .filter(|(on, off)| landed_below(on, limit) && !off.flag("survived"))
        .count();
    let lost: Vec<&Row> = one
        .iter()
        .copied()
        .filter(|x| !x.flag("survived"))
        .collect();
    let ground = lost
        .iter()
        .filter(|x| {
            x.get("crash_reason")
                .is_some_and(|c| c.starts_with("ground impact"))
        })
        .count();
    let speeds: Vec<f64> = lost
        .iter()
        .filter_map(|x| x.num("landing_speed_mps"))
        .collect();
    let median = median_of(lost.iter().copied(), "landing_speed_mps");
    let mut speeds = Data::new(speeds);
    let (q1, q3) = (speeds.lower_quartile(), speeds.upper_quartile());
    format!(
        "\nThe same impacts without damage (the runs of the envelope above with the same indexes, so the same seeds and the same approach): the intact Crazyflie survived {} of the {} runs whose impact broke one propeller here; {both} of those landed with the propeller broken, and {landed_not_intact} more landed that the intact vehicle did not survive (it flies on and can strike again; a broken one only descends). Of the {} runs whose impact broke one propeller and did not survive, {ground} ended in a ground impact; their first touch of the ground after the break came at a median of {} m/s (quartiles {} and {}), against the {limit} m/s limit.\n",
        pct(&wilson(intact_survived.len(), intact.len())),
        intact.len(),
        lost.len(),
        fmt(median, 2),
        fmt(q1, 2),
        fmt(q3, 2),
    )
}

/// The motor failures in hover, and what decides whether the Crazyflie lands from one: every
/// number from the scenario and the vehicle file.
/// When the vehicle file answers a hover failure, and why then.
fn when_answered(confirm_s: f64, quiet: Option<fcr_controllers::fault::QuietConfig>) -> String {
    let waited = format!(
        "A touch can stall an intact propeller for {confirm_s} s, and an answer that waits as long finds the airframe tipped far over."
    );
    match quiet {
        None => format!("{waited} The vehicle file waits for that confirmation."),
        Some(q) => format!(
            "{waited} But a touch that stalls a propeller pushes the airframe too: the spin it takes needs an impulse in the rotor plane of at least that spin over the propeller's radius, which the accelerometer feels on body x-y. Where the mean body x-y specific force over {} s stayed under that bound for {} s before the rotor first explained the residual, no contact was beginning (the mean under {} m/s² over the rotor's own steps), and the thrust fell short on body z (a contact's torque alone does not take it), the vehicle file answers after {} s (`[controller.fault.quiet]`).",
            q.touch_window_s, q.horizon_s, q.contact_mps2, q.persistence_s
        ),
    }
}

fn failure_paragraph(r: &Results, landed_rate: Rate, confirm_s: f64) -> String {
    let d = &r.damage;
    let sc = &d.failure;
    let p = &sc.vehicle.params;
    let mf = &d.motor_failure.rows;
    let Some(f) = sc.motor_failure else {
        return String::new();
    };
    let g = fcr_sim::GRAVITY;
    let h = sc.start.position.z;
    let limit = p.crash.ground_speed_mps;
    let name = |i: usize| format!("M{}", i % 4 + 1);
    let (lost, opposite) = (f.rotor, (f.rotor + 2) % 4);
    let hub = p.rotors.positions_m[opposite];
    let arm = hub[0].hypot(hub[1]);
    let j = fcr_sim::vehicle::inertia_matrix(p);
    let inertia = [j[(0, 0)], j[(1, 1)], j[(2, 2)]];
    let hover = p.hover_thrust_per_rotor();
    let impulse = hover * arm * p.motor.tau_s;
    let weight = p.body.mass_kg * g;
    let spin_accel = p.motor.yaw_moment_per_thrust_m * 2.0 * p.motor.thrust_max_n / inertia[2];
    let margin = 2.0 * p.motor.thrust_max_n / weight - 1.0;
    let lat_max = mf
        .iter()
        .filter_map(|x| x.num("fault_latency_s"))
        .fold(f64::NAN, f64::max);
    let (land, land_min, land_max) = spread(mf, "landing_speed_mps");
    let once = &d.motor_failure_at_once.rows;
    let (once_land, once_min, once_max) = spread(once, "landing_speed_mps");
    let mut md = format!(
        "\nMotor failure in hover (`cf_motor_failure.toml`: {} stops at {} s at {h} m, {} runs with the airframe yawed at random): the fault named right in {}, {} ms after the failure at the median and {} ms at most; landing speed {land} m/s at the median ({land_min} to {land_max}; {} m/s without the response, and {:.2} m/s is the free fall from {h} m); {} landed below {limit} m/s. With the fault named and answered at once (`damage/motor_failure_at_once`: the detector's window {} rate-loop steps, no persistence, no confirmation), it is named {} ms after the failure, and the landing speed is {once_land} m/s at the median ({once_min} to {once_max}); {} landed below {limit} m/s.\n",
        name(lost),
        f.at_s,
        mf.len(),
        mf.iter().filter(|x| x.flag("fault_correct")).count(),
        fmt(1e3 * median_of(mf, "fault_latency_s"), 0),
        fmt(1e3 * lat_max, 0),
        fmt(
            median_of(&d.motor_failure_no_response.rows, "landing_speed_mps"),
            2
        ),
        (2.0 * g * h).sqrt(),
        pct(&landed_rate),
        crate::reproduce::AT_ONCE_WINDOW_STEPS,
        fmt(1e3 * median_of(once, "fault_latency_s"), 0),
        pct(&landed(once, limit)),
    );
    // The rotors left spin unequally once one stops: their net angular momentum (one rotor's,
    // at hover speed) turns the tilt rate about the thrust axis at h / I.
    let rotor_h = p.rotors.momentum_per_sqrt_thrust().unwrap_or(0.0) * hover.sqrt();
    let precession = rotor_h / inertia[0];
    let once_rate = landed(once, limit);
    let _ = write!(
        md,
        "\nWhy. When {lost_n} stops, the rotor opposite it ({opp_n}) must stop too: with {lost_n} gone, {opp_n} is the only rotor that tips the airframe about the {}-{} diagonal, and only one way, towards {lost_n}. {opp_n} spins down with the motors' {:.0} ms time constant; meanwhile it tips the airframe towards {lost_n} with about {hover:.3} N x {arm:.3} m x {} s = {impulse:.1e} N m s of angular impulse, {:.0} rad/s on the {:.1e} kg m² axis. No rotor left can take that rate back ({lost_n} and {opp_n} at zero leave no torque about that axis). What turns the rate onto the other diagonal, where the two rotors left damp it, is spin (Mueller and D'Andrea 2014): the airframe's own, which those two rotors build up slowly ({spin_accel:.0} rad/s² at most), and the rotors' angular momentum, which is there at once. With one rotor stopped the three left no longer cancel: {:.1e} N m s (one rotor's {:.1e} kg m² at hover speed) turns the tilt rate at {precession:.1} rad/s, a quarter turn in {:.2} s against the {:.2} s fall from {h} m. The two rotors left give 2 x {} N against {weight:.3} N of weight: {:.0} % to spare to brake with. Answered at once, the three rotors hold the thrust axis that way: {} of the runs land. {answer} The answer, at whatever attitude: the descent loop while the thrust axis is within {upright:.0}° of up, all the thrust two rotors have while it points higher than the horizon and none below it, and the motors cut on the ground.\n",
        name(lost + 1),
        name(lost + 3),
        1e3 * p.motor.tau_s,
        p.motor.tau_s,
        impulse / inertia[0],
        inertia[0],
        rotor_h,
        p.rotors.prop_inertia_kgm2,
        std::f64::consts::FRAC_PI_2 / precession,
        (2.0 * h / g).sqrt(),
        p.motor.thrust_max_n,
        100.0 * margin,
        pct(&once_rate),
        lost_n = name(lost),
        opp_n = name(opposite),
        upright = fcr_controllers::stack::UPRIGHT_COS.acos().to_degrees(),
        answer = when_answered(confirm_s, sc.vehicle.stack.fault.and_then(|c| c.quiet)),
    );
    md
}

#[cfg(test)]
mod tests {
    use super::{broke_one, fmt};
    use crate::sweep::output::Row;

    #[test]
    fn a_propeller_broken_on_the_ground_keeps_a_run_among_those_whose_impact_broke_one() {
        let row = |broken: &str, on_ground: &str| {
            Row::from_pairs(&[
                ("rotors_broken", broken.into()),
                ("rotors_broken_on_ground", on_ground.into()),
            ])
        };
        assert!(broke_one(&row("1", "0")));
        assert!(broke_one(&row("2", "1")));
        assert!(broke_one(&row("4", "3")));
        assert!(!broke_one(&row("2", "0")));
        assert!(!broke_one(&row("1", "1")));
        assert!(!broke_one(&row("0", "0")));
    }

    #[test]
    fn a_value_that_rounds_to_zero_has_no_sign() {
        assert_eq!(fmt(-0.004, 2), "0.00");
        assert_eq!(fmt(-0.006, 2), "-0.01");
        assert_eq!(fmt(f64::NAN, 1), "-");
        assert_eq!(fmt(3.06, 1), "3.1");
    }
}
