//! `fcr run`: fly a scenario headless and report the outcome.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::closed_loop::{Observer, Observers};
use fcr::flight_log::FlightLogWriter;
use fcr::viz::{RerunRecorder, RerunSink, VizOptions};
use fcr::{load_scenario, run};

use super::{EXIT_INPUT, EXIT_RUN, apply_detector, end_run_on_ctrl_c, input_error};

/// Fly a scenario headless and report the outcome.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Seed of the run (default: the scenario's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print exactly one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Send the run to Rerun: a path ending in .rrd, a rerun+http://HOST:PORT/proxy URL, or
    /// `spawn` to start the viewer.
    #[arg(long, value_name = "SINK")]
    pub rerun: Option<RerunSink>,
    /// Rate of the 3D visuals in Rerun (Hz); time series are always at the physics rate.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rerun_rate: f64,
    /// Write the ground computer's view of the run as a flight-log CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub flight_log: Option<PathBuf>,
    /// Collision detector: `paper`, `consistency` or `none` (default: the scenario's).
    #[arg(long)]
    pub detector: Option<String>,
    /// Where the detector runs: `telemetry` (ground computer, the IMU telemetry) or
    /// `onboard` (flight computer, the full-rate IMU) (default: the scenario's).
    #[arg(long, value_name = "PATH")]
    pub detector_data: Option<String>,
    /// Fly run INDEX of the scenario's [monte_carlo] sweep: its seed and sampled values,
    /// exactly as `fcr sweep` flew it (the `index` column of runs.csv).
    #[arg(long, value_name = "INDEX", conflicts_with = "seed")]
    pub sweep_run: Option<u64>,
}

/// An input error (exit 2) where the flight log or the Rerun file cannot be written: a
/// directory, in a directory that does not exist, or one of the run's `inputs`.
fn unwritable_outputs(
    flight_log: Option<&std::path::Path>,
    rerun: Option<&RerunSink>,
    inputs: &[&std::path::Path],
) -> Option<ExitCode> {
    if let Some(why) = flight_log.and_then(|p| fcr::files::unwritable(p, inputs)) {
        eprintln!("error: --flight-log: {why}; expected the path of a CSV file to write");
        return Some(ExitCode::from(EXIT_INPUT));
    }
    super::unwritable_rerun(rerun, inputs)
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        scenario,
        seed,
        json,
        rerun,
        rerun_rate,
        flight_log,
        detector,
        detector_data,
        sweep_run,
    } = args;
    {
        let sc = match load_scenario(&scenario) {
            Ok(s) => s,
            Err(e) => return input_error(e),
        };
        let (sc, seed) = match sweep_run {
            None => (sc, seed),
            Some(i) => match fcr::sweep::sweep_run(&sc, i) {
                Ok((s, seed)) => (s, Some(seed)),
                Err(msg) => {
                    eprintln!("error: --sweep-run: {}: {msg}", scenario.display());
                    return ExitCode::from(EXIT_INPUT);
                }
            },
        };
        if !(rerun_rate.is_finite() && rerun_rate > 0.0) {
            eprintln!("error: --rerun-rate: expected a rate > 0 Hz, got {rerun_rate}");
            return ExitCode::from(EXIT_INPUT);
        }
        let mut sc = sc;
        if let Err(code) = apply_detector(&mut sc, &detector, &detector_data) {
            return code;
        }
        let seed = seed.unwrap_or(sc.seed);
        if let Some(refused) = unwritable_outputs(
            flight_log.as_deref(),
            rerun.as_ref(),
            &[&scenario, &sc.vehicle.path],
        ) {
            return refused;
        }
        let mut recorder = match &rerun {
            None => None,
            Some(sink) => {
                let opts = VizOptions {
                    visual_hz: rerun_rate,
                    run_index: 0,
                };
                match RerunRecorder::open(sink, &sc, seed, opts) {
                    Ok(r) => Some(r),
                    Err(e) => {
                        eprintln!("error: --rerun: {e}");
                        return ExitCode::from(EXIT_RUN);
                    }
                }
            }
        };
        let mut log = match &flight_log {
            None => None,
            Some(path) => match FlightLogWriter::create(path) {
                Ok(w) => Some(w),
                Err(e) => {
                    eprintln!("error: --flight-log: cannot create {}: {e}", path.display());
                    return ExitCode::from(EXIT_RUN);
                }
            },
        };
        let mut observers: Vec<&mut dyn Observer> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        if let Some(w) = log.as_mut() {
            observers.push(w);
        }
        end_run_on_ctrl_c();
        let outcome = run(&sc, seed, &mut Observers(observers));
        // A recording file not written whole is an error, as a flight log is (the outcome is
        // still printed); a live viewer that went away costs a warning.
        let mut failed = false;
        if let Some(r) = recorder
            && let Err(e) = r.finish()
        {
            if rerun.as_ref().is_some_and(RerunSink::is_file) {
                eprintln!("error: {e}");
                failed = true;
            } else {
                eprintln!("warning: {e}");
            }
        }
        if let Some(w) = log
            && let Err(e) = w.finish()
        {
            eprintln!("error: {e}");
            failed = true;
        }
        if json {
            println!(
                "{}",
                serde_json::to_string(&outcome).expect("outcome serializes")
            );
        } else {
            fcr::print::print_summary(&outcome);
        }
        if let Some(t) = outcome.interrupted_at_s {
            eprintln!(
                "interrupted at t = {t} s: the outcome, flight log and recording cover the flight up to then"
            );
            ExitCode::from(130)
        } else if failed {
            ExitCode::from(EXIT_RUN)
        } else {
            ExitCode::SUCCESS
        }
    }
}
