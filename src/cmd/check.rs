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
