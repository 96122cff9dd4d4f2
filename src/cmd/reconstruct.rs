//! `fcr reconstruct`: rebuild a logged crash in the simulator and compare the two crashes.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::viz::RerunSink;

use super::{EXIT_INPUT, EXIT_RUN};

/// Rebuild a logged crash in the simulator and compare the two crashes.
///
/// From the log's mocap before --impact it rebuilds the approach, places a pole of
/// --radius where the first touch must have been, flies that approach (recovery off) and
/// writes DIR/scenario.toml, DIR/run.json, DIR/flight.csv, DIR/compare.json and
/// DIR/compare.svg.
#[derive(clap::Args)]
pub struct Args {
    /// Flight-log CSV with mocap columns.
    pub log: PathBuf,
    /// Vehicle file of the logged vehicle.
    #[arg(long)]
    pub vehicle: PathBuf,
    /// Time of the first touch in the log (s).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub impact: f64,
    /// Pole radius (m).
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub radius: f64,
    /// Lateral offset of the pole's axis from the line of motion, left positive (m)
    /// (default: the leading part that the logged yaw response points to).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub offset: Option<f64>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Seed of the simulated flight.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write one Rerun recording with both flights (.rrd path or rerun+http:// URL).
    #[arg(long, value_name = "SINK")]
    pub rerun: Option<RerunSink>,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        log,
        vehicle,
        impact,
        radius,
        offset,
        out,
        seed,
        rerun,
    } = args;
    if let Some(refused) = super::unwritable_rerun(rerun.as_ref(), &[&log, &vehicle]) {
        return refused;
    }
    {
        let req = fcr::reconstruct::Request {
            log,
            vehicle,
            impact_t: impact,
            radius,
            offset,
            out,
            seed,
        };
        match fcr::reconstruct::reconstruct(&req, rerun.as_ref()) {
            Ok(report) => {
                fcr::print::print_reconstruction(&report);
                ExitCode::SUCCESS
            }
            Err(fcr::reconstruct::Failure::Input(e)) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_INPUT)
            }
            Err(fcr::reconstruct::Failure::Run(e)) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_RUN)
            }
        }
    }
}
