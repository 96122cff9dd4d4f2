//! Statistics of a sweep: rates with 95 % confidence intervals, the latency distribution, false
//! positives per minute, and the paper's Table I from the runs (Welch t-tests via statrs).

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

use super::output::Row;

mod damage;
pub use damage::{
    DamageSummary, NAMED_WITHIN_S, broke, broke_one, broken_count, broken_on_ground,
    damage_summary, named_fast,
};

/// A rate with its Wilson 95 % confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Successes.
    pub k: usize,
    /// Trials.
    pub n: usize,
    /// k / n.
    pub rate: f64,
    /// Lower bound of the 95 % interval.
    pub ci_low: f64,
    /// Upper bound of the 95 % interval.
    pub ci_high: f64,
}

/// Wilson score interval at 95 %.
pub fn wilson(k: usize, n: usize) -> Rate {
    if n == 0 {
        return Rate {
            k,
            n,
            rate: f64::NAN,
            ci_low: f64::NAN,
            ci_high: f64::NAN,
        };
    }
    let z = Normal::standard().inverse_cdf(0.975);
    let (kf, nf) = (k as f64, n as f64);
    let p = kf / nf;
    let d = 1.0 + z * z / nf;
    let c = (p + z * z / (2.0 * nf)) / d;
    let h = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / d;
    Rate {
        k,
        n,
        rate: p,
        ci_low: (c - h).max(0.0),
        ci_high: (c + h).min(1.0),
    }
}

/// Distribution of the detection latency (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Detected collisions.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Half width of the 95 % confidence interval of the mean (Student t).
    pub ci95: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Runs in the sweep.
    pub runs: usize,
    /// Runs that could not be flown (their parameters were invalid).
    pub errors: usize,
    /// The varied parameters.
    pub parameters: Vec<String>,
    /// Survived, over all flown runs.
    pub survival: Rate,
    /// Goal reached, over all flown runs.
    pub goal_reached: Rate,
    /// Goal reached, over survived runs.
    pub goal_reached_if_survived: Rate,
    /// Runs with a collision.
    pub collided: usize,
    /// Detected, over runs with a collision.
    pub detection: Rate,
    /// Recovered, over runs with a collision.
    pub recovery: Rate,
    /// Survived, over runs with a collision.
    pub survival_if_collided: Rate,
    /// Detection latency.
    pub latency_s: Option<Latency>,
    /// False positives per minute of flight.
    pub false_positives_per_min: f64,
    /// Broken propellers and the fault detector (omitted for sweeps without damage or a
    /// motor failure).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damage: Option<DamageSummary>,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// The summary of a sweep's rows.
pub fn summary(rows: &[Row], params: &[String]) -> Summary {
    let flown: Vec<&Row> = rows
        .iter()
        .filter(|r| r.get("error").is_some_and(|e| e.is_empty()))
        .collect();
    let count = |it: &mut dyn Iterator<Item = &&Row>, c: &str| it.filter(|r| r.flag(c)).count();
    let survived: Vec<&Row> = flown
        .iter()
        .copied()
        .filter(|r| r.flag("survived"))
        .collect();
    let collided: Vec<&Row> = flown
        .iter()
        .copied()
        .filter(|r| r.flag("collided"))
        .collect();
    let mut lat: Vec<f64> = collided.iter().filter_map(|r| r.num("latency_s")).collect();
    lat.sort_by(f64::total_cmp);
    let latency = (!lat.is_empty()).then(|| {
        let (m, s) = mean_std(&lat);
        let n = lat.len();
        let t = if n > 1 {
            StudentsT::new(0.0, 1.0, (n - 1) as f64)
                .unwrap()
                .inverse_cdf(0.975)
        } else {
            f64::NAN
        };
        Latency {
            n,
            mean: m,
            ci95: t * s / (n as f64).sqrt(),
            median: lat[n / 2],
            p95: lat[((0.95 * n as f64) as usize).min(n - 1)],
            max: lat[n - 1],
        }
    });
    let fp: f64 = flown.iter().filter_map(|r| r.num("false_positives")).sum();
    let minutes: f64 = flown
        .iter()
        .filter_map(|r| r.num("flight_time_s"))
        .sum::<f64>()
        / 60.0;
    Summary {
        runs: rows.len(),
        errors: rows.len() - flown.len(),
        parameters: params.to_vec(),
        survival: wilson(survived.len(), flown.len()),
        goal_reached: wilson(count(&mut flown.iter(), "reached_goal"), flown.len()),
        goal_reached_if_survived: wilson(
            count(&mut survived.iter(), "reached_goal"),
            survived.len(),
        ),
        collided: collided.len(),
        detection: wilson(count(&mut collided.iter(), "detected"), collided.len()),
        recovery: wilson(count(&mut collided.iter(), "recovered"), collided.len()),
        survival_if_collided: wilson(count(&mut collided.iter(), "survived"), collided.len()),
        latency_s: latency,
        false_positives_per_min: if minutes > 0.0 {
            fp / minutes
        } else {
            f64::NAN
        },
        damage: damage_summary(&flown),
    }
}

