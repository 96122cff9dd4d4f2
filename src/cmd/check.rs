//! `fcr check`: validate a scenario and its vehicle without flying.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::load_scenario;

use super::input_error;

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
            println!(
                "{}: ok ({} with {} obstacle(s), {} s at {} Hz)",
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
