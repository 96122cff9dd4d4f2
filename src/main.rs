//! `fcr`: the command line of fly-crash-recover; each command is a module of `cmd`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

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
    Run(cmd::run::Args),
    /// Validate a scenario and its vehicle without flying.
    Check(cmd::check::Args),
    /// Run a Monte Carlo sweep of a scenario's [monte_carlo] table.
    Sweep(cmd::sweep::Args),
    /// Merge the runs.csv of sweep (shard) directories into one directory.
    Merge(cmd::merge::Args),
    /// Replay a flight log through a collision detector and the point-of-collision estimator.
    Detect(cmd::detect::Args),
    /// Rebuild a logged crash in the simulator and compare the two crashes.
    ///
    /// From the log's mocap before --impact it rebuilds the approach, places a pole of
    /// --radius where the first touch must have been, flies that approach (recovery off) and
    /// writes DIR/scenario.toml, DIR/run.json, DIR/flight.csv, DIR/compare.json and
    /// DIR/compare.svg.
    Reconstruct(cmd::reconstruct::Args),
    /// Compare the simulated IMU with real flight logs; writes a Markdown report.
    Calibrate(cmd::calibrate::Args),
    /// Regenerate everything under results/ (seeded) and the results block of the README.
    Reproduce(cmd::reproduce::Args),
    /// Time the full closed-loop step against the bare rapier step of the same world.
    Bench(cmd::bench::Args),
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    match Cli::parse().command {
        Command::Run(a) => cmd::run::main(a),
        Command::Check(a) => cmd::check::main(a),
        Command::Sweep(a) => cmd::sweep::main(a),
        Command::Merge(a) => cmd::merge::main(a),
        Command::Detect(a) => cmd::detect::main(a),
        Command::Reconstruct(a) => cmd::reconstruct::main(a),
        Command::Calibrate(a) => cmd::calibrate::main(a),
        Command::Reproduce(a) => cmd::reproduce::main(a),
        Command::Bench(a) => cmd::bench::main(a),
    }
}

/// A closed stdout (`fcr run ... | head`) or stderr ends the process quietly with the status a
/// shell gives a pipe's writer (141), as other command-line tools do, instead of a panic on the
/// next print; any other failed print to stdout (a full disk) is an error, exit 1. Every file
/// is written before the results are printed. SIGPIPE itself stays ignored: the Rerun client writes to its
/// socket with `writev`, which raises it, and a viewer that goes away must cost a warning, not
/// the run.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        let print_failed = ["failed printing to stdout", "failed printing to stderr"]
            .iter()
            .any(|p| message.starts_with(p));
        if print_failed && message.contains("os error 32") {
            std::process::exit(141);
        }
        // Any other failed print of the results (stdout on a full disk): said on stderr, exit
        // 1; every file is written before the results are printed. (The progress lines a sweep
        // writes to stderr ignore a failed write: the sweep goes on.)
        if message.starts_with("failed printing to stdout") {
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "error: {message}");
            std::process::exit(1);
        }
        default(info);
    }));
}
