//! `fcr bench`: time the full closed-loop step against the bare rapier step of the same world.

use std::path::PathBuf;
use std::process::ExitCode;

use fcr::load_scenario;

use super::input_error;

/// Time the full closed-loop step against the bare rapier step of the same world.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (default: scenarios/cf_pole_headon.toml).
    pub scenario: Option<PathBuf>,
    /// Steps to time for each measurement (over all its rounds), 1000 to 100000000.
    #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1000..=100_000_000))]
    pub steps: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        scenario,
        steps,
        json,
    } = args;
    {
        let path = scenario.unwrap_or_else(|| PathBuf::from("scenarios/cf_pole_headon.toml"));
        let sc = match load_scenario(&path) {
            Ok(s) => s,
            Err(e) => return input_error(e),
        };
        let r = fcr::bench::bench(&sc, steps);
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
            println!("{} worlds in lockstep, per world:", r.lockstep_worlds);
            println!("  bare rapier step{:8.3} µs", r.lockstep_rapier_step_us);
            println!("  full closed loop{:8.3} µs", r.lockstep_full_step_us);
            println!("  ratio full/bare {:8.3}", r.lockstep_ratio);
            println!("  speed-up of the full loop{:6.2}x", r.lockstep_speedup);
        }
        ExitCode::SUCCESS
    }
}
