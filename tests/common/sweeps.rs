//! Sweep directories for the sweep and merge tests: a sweep of the bundled scenario, its rows
//! sorted by index.

use std::path::Path;
use std::process::{Command, Output};

use super::fcr;

pub const SCENARIO: &str = "scenarios/sweep_cf_pole.toml";

/// The rows of a runs.csv, sorted by index (the file holds them in order of completion).
pub fn sorted_rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let mut rows: Vec<(u64, String)> = lines
        .map(|l| (l.split(',').next().unwrap().parse().unwrap(), l.to_string()))
        .collect();
    rows.sort();
    std::iter::once(header)
        .chain(rows.into_iter().map(|r| r.1))
        .collect()
}

pub fn sweep(dir: &Path, extra: &[&str]) {
    sweep_runs(dir, "24", extra);
}

/// `fcr sweep SCENARIO --runs RUNS --out OUT` and `extra`: its output, whatever it is.
pub fn sweep_of(scenario: &str, runs: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "sweep",
        scenario,
        "--runs",
        runs,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fcr(&args)
}

/// A sweep of `runs` runs of [`SCENARIO`] into `dir` that must succeed.
pub fn sweep_runs(dir: &Path, runs: &str, extra: &[&str]) {
    let o = sweep_of(SCENARIO, runs, dir, extra);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

pub fn hostname() -> String {
    String::from_utf8(Command::new("hostname").output().unwrap().stdout)
        .unwrap()
        .trim()
        .to_string()
}
