//! `fcr check`: validate a scenario and its vehicle without flying.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::load_scenario;

use super::input_error;

/// Refused runs of a sweep named one by one; the rest are counted.
const SHOWN: usize = 3;

/// Validate a scenario and its vehicle without flying.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args { scenario } = args;
    match load_scenario(&scenario) {
        Ok(sc) => {
            // A sweep's draws are checked at the ends of their ranges: a run that would draw
            // such a value could not fly.
            let refused = fcr::sweep::refused_range_ends(&sc);
            if !refused.is_empty() {
                for r in &refused {
                    eprintln!(
                        "error: {}: [monte_carlo.vary] can draw {r}",
                        scenario.display()
                    );
                }
                return ExitCode::from(super::EXIT_INPUT);
            }
            // Then the first runs' draws, as the sweep makes them: a value within a range can
            // be refused too (a physics rate that no longer divides the sensors').
            let (checked, refused) = fcr::sweep::refused_draws(&sc, fcr::sweep::CHECKED_DRAWS);
            if !refused.is_empty() {
                let paths: Vec<&str> = sc
                    .monte_carlo
                    .as_ref()
                    .map(|m| m.vary.iter().map(|(p, _)| p.as_str()).collect())
                    .unwrap_or_default();
                for (i, values, e) in refused.iter().take(SHOWN) {
                    let drawn: Vec<String> = paths
                        .iter()
                        .zip(values)
                        .map(|(p, v)| format!("`{p}` = {v}"))
                        .collect();
                    eprintln!(
                        "error: {}: [monte_carlo.vary] run {i} draws {}: {e}",
                        scenario.display(),
                        drawn.join(", ")
                    );
                }
                eprintln!(
                    "error: {}: {} of the first {checked} runs draw values the scenario refuses (`fcr run {} --sweep-run INDEX` shows one)",
                    scenario.display(),
                    refused.len(),
                    scenario.display()
                );
                return ExitCode::from(super::EXIT_INPUT);
            }
            let draws = if checked > 0 {
                format!("; the first {checked} runs' draws valid")
            } else {
                String::new()
            };
            println!(
                "{}: ok ({} with {} obstacle(s), {} s at {} Hz{draws})",
                scenario.display(),
                sc.vehicle.params.name,
                sc.obstacles.len(),
                sc.duration_s,
                sc.physics_hz
            );
            ExitCode::SUCCESS
        }
        Err(e) => input_error(e),
    }
}
