//! `fcr`: the command line of fly-crash-recover.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fcr::closed_loop::{Observer, Observers};
use fcr::flight_log::FlightLogWriter;
use fcr::viz::{RerunRecorder, RerunSink, VizOptions};
use fcr::{load_scenario, run};

/// Quadrotor collision and recovery testbed.
#[derive(Parser)]
#[command(name = "fcr", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a scenario headless and report the outcome.
    Run {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Seed of the run (default: the scenario's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Print exactly one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Send the run to Rerun: a path ending in .rrd, a rerun+http://HOST:PORT/proxy URL, or
        /// `spawn` to start the viewer.
        #[arg(long, value_name = "SINK")]
        rerun: Option<RerunSink>,
        /// Rate of the 3D visuals in Rerun (Hz); time series are always at the physics rate.
        #[arg(long, value_name = "HZ", default_value_t = 100.0)]
        rerun_rate: f64,
        /// Write the ground computer's view of the run as a flight-log CSV.
        #[arg(long, value_name = "OUT.csv")]
        flight_log: Option<PathBuf>,
        /// Collision detector: `paper`, `consistency` or `none` (default: the scenario's).
        #[arg(long)]
        detector: Option<String>,
        /// Where the detector runs: `telemetry` (ground computer, the IMU telemetry) or
        /// `onboard` (flight computer, the full-rate IMU) (default: the scenario's).
        #[arg(long, value_name = "PATH")]
        detector_data: Option<String>,
        /// Fly run INDEX of the scenario's [monte_carlo] sweep: its seed and sampled values,
        /// exactly as `fcr sweep` flew it (the `index` column of runs.csv).
        #[arg(long, value_name = "INDEX", conflicts_with = "seed")]
        sweep_run: Option<u64>,
    },
    /// Validate a scenario and its vehicle without flying.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// Run a Monte Carlo sweep of a scenario's [monte_carlo] table.
    Sweep {
        /// Scenario file with a [monte_carlo] table.
        scenario: PathBuf,
        /// Number of runs (default: the table's `runs`).
        #[arg(long)]
        runs: Option<u64>,
        /// Worker threads (default: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Output directory.
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
        /// Continue a stopped sweep in --out without repeating or losing runs.
        #[arg(long)]
        resume: bool,
        /// Run only shard K of N (1-based): runs with index % N == K - 1.
        #[arg(long, value_name = "K/N", default_value = "1/1")]
        shard: String,
        /// Send the selected runs to Rerun (a .rrd path or a rerun+http:// URL), one recording
        /// each, plus a summary recording.
        #[arg(long, value_name = "SINK")]
        rerun: Option<RerunSink>,
        /// Which runs go to Rerun besides the summary: failures, all, none, or every:N.
        #[arg(long, value_name = "WHICH", default_value = "failures")]
        rerun_runs: fcr::sweep::RunSelection,
        /// Collision detector: `paper`, `consistency` or `none` (default: the scenario's).
        #[arg(long)]
        detector: Option<String>,
        /// Where the detector runs: `telemetry` (ground computer, the IMU telemetry) or
        /// `onboard` (flight computer, the full-rate IMU) (default: the scenario's).
        #[arg(long, value_name = "PATH")]
        detector_data: Option<String>,
    },
    /// Merge the runs.csv of sweep (shard) directories into one directory.
    Merge {
        /// Sweep directories.
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Replay a flight log through a collision detector and the point-of-collision estimator.
    Detect {
        /// Flight-log CSV.
        log: PathBuf,
        /// Vehicle file (detector parameters, ε for the point of collision).
        #[arg(long)]
        vehicle: PathBuf,
        /// Detector: `paper` or `consistency` (default: the vehicle's).
        #[arg(long)]
        detector: Option<String>,
        /// True collision times (s), comma-separated, for detection rate, latency and false positives.
        #[arg(long, value_delimiter = ',')]
        truth: Option<Vec<f64>>,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Rebuild a logged crash in the simulator and compare the two crashes.
    ///
    /// From the log's mocap before --impact it rebuilds the approach, places a pole of
    /// --radius where the first touch must have been, flies that approach (recovery off) and
    /// writes DIR/scenario.toml, DIR/run.json, DIR/flight.csv, DIR/compare.json and
    /// DIR/compare.svg.
    Reconstruct {
        /// Flight-log CSV with mocap columns.
        log: PathBuf,
        /// Vehicle file of the logged vehicle.
        #[arg(long)]
        vehicle: PathBuf,
        /// Time of the first touch in the log (s).
        #[arg(long, value_name = "T", allow_negative_numbers = true)]
        impact: f64,
        /// Pole radius (m).
        #[arg(long, value_name = "R", allow_negative_numbers = true)]
        radius: f64,
        /// Lateral offset of the pole's axis from the line of motion, left positive (m)
        /// (default: the leading part that the logged yaw response points to).
        #[arg(long, value_name = "M", allow_negative_numbers = true)]
        offset: Option<f64>,
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Seed of the simulated flight.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write one Rerun recording with both flights (.rrd path or rerun+http:// URL).
        #[arg(long, value_name = "SINK")]
        rerun: Option<RerunSink>,
    },
    /// Compare the simulated IMU with real flight logs; writes a Markdown report.
    Calibrate {
        /// Directory of the real flight logs.
        #[arg(long, default_value = "../shared/flight-logs")]
        logs: PathBuf,
        /// Directory of the bundled scenarios.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// Report file.
        #[arg(long, default_value = "results/calibration.md")]
        out: PathBuf,
    },
    /// Regenerate everything under results/ (seeded) and the results block of the README.
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Directory of the bundled scenarios.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// Directory of the real flight logs (skipped when absent).
        #[arg(long, default_value = "../shared/flight-logs")]
        logs: PathBuf,
        /// A few runs per study: checks the pipeline in seconds; the numbers mean nothing.
        #[arg(long)]
        quick: bool,
        /// Worker threads (default: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// README whose results block is rewritten.
        #[arg(long, default_value = "README.md")]
        readme: PathBuf,
        /// Leave the README alone.
        #[arg(long)]
        no_readme: bool,
    },
    /// Time the full closed-loop step against the bare rapier step of the same world.
    Bench {
        /// Scenario file (default: scenarios/cf_pole_headon.toml).
        scenario: Option<PathBuf>,
        /// Steps to time for each measurement.
        #[arg(long, default_value_t = 200_000)]
        steps: u64,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Exit code for bad input.
const EXIT_INPUT: u8 = 2;
/// Exit code when a run cannot be carried out (an output cannot be opened).
const EXIT_RUN: u8 = 1;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            seed,
            json,
            rerun,
            rerun_rate,
            flight_log,
            detector,
            detector_data,
            sweep_run,
        } => {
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
            if let Some(r) = recorder
                && let Err(e) = r.finish()
            {
                eprintln!("warning: {e}");
            }
            let mut failed = false;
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
        Command::Reconstruct {
            log,
            vehicle,
            impact,
            radius,
            offset,
            out,
            seed,
            rerun,
        } => {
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
        Command::Check { scenario } => match load_scenario(&scenario) {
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
        },
        Command::Sweep {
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
        } => {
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
            if sc.monte_carlo.is_none() {
                eprintln!(
                    "error: {}: the scenario has no [monte_carlo] table",
                    scenario.display()
                );
                return ExitCode::from(EXIT_INPUT);
            }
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
            match fcr::sweep::sweep(&sc, &opts) {
                Ok(n) => {
                    let secs = t0.elapsed().as_secs_f64();
                    eprintln!(
                        "{n} runs in {secs:.1} s ({:.1} runs/s)",
                        n as f64 / secs.max(1e-9)
                    );
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(EXIT_RUN);
                }
            }
            let code = report_dir(&out);
            if fcr::sweep::STOP.load(std::sync::atomic::Ordering::SeqCst) {
                eprintln!(
                    "stopped by Ctrl-C: continue with --resume --out {}",
                    out.display()
                );
                return ExitCode::from(130);
            }
            code
        }
        Command::Merge { dirs, out } => {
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
        Command::Detect {
            log,
            vehicle,
            detector,
            truth,
            json,
        } => {
            let v = match fcr::config::load_vehicle(&vehicle) {
                Ok(v) => v,
                Err(e) => return input_error(e),
            };
            let rows = match fcr::flight_log::read(&log) {
                Ok(r) => r,
                Err(e) => return input_error(e),
            };
            let name = detector.unwrap_or_else(|| v.detector.default.clone());
            if let Err(m) = fcr::config::check_detector_for(&name, &v.detector) {
                eprintln!("error: --detector: {m}");
                return ExitCode::from(EXIT_INPUT);
            }
            let Some(report) = fcr::replay::replay(&rows, &v, &name, truth.as_deref()) else {
                eprintln!(
                    "error: --detector: expected one of {}, got `{name}`",
                    fcr_controllers::detector::names().join(", ")
                );
                return ExitCode::from(EXIT_INPUT);
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&report).expect("report serializes")
                );
            } else {
                fcr::print::print_replay(&log, &report);
            }
            ExitCode::SUCCESS
        }
        Command::Reproduce {
            out,
            scenarios,
            logs,
            quick,
            jobs,
            readme,
            no_readme,
        } => {
            stop_sweep_on_ctrl_c();
            let opts = fcr::reproduce::Options {
                out,
                scenarios,
                logs,
                quick,
                jobs,
                readme: (!no_readme).then_some(readme),
            };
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
        Command::Calibrate {
            logs,
            scenarios,
            out,
        } => {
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
        Command::Bench {
            scenario,
            steps,
            json,
        } => {
            let path = scenario.unwrap_or_else(|| PathBuf::from("scenarios/cf_pole_headon.toml"));
            let sc = match load_scenario(&path) {
                Ok(s) => s,
                Err(e) => return input_error(e),
            };
            let r = fcr::bench::bench(&sc, steps.max(1000));
            if json {
                println!("{}", serde_json::to_string(&r).expect("report serializes"));
            } else {
                println!(
                    "scenario          {} at {} Hz, {} steps per measurement",
                    r.scenario, r.physics_hz, r.steps
                );
                println!("bare rapier step  {:8.3} µs", r.rapier_step_us);
                println!("full closed loop  {:8.3} µs", r.full_step_us);
                println!("ratio full/bare   {:8.3}", r.ratio);
                println!("steps per second  {:8.0}", r.steps_per_second);
                println!("real-time factor  {:8.1}x", r.real_time_factor);
                println!("headless run      {:8.1} ms", r.headless_run_ms);
                println!("run saved to .rrd {:8.1} ms", r.rrd_run_ms);
                println!("ratio rrd/headless{:8.3}", r.rrd_ratio);
            }
            ExitCode::SUCCESS
        }
    }
}

/// `--detector` and `--detector-data` on a loaded scenario; a bad value is an input error.
fn apply_detector(
    sc: &mut fcr::Scenario,
    detector: &Option<String>,
    data: &Option<String>,
) -> Result<(), ExitCode> {
    fcr::config::override_detector(sc, detector.as_deref(), data.as_deref()).map_err(|msg| {
        eprintln!("error: {msg}");
        ExitCode::from(EXIT_INPUT)
    })
}

fn input_error(e: fcr::InputError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(EXIT_INPUT)
}

fn report_dir(out: &std::path::Path) -> ExitCode {
    match fcr::sweep::finish_dir(out) {
        Ok(s) => {
            fcr::print::print_summary_line(&s);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_RUN)
        }
    }
}

/// What the first Ctrl-C stops: 1 the run (`fcr run`), 2 the sweep (`fcr sweep`, `fcr
/// reproduce`). A second Ctrl-C quits at once.
static CTRL_C_STOPS: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

fn on_ctrl_c(stops: u8) {
    extern "C" fn on_sigint(_: libc::c_int) {
        let flag = match CTRL_C_STOPS.load(std::sync::atomic::Ordering::SeqCst) {
            1 => &fcr::closed_loop::INTERRUPT,
            _ => &fcr::sweep::STOP,
        };
        if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
            // SAFETY: _exit is async-signal-safe.
            unsafe { libc::_exit(130) };
        }
    }
    CTRL_C_STOPS.store(stops, std::sync::atomic::Ordering::SeqCst);
    // SAFETY: the handler only touches atomics and calls _exit, all async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t);
    }
}

/// First Ctrl-C: end the run at the next step and write everything.
fn end_run_on_ctrl_c() {
    on_ctrl_c(1);
}

/// First Ctrl-C: start no new run; the runs in flight finish and are written, and so are the
/// reports. A second Ctrl-C ends the process at once (every finished row is already on disk).
fn stop_sweep_on_ctrl_c() {
    on_ctrl_c(2);
}