/// Welch's t-test: the two-sided p-value of equal means.
pub fn welch_p(a: &[f64], b: &[f64]) -> f64 {
    if a.len() < 2 || b.len() < 2 {
        return f64::NAN;
    }
    let (ma, sa) = mean_std(a);
    let (mb, sb) = mean_std(b);
    let (va, vb) = (sa * sa / a.len() as f64, sb * sb / b.len() as f64);
    if va + vb == 0.0 {
        return if ma == mb { 1.0 } else { 0.0 };
    }
    let t = (ma - mb) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (a.len() - 1) as f64 + vb * vb / (b.len() - 1) as f64);
    2.0 * (1.0 - StudentsT::new(0.0, 1.0, df).unwrap().cdf(t.abs()))
}

/// The factors of the paper's Table I: runs.csv column, label, and the paper's mean with
/// success, mean without success and p-value (16 real Crazyflie collisions).
pub const TABLE_I: [(&str, &str, f64, f64, f64); 15] = [
    (
        "crash_acc_x",
        "linear acc. during crash x (m/s²)",
        21.0,
        25.5,
        0.338,
    ),
    (
        "crash_acc_y",
        "linear acc. during crash y (m/s²)",
        34.0,
        32.5,
        0.446,
    ),
    (
        "crash_acc_z",
        "linear acc. during crash z (m/s²)",
        11.0,
        11.5,
        0.456,
    ),
    (
        "crash_rate_x",
        "angular rate during crash x (rad/s)",
        5.6,
        6.0,
        0.386,
    ),
    (
        "crash_rate_y",
        "angular rate during crash y (rad/s)",
        6.2,
        6.7,
        0.419,
    ),
    (
        "crash_rate_z",
        "angular rate during crash z (rad/s)",
        7.0,
        15.6,
        0.011,
    ),
    (
        "response_rate_x",
        "angular rate of response x (rad/s)",
        8.4,
        12.2,
        0.126,
    ),
    (
        "response_rate_y",
        "angular rate of response y (rad/s)",
        5.6,
        8.2,
        0.230,
    ),
    (
        "response_rate_z",
        "angular rate of response z (rad/s)",
        1.2,
        3.0,
        0.149,
    ),
    (
        "crash_angle_x",
        "max angle during crash x (rad)",
        0.66,
        0.93,
        0.161,
    ),
    (
        "crash_angle_y",
        "max angle during crash y (rad)",
        0.46,
        0.57,
        0.263,
    ),
    (
        "crash_angle_z",
        "max angle during crash z (rad)",
        0.84,
        2.05,
        0.019,
    ),
    (
        "response_angle_x",
        "max angle of response x (rad)",
        0.37,
        2.7,
        0.003,
    ),
    (
        "response_angle_y",
        "max angle of response y (rad)",
        0.41,
        0.88,
        0.032,
    ),
    (
        "response_angle_z",
        "max angle of response z (rad)",
        0.0,
        2.7,
        0.001,
    ),
];

