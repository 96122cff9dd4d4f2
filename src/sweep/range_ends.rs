//! `fcr check`'s look at a sweep's draws: each varied parameter at the ends of its range, then
//! the first runs' draws exactly as the sweep makes them.

use super::variation::set_drawn;
use super::{Dist, Scenario, draw, reparsed, scenario_with};

/// What `[monte_carlo.vary]` can draw that the scenario refuses, checked at the ends of each
/// varied parameter's range, the others as the file has them: a uniform's min and max, a
/// normal's bounds (its mean ± 4 std where it has none), every value of a choice. One line each,
/// naming the parameter, the value and the error; empty where every end flies. (Values within
/// a range can be refused too, a physics rate that no longer divides the sensors', say:
/// [`refused_draws`] looks at those.)
pub fn refused_range_ends(sc: &Scenario) -> Vec<String> {
    let Some(mc) = &sc.monte_carlo else {
        return Vec::new();
    };
    let mut refused = Vec::new();
    for (path, d) in &mc.vary {
        let ends: Vec<(f64, &str)> = match d {
            Dist::Uniform { min, max } => vec![(*min, "its min"), (*max, "its max")],
            Dist::Normal {
                mean,
                std,
                min,
                max,
            } => vec![
                if min.is_finite() {
                    (*min, "its min")
                } else {
                    (mean - 4.0 * std, "mean - 4 std")
                },
                if max.is_finite() {
                    (*max, "its max")
                } else {
                    (mean + 4.0 * std, "mean + 4 std")
                },
            ],
            Dist::Choice(v) => v.iter().map(|x| (*x, "a value")).collect(),
        };
        for (v, what) in ends {
            let pair = [(path.as_str(), toml::Value::Float(v))];
            if let Err(e) = reparsed(sc, &pair, set_drawn) {
                // Very small and very large values in exponent form (5e-324, not 324 digits).
                let shown = if v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
                    format!("{v:e}")
                } else {
                    format!("{v}")
                };
                refused.push(format!("`{path}` = {shown} ({what}): {e}"));
            }
        }
    }
    refused
}

/// Most runs whose draws `fcr check` reads: each is a scenario read again and validated (tens
/// of microseconds), so a sweep's first runs take a second at most.
pub const CHECKED_DRAWS: u64 = 10_000;

/// The sweep's runs whose draws the scenario refuses, among its first `limit` (at most its
/// `runs`): the draws of [`draw`] as a sweep flies them, read again and validated, not flown.
/// The number of runs looked at, and each refused one's index, values and error (in run order).
pub fn refused_draws(sc: &Scenario, limit: u64) -> (u64, Vec<(u64, Vec<f64>, String)>) {
    let Some(mc) = &sc.monte_carlo else {
        return (0, Vec::new());
    };
    let n = mc.runs.min(limit);
    let refused = (0..n)
        .filter_map(|i| {
            let (_, params) = draw(sc, i);
            scenario_with(sc, &params)
                .err()
                .map(|e| (i, params, e.to_string()))
        })
        .collect();
    (n, refused)
}
