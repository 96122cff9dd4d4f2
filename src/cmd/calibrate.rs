//! `fcr calibrate`: compare the simulated IMU with real flight logs; writes a Markdown report.

use std::path::PathBuf;
use std::process::ExitCode;

use super::{EXIT_RUN, input_error};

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
        let explicit = logs.is_some();
        let logs = match super::logs_dir(logs) {
            Ok(l) => l,
            Err(code) => return code,
        };
        if !logs.is_dir() {
            eprintln!(
                "warning: no real flight logs at {}: the report shows the simulation and the published values only (--logs DIR to compare with logs)",
                logs.display()
            );
        }
        // The report is one file: a directory, or one in a directory that is not there, is
        // refused before the simulation runs.
        if fcr::files::unwritable(&out, &[]).is_some() {
            eprintln!(
                "error: --out {}: expected the path of a Markdown file to write, in a directory that exists",
                out.display()
            );
            return ExitCode::from(super::EXIT_INPUT);
        }
        if logs.is_dir() {
            let expected = fcr::calibration_report::REAL_FLIGHTS.map(|(file, ..)| file);
            let missing: Vec<&str> = expected
                .iter()
                .filter(|f| !logs.join(f).is_file())
                .copied()
                .collect();
            if explicit && missing.len() == expected.len() {
                eprintln!(
                    "error: --logs {}: holds none of the real flight logs; expected {}",
                    logs.display(),
                    expected.join(", ")
                );
                return ExitCode::from(super::EXIT_INPUT);
            }
            if !missing.is_empty() {
                eprintln!(
                    "warning: {}: no {}: the report leaves {} out",
                    logs.display(),
                    missing.join(", "),
                    if missing.len() == 1 { "it" } else { "them" }
                );
            }
        }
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