/// The paper's Table I from the runs with a collision: mean of each factor for survived and
/// failed runs and the Welch p-value, beside the paper's; as Markdown and CSV.
pub fn factors(rows: &[Row]) -> (String, String) {
    let collided: Vec<&Row> = rows.iter().filter(|r| r.flag("collided")).collect();
    let (ok, bad): (Vec<&Row>, Vec<&Row>) = collided.iter().partition(|r| r.flag("survived"));
    let mut md = format!(
        "# Table I from the sweep\n\nRuns with a collision: {} survived, {} failed. Means of each factor; p: Welch t-test. The paper's columns: its 16 real Crazyflie collisions.\n\n| factor | survived | failed | p | paper: survived | paper: failed | paper: p |\n|---|---|---|---|---|---|---|\n",
        ok.len(),
        bad.len()
    );
    let mut csv =
        String::from("factor,survived_mean,failed_mean,p,paper_survived,paper_failed,paper_p\n");
    for (col, label, ps, pf, pp) in TABLE_I {
        let a: Vec<f64> = ok.iter().filter_map(|r| r.num(col)).collect();
        let c: Vec<f64> = bad.iter().filter_map(|r| r.num(col)).collect();
        let m = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                mean_std(v).0
            }
        };
        let p = welch_p(&a, &c);
        // A group with no run (or a test with too few) has no value: `-` in the table, an
        // empty cell in the CSV (read as missing by csv readers and pandas).
        let cell = |x: f64| {
            if x.is_finite() {
                format!("{x:.3}")
            } else {
                "-".to_string()
            }
        };
        let field = super::output::num;
        md.push_str(&format!(
            "| {label} | {} | {} | {} | {ps} | {pf} | {pp} |\n",
            cell(m(&a)),
            cell(m(&c)),
            cell(p)
        ));
        csv.push_str(&format!(
            "{col},{},{},{},{ps},{pf},{pp}\n",
            field(m(&a)),
            field(m(&c)),
            field(p)
        ));
    }
    (md, csv)
}

/// Median of `v` as this crate reports it everywhere: the upper middle value of the sorted
/// values (NaN when empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_a_known_case() {
        // 8 of 10: Wilson 95 % interval (0.490, 0.943).
        let r = wilson(8, 10);
        assert!(
            (r.ci_low - 0.4902).abs() < 1e-3 && (r.ci_high - 0.9433).abs() < 1e-3,
            "{r:?}"
        );
    }

    #[test]
    fn a_factor_with_no_run_in_a_group_has_no_value_rather_than_nan() {
        // Three collided runs, all survived: the failed group is empty, and a test needs two
        // runs in each.
        let row = |x: f64| {
            crate::sweep::output::Row::from_pairs(&[
                ("collided", "true".into()),
                ("survived", "true".into()),
                ("crash_acc_x", x.to_string()),
            ])
        };
        let (md, csv) = factors(&[row(20.0), row(22.0), row(24.0)]);
        assert!(!md.contains("NaN") && !csv.contains("NaN"), "{md}\n{csv}");
        let line = csv.lines().find(|l| l.starts_with("crash_acc_x,")).unwrap();
        assert_eq!(line, "crash_acc_x,22,,,21,25.5,0.338");
        assert!(
            md.contains("| 22.000 | - | - | 21 | 25.5 | 0.338 |"),
            "{md}"
        );
        // A factor no run has: both groups empty.
        let line = csv
            .lines()
            .find(|l| l.starts_with("crash_rate_x,"))
            .unwrap();
        assert!(line.starts_with("crash_rate_x,,,,"), "{line}");
    }

    #[test]
    fn welch_p_value_matches_a_known_case() {
        // Two samples with clearly different means, and two from the same values.
        let a = [19.0, 22.0, 16.0, 29.0, 24.0];
        let b = [20.0, 11.0, 17.0, 12.0];
        let p = welch_p(&a, &b);
        // t = 2.283, 6.93 degrees of freedom: p = 0.0568 (checked by numerical integration).
        assert!((p - 0.0568).abs() < 1e-3, "p = {p}");
        assert!((welch_p(&a, &a) - 1.0).abs() < 1e-12);
    }
}
