//! `fcr reproduce`: regenerate everything under results/ (seeded) and the results block of the README.

use std::path::PathBuf;
use std::process::ExitCode;

use super::{EXIT_INPUT, EXIT_RUN, stop_sweep_on_ctrl_c};

/// Regenerate everything under results/ (seeded) and the results block of the README.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Directory of the bundled scenarios.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Directory of the real flight logs (default: ../shared/flight-logs; the real flights are
    /// left out of the page when that is absent, and a --logs that names no directory is an
    /// error).
    #[arg(long)]
    pub logs: Option<PathBuf>,
    /// A few runs per study: checks the pipeline in seconds; the numbers mean nothing.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads, at most 1024 (default 0: one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=fcr::sweep::MAX_JOBS as u64))]
    pub jobs: usize,
    /// README whose results block is rewritten.
    #[arg(long, default_value = "README.md")]
    pub readme: PathBuf,
    /// Leave the README alone.
    #[arg(long)]
    pub no_readme: bool,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        out,
        scenarios,
        logs,
        quick,
        jobs,
        readme,
        no_readme,
    } = args;
    {
        if !scenarios.is_dir() {
            eprintln!(
                "error: --scenarios {}: not a directory; expected the directory of the bundled scenarios",
                scenarios.display()
            );
            return ExitCode::from(EXIT_INPUT);
        }
        let logs = match super::logs_dir(logs) {
            Ok(l) => l,
            Err(code) => return code,
        };
        stop_sweep_on_ctrl_c();
        let opts = fcr::reproduce::Options {
            out,
            scenarios,
            logs,
            quick,
            jobs,
            readme: (!no_readme).then_some(readme),
        };
        if let Err(e) = fcr::reproduce::check_inputs(&opts) {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_INPUT);
        }
        match fcr::reproduce::reproduce(&opts) {
            Ok(page) => {
                eprintln!("wrote {}", page.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_RUN)
            }
        }
    }
}
