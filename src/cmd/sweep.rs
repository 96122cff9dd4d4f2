//! `fcr sweep`: run a Monte Carlo sweep of a scenario's [monte_carlo] table.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::load_scenario;
use fcr::viz::RerunSink;

use super::{EXIT_INPUT, EXIT_RUN, apply_detector, input_error, report_dir, stop_sweep_on_ctrl_c};

/// Run a Monte Carlo sweep of a scenario's [monte_carlo] table.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file with a [monte_carlo] table.
    pub scenario: PathBuf,
    /// Number of runs (default: the table's `runs`).
    #[arg(long)]
    pub runs: Option<u64>,
    /// Worker threads, at most 1024 (default 0: one per core).
    #[arg(long, default_value_t = 0, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=fcr::sweep::MAX_JOBS as u64))]
    pub jobs: usize,
    /// Output directory.
    #[arg(long, default_value = "sweep")]
    pub out: PathBuf,
    /// Continue a stopped sweep in --out without repeating or losing runs.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N (1-based): runs with index % N == K - 1.
    #[arg(long, value_name = "K/N", default_value = "1/1")]
    pub shard: String,
    /// Send the selected runs to Rerun (a .rrd path or a rerun+http:// URL), one recording
    /// each, plus a summary recording.
    #[arg(long, value_name = "SINK")]
    pub rerun: Option<RerunSink>,
    /// Which runs go to Rerun besides the summary: failures, all, none, or every:N.
    #[arg(long, value_name = "WHICH", default_value = "failures")]
    pub rerun_runs: fcr::sweep::RunSelection,
    /// Collision detector: `paper`, `consistency` or `none` (default: the scenario's).
    #[arg(long)]
    pub detector: Option<String>,
    /// Where the detector runs: `telemetry` (ground computer, the IMU telemetry) or
    /// `onboard` (flight computer, the full-rate IMU) (default: the scenario's).
    #[arg(long, value_name = "PATH")]
    pub detector_data: Option<String>,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        scenario,
        runs,
        jobs,
        out,
        resume,
        shard,
        rerun,
        rerun_runs,
        detector,
        detector_data,
    } = args;
    {
        let mut sc = match load_scenario(&scenario) {
            Ok(s) => s,
            Err(e) => return input_error(e),
        };
        if let Err(code) = apply_detector(&mut sc, &detector, &detector_data) {
            return code;
        }
        let shard = match fcr::sweep::parse_shard(&shard) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: --shard: {e}");
                return ExitCode::from(EXIT_INPUT);
            }
        };
        if let Some(n) = runs
            && !(1..=fcr::config::MAX_RUNS).contains(&n)
        {
            eprintln!(
                "error: --runs: expected 1 to {} runs, got {n}",
                fcr::config::MAX_RUNS
            );
            return ExitCode::from(EXIT_INPUT);
        }
        if sc.monte_carlo.is_none() {
            eprintln!(
                "error: {}: the scenario has no [monte_carlo] table",
                scenario.display()
            );
            return ExitCode::from(EXIT_INPUT);
        }
        if let Some(refused) = super::unwritable_rerun(rerun.as_ref(), &[&scenario]) {
            return refused;
        }
        let rerun_file = match &rerun {
            Some(RerunSink::File(path)) => path.display().to_string(),
            _ => String::new(),
        };
        let opts = fcr::sweep::SweepOptions {
            runs,
            jobs,
            out: out.clone(),
            resume,
            shard,
            rerun: match rerun {
                None => None,
                Some(RerunSink::File(path)) => match fcr::viz::SharedFile::create(&path) {
                    Ok(f) => Some((RerunSink::Shared(f), rerun_runs)),
                    Err(e) => {
                        eprintln!("error: --rerun: {e}");
                        return ExitCode::from(EXIT_RUN);
                    }
                },
                Some(RerunSink::Spawn) => {
                    eprintln!(
                        "error: --rerun: a sweep streams to a .rrd file or a rerun+http:// URL, not `spawn`"
                    );
                    return ExitCode::from(EXIT_INPUT);
                }
                Some(other) => Some((other, rerun_runs)),
            },
        };
        stop_sweep_on_ctrl_c();
        let t0 = std::time::Instant::now();
        let recordings_failed = match fcr::sweep::sweep(&sc, &opts) {
            Ok(done) => {
                let secs = t0.elapsed().as_secs_f64().max(1e-9);
                eprintln!(
                    "{} runs in {secs:.1} s ({:.1} runs/s, {:.2} M world-steps/s)",
                    done.runs,
                    done.runs as f64 / secs,
                    done.world_steps as f64 / secs / 1e6
                );
                done.recordings_failed
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(match e {
                    fcr::sweep::SweepError::Setup(_) => EXIT_INPUT,
                    fcr::sweep::SweepError::Run(_) => EXIT_RUN,
                });
            }
        };
        let code = report_dir(&out);
        if fcr::sweep::STOP.load(std::sync::atomic::Ordering::SeqCst) {
            eprintln!(
                "stopped by Ctrl-C: continue with --resume --out {}",
                out.display()
            );
            return ExitCode::from(130);
        }
        if recordings_failed > 0 {
            // The rows and the summary are whole; what was asked of Rerun is not.
            eprintln!(
                "error: {recordings_failed} Rerun recording{} could not be written whole to {rerun_file} (above); the runs and the summary in {} are complete",
                if recordings_failed == 1 { "" } else { "s" },
                out.display()
            );
            if code == ExitCode::SUCCESS {
                return ExitCode::from(EXIT_RUN);
            }
        }
        code
    }
}
