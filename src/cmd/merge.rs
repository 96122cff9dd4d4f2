//! `fcr merge`: merge the runs.csv of sweep (shard) directories into one directory.

use std::path::PathBuf;
use std::process::ExitCode;

use super::EXIT_INPUT;

/// Merge the runs.csv of sweep (shard) directories into one directory.
#[derive(clap::Args)]
pub struct Args {
    /// Sweep directories.
    pub dirs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args { dirs, out } = args;
    {
        let refs: Vec<&std::path::Path> = dirs.iter().map(|d| d.as_path()).collect();
        match fcr::sweep::merge(&refs, &out) {
            Ok(s) => {
                fcr::print::print_summary_line(&s);
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_INPUT)
            }
        }
    }
}
