//! The goals table: each goal of the project with its target, the measured value and whether
//! it is met (shared by the page and the README block), and the crash model's Table I goals.

use std::fmt::Write as _;

use super::{damage_figures, fp, pct, survival_up_to};
use crate::reproduce::Results;
use crate::sweep::stats::{Rate, TABLE_I, factors};

pub(super) fn met(ok: bool) -> &'static str {
    if ok { "met" } else { "**missed**" }
}

fn goal_row(md: &mut String, goal: &str, target: &str, measured: String, met: bool) {
    let _ = writeln!(
        md,
        "| {goal} | {target} | {measured} | {} |",
        self::met(met)
    );
}

fn worst_row(
    md: &mut String,
    goal: &str,
    target: f64,
    bin: Option<&crate::reproduce::envelope::Bin>,
    rate: impl Fn(&crate::reproduce::envelope::Bin) -> &Rate,
) {
    match bin {
        Some(b) => goal_row(
            md,
            goal,
            &format!(">= {:.0} %", 100.0 * target),
            format!(
                "{} at {:.1}-{:.1} m/s",
                pct(rate(b)),
                b.lo,
                b.lo + crate::reproduce::envelope::BIN_MPS
            ),
            rate(b).rate >= target,
        ),
        None => goal_row(
            md,
            goal,
            &format!(">= {:.0} %", 100.0 * target),
            "no runs".into(),
            false,
        ),
    }
}

/// The goals with their measured values (shared by the page and the README block).
pub(super) fn goals(r: &Results) -> String {
    let (c, f) = r.config("consistency_1khz");
    let (k, m, rate, upper) = fp(f);
    let (surv, _) = survival_up_to(&r.recovery.rows, 1.5);
    let goal = r.recovery.summary.goal_reached_if_survived;
    let median = c.summary.latency_s.map_or(f64::NAN, |l| l.median);
    let mut md = String::from(
        "| goal (consistency detector, 1 kHz on board) | target | measured | |\n|---|---|---|---|\n",
    );
    goal_row(
        &mut md,
        "detection rate, pole collisions (detector study)",
        ">= 98 %",
        pct(&c.summary.detection),
        c.summary.detection.rate >= 0.98,
    );
    goal_row(
        &mut md,
        "false positives, collision-free aggressive flight with gusts",
        "<= 0.05 / min",
        format!("{k} in {m:.0} min = {rate:.3} / min (95 % upper bound {upper:.3})"),
        rate <= 0.05,
    );
    goal_row(
        &mut md,
        "median detection latency",
        "<= 5 ms",
        format!("{:.1} ms", 1e3 * median),
        median <= 0.005 + 1e-9,
    );
    goal_row(
        &mut md,
        "survival with recovery, impacts up to 1.5 m/s (pooled, `sweep_cf_pole.toml`)",
        ">= 95 %",
        pct(&surv),
        surv.rate >= 0.95,
    );
    // The envelope's worst bins (the Crazyflie against the pole).
    let env = |data: &str| {
        r.envelope
            .iter()
            .find(|e| e.0 == "Crazyflie" && e.1 == "pole" && e.2 == data)
            .map(|e| crate::reproduce::envelope::bins(&e.3.rows).0)
    };
    type BinRate = fn(&crate::reproduce::envelope::Bin) -> &Rate;
    let (onboard, telemetry) = (env("onboard"), env("telemetry"));
    let worst_bins: [(&Option<_>, f64, &str, f64, BinRate); 4] = [
        (
            &onboard,
            0.2,
            "detection, worst 0.1 m/s bin of 0.2-1.5 m/s (envelope, pole)",
            0.98,
            |b| &b.detection,
        ),
        (
            &onboard,
            0.2,
            "survival with recovery, worst 0.1 m/s bin of 0.2-1.5 m/s (envelope, pole)",
            0.95,
            |b| &b.survival,
        ),
        (
            &onboard,
            0.2,
            "goal reached of survivors, worst 0.1 m/s bin of 0.2-1.5 m/s (envelope, pole)",
            0.95,
            |b| &b.goal,
        ),
        (
            &telemetry,
            0.3,
            "detection on the 100 Hz telemetry, worst 0.1 m/s bin of 0.3-1.5 m/s (envelope, pole)",
            0.95,
            |b| &b.detection,
        ),
    ];
    for (bins, from, goal, target, rate) in worst_bins {
        if let Some(b) = bins {
            let w = crate::reproduce::envelope::worst(b, from, 1.5, rate);
            worst_row(&mut md, goal, target, w, rate);
        }
    }
    goal_row(
        &mut md,
        "goal reached with recovery, of survived runs",
        ">= 95 %",
        pct(&goal),
        goal.rate >= 0.95,
    );
    let (named, failure_landed, broken_landed) = damage_figures(r);
    for (what, target, rate) in [
        (
            "broken rotor named right within 100 ms of the break (pole envelope, damage on, runs whose impact broke one propeller)",
            0.95,
            named,
        ),
        (
            "one propeller lost in hover at 1 m: landed below the crash speed (`cf_motor_failure.toml`)",
            0.90,
            failure_landed,
        ),
        (
            "after an impact that breaks one: landed below the crash speed (pole envelope, damage on, runs whose impact broke one propeller)",
            0.80,
            broken_landed,
        ),
    ] {
        goal_row(
            &mut md,
            what,
            &format!(">= {:.0} %", 100.0 * target),
            pct(&rate),
            rate.rate >= target,
        );
    }
    md
}

/// Table I's response factors (angular rate and largest angle per axis, survived and failed)
/// against the paper's means: the ±35 % goal of the crash model.
pub(super) fn table_i_goals(rows: &[crate::sweep::output::Row]) -> String {
    let (_, csv) = factors(rows);
    let mut md = String::from(
        "\nThe response factors against the paper's means (goal: within ±35 %, for survived and for failed collisions):\n\n| factor | survived: here / paper | failed: here / paper |\n|---|---|---|\n",
    );
    let (mut met_n, mut all_n) = (0, 0);
    for (line, (_, label, ps, pf, _)) in csv.lines().skip(1).zip(TABLE_I) {
        if !(label.contains("response") || label.contains("of response")) {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .skip(1)
            .take(2)
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        if v.len() < 2 {
            continue;
        }
        let cell = |here: f64, paper: f64, met_n: &mut usize, all_n: &mut usize| {
            if paper <= 0.0 {
                return format!("{here:.2} / {paper} (no ratio)");
            }
            let ratio = here / paper;
            let ok = (ratio - 1.0).abs() <= 0.35;
            *all_n += 1;
            if ok {
                *met_n += 1;
            }
            format!(
                "{here:.2} / {paper} = {ratio:.2} {}",
                if ok { "(within)" } else { "(outside)" }
            )
        };
        let a = cell(v[0], ps, &mut met_n, &mut all_n);
        let b = cell(v[1], pf, &mut met_n, &mut all_n);
        let _ = writeln!(md, "| {label} | {a} | {b} |");
    }
    let _ = writeln!(
        md,
        "\n{met_n} of the {all_n} response means with a non-zero paper value are within ±35 % of the paper's."
    );
    md
}
