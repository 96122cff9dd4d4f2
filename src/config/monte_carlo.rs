//! The `[monte_carlo]` table of a scenario: run count, base seed, and parameters to vary by
//! dotted path with their distributions.

use std::path::Path;

use serde::Deserialize;

use super::vehicle_file::Vehicle;
use crate::error::InputError;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MonteCarloToml {
    runs: u64,
    base_seed: u64,
    #[serde(default)]
    vary: std::collections::BTreeMap<String, DistToml>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a distribution table: { dist = \"uniform\", min = .., max = .. }, { dist = \"normal\", mean = .., std = .., min = .. (optional), max = .. (optional) } or { dist = \"choice\", values = [..] }"
)]
pub(super) struct DistToml {
    dist: String,
    min: Option<f64>,
    max: Option<f64>,
    mean: Option<f64>,
    std: Option<f64>,
    values: Option<Vec<f64>>,
}

/// A distribution of a varied parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Dist {
    /// Uniform on [min, max].
    Uniform {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// Normal, clamped to the optional bounds.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// One of the values, equally likely.
    Choice(Vec<f64>),
}

/// The `[monte_carlo]` table of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// Number of runs.
    pub runs: u64,
    /// Base seed: run i's seed derives from (base seed, i) only.
    pub base_seed: u64,
    /// Varied parameters: dotted path (a `vehicle.` prefix addresses the vehicle file) and
    /// distribution, in path order.
    pub vary: Vec<(String, Dist)>,
}

