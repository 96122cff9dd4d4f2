//! `fcr calibrate`: compare the simulated IMU with real flight logs; writes a Markdown report.

use std::path::PathBuf;
use std::process::ExitCode;

use super::{EXIT_RUN, input_error};

/// Where the real flight logs are looked for when `--logs` is not given.
const DEFAULT_LOGS: &str = "../shared/flight-logs";

/// Compare the simulated IMU with real flight logs; writes a Markdown report.
#[derive(clap::Args)]
pub struct Args {
    /// Directory of the real flight logs (default: ../shared/flight-logs; when that is absent
    /// the report leaves the real flights out, and a --logs that names no directory is an
    /// error).
    #[arg(long)]
    pub logs: Option<PathBuf>,
    /// Directory of the bundled scenarios.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Report file.
    #[arg(long, default_value = "results/calibration.md")]
    pub out: PathBuf,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        logs,
        scenarios,
        out,
    } = args;
    {
        let logs = match logs {
            // Named, the logs must be there.
            Some(l) if !l.is_dir() => {
                eprintln!(
                    "error: --logs {}: {}; expected the directory of the real flight logs",
                    l.display(),
                    if l.exists() {
                        "is not a directory"
                    } else {
                        "not found"
                    }
                );
                return ExitCode::from(super::EXIT_INPUT);
            }
            Some(l) => l,
            None => {
                let l = PathBuf::from(DEFAULT_LOGS);
                if !l.is_dir() {
                    eprintln!(
                        "warning: no real flight logs at {DEFAULT_LOGS}: the report shows the simulation and the published values only (--logs DIR to compare with logs)"
                    );
                }
                l
            }
        };
        let sim = match fcr::calibration_report::simulate(&scenarios) {
            Ok(s) => s,
            Err(e) => return input_error(e),
        };
        let real = match fcr::calibration_report::real(&logs) {
            Ok(r) => r,
            Err(e) => return input_error(e),
        };
        let text = fcr::calibration_report::markdown(&sim, &real, &logs);
        print!("{text}");
        if let Err(e) = std::fs::write(&out, &text) {
            eprintln!("error: cannot write {}: {e}", out.display());
            return ExitCode::from(EXIT_RUN);
        }
        eprintln!("wrote {}", out.display());
        ExitCode::SUCCESS
    }
}