/// The distribution of varied parameter `path`, checked: what is wrong, otherwise.
fn distribution(path: &str, d: &DistToml) -> Result<Dist, String> {
    let need = |v: Option<f64>, name: &str| match v {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(format!(
            "`{path}`: the {} distribution needs a finite `{name}`",
            d.dist
        )),
    };
    let ordered = |min: f64, max: f64| {
        if max < min {
            Err(format!("`{path}`: max {max} is below min {min}"))
        } else {
            Ok(())
        }
    };
    // A key the distribution does not use is a mistake (a bound meant for another kind, or a
    // misspelt kind): say so rather than ignore it.
    let used: &[&str] = match d.dist.as_str() {
        "uniform" => &["min", "max"],
        "normal" => &["mean", "std", "min", "max"],
        "choice" => &["values"],
        _ => &["min", "max", "mean", "std", "values"],
    };
    for (name, given) in [
        ("min", d.min.is_some()),
        ("max", d.max.is_some()),
        ("mean", d.mean.is_some()),
        ("std", d.std.is_some()),
        ("values", d.values.is_some()),
    ] {
        if given && !used.contains(&name) {
            return Err(format!(
                "`{path}`: the {} distribution has no `{name}` (it takes {})",
                d.dist,
                used.iter()
                    .map(|u| format!("`{u}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    let dist = match d.dist.as_str() {
        "uniform" => {
            let (min, max) = (need(d.min, "min")?, need(d.max, "max")?);
            ordered(min, max)?;
            if !(max - min).is_finite() {
                return Err(format!(
                    "`{path}`: the range {min} to {max} is too wide to draw from"
                ));
            }
            Dist::Uniform { min, max }
        }
        "normal" => {
            let (mean, std) = (need(d.mean, "mean")?, need(d.std, "std")?);
            if std < 0.0 {
                return Err(format!("`{path}`: std must be >= 0, got {std}"));
            }
            let (min, max) = (
                d.min.unwrap_or(f64::NEG_INFINITY),
                d.max.unwrap_or(f64::INFINITY),
            );
            if min.is_nan() || max.is_nan() {
                return Err(format!(
                    "`{path}`: the normal distribution's bounds must be numbers (or left out)"
                ));
            }
            ordered(min, max)?;
            Dist::Normal {
                mean,
                std,
                min,
                max,
            }
        }
        "choice" => match &d.values {
            Some(v) if !v.is_empty() && v.iter().all(|x| x.is_finite()) => Dist::Choice(v.clone()),
            _ => {
                return Err(format!(
                    "`{path}`: choice needs a non-empty list of finite `values`"
                ));
            }
        },
        other => {
            return Err(format!(
                "`{path}`: expected dist = uniform, normal or choice, got `{other}`"
            ));
        }
    };
    // The scenario's one integer field that can be varied takes whole values only.
    if INTEGER_PATHS.contains(&path)
        && !matches!(&dist, Dist::Choice(v) if v.iter().all(|x| x.fract() == 0.0))
    {
        return Err(format!(
            "`{path}` is a rotor number: vary it with dist = \"choice\" and whole `values` (for example values = [1, 2, 3, 4])"
        ));
    }
    Ok(dist)
}

/// Integer fields of a scenario file that `[monte_carlo.vary]` may name.
const INTEGER_PATHS: [&str; 1] = ["motor_failure.rotor"];

/// Line and column of the key `path` in the scenario's `[monte_carlo.vary]` table (quoted or
/// bare), if it is written there as one entry a line.
fn entry_at(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut offset = 0;
    let mut in_vary = false;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_vary = trimmed
                .trim_end()
                .strip_prefix('[')
                .and_then(|t| t.split(']').next())
                .is_some_and(|h| h.trim() == "monte_carlo.vary");
        } else if in_vary {
            let key = [format!("\"{path}\""), format!("'{path}'"), path.to_string()]
                .into_iter()
                .find(|k| {
                    trimmed
                        .strip_prefix(k.as_str())
                        .is_some_and(|rest| rest.trim_start().starts_with('='))
                });
            if key.is_some() {
                let col = offset + (line.len() - trimmed.len());
                return Some(crate::error::line_col(text, col));
            }
        }
        offset += line.len();
    }
    None
}

/// Most runs a sweep may ask for.
pub const MAX_RUNS: u64 = 100_000_000;

pub(super) fn monte_carlo(
    err: &impl Fn(&str, String) -> InputError,
    mc: &MonteCarloToml,
    path: &Path,
    text: &str,
    vehicle: &Vehicle,
) -> Result<MonteCarlo, InputError> {
    if mc.runs == 0 || mc.runs > MAX_RUNS {
        return Err(err(
            "monte_carlo.runs",
            format!("expected 1 to {MAX_RUNS} runs, got {}", mc.runs),
        ));
    }
    // The files as TOML tables, to read and set the varied values: where one does not hold
    // (an integer beyond TOML's 64 bits, which the typed reading took as a u64), at its value.
    let scenario_table: toml::Table =
        toml::from_str(text).map_err(|e| InputError::from_toml(path, text, &e))?;
    let vehicle_table: toml::Table = toml::from_str(&vehicle.text)
        .map_err(|e| InputError::from_toml(&vehicle.path, &vehicle.text, &e))?;
    let mut vary = Vec::new();
    for (path, d) in &mc.vary {
        let field = "monte_carlo.vary";
        // At the entry's own line where it can be found (its key quoted, as dotted paths are).
        let err = |f: &str, m: String| {
            let mut e = err(f, m);
            if let Some(at) = entry_at(text, path) {
                e.location = Some(at);
            }
            e
        };
        if path == "seed" || path.starts_with("monte_carlo") {
            return Err(err(
                field,
                format!(
                    "`{path}` cannot be varied: each run's seed comes from `monte_carlo.base_seed` and the run's index"
                ),
            ));
        }
        let (table, inner) = match path.strip_prefix("vehicle.") {
            Some(rest) => (&vehicle_table, rest),
            None => (&scenario_table, path.as_str()),
        };
        match crate::error::value_at(table, inner) {
            Some(toml::Value::Float(_) | toml::Value::Integer(_)) => {}
            Some(_) => return Err(err(field, format!("`{path}` is not a number in its file"))),
            None => {
                return Err(err(
                    field,
                    format!(
                        "unknown path `{path}`: it must name a number present in the scenario file (or, after `vehicle.`, in the vehicle file)"
                    ),
                ));
            }
        }
        let dist = distribution(path, d).map_err(|m| err(field, m))?;
        vary.push((path.clone(), dist));
    }
    Ok(MonteCarlo {
        runs: mc.runs,
        base_seed: mc.base_seed,
        vary,
    })
}
