//! `fcr detect`: replay a flight log through a collision detector and the point-of-collision estimator.

use std::path::PathBuf;
use std::process::ExitCode;

use super::{EXIT_INPUT, input_error};

/// Replay a flight log through a collision detector and the point-of-collision estimator.
#[derive(clap::Args)]
pub struct Args {
    /// Flight-log CSV.
    pub log: PathBuf,
    /// Vehicle file (detector parameters, ε for the point of collision).
    #[arg(long)]
    pub vehicle: PathBuf,
    /// Detector: `paper` or `consistency` (default: the vehicle's).
    #[arg(long)]
    pub detector: Option<String>,
    /// True collision times (s), comma-separated, for detection rate, latency and false positives.
    #[arg(long, value_delimiter = ',')]
    pub truth: Option<Vec<f64>>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Run the command.
pub fn main(args: Args) -> ExitCode {
    let Args {
        log,
        vehicle,
        detector,
        truth,
        json,
    } = args;
    {
        let v = match fcr::config::load_vehicle(&vehicle) {
            Ok(v) => v,
            Err(e) => return input_error(e),
        };
        let rows = match fcr::flight_log::read(&log) {
            Ok(r) => r,
            Err(e) => return input_error(e),
        };
        // A low-level vehicle's log carries its thrust commands: where they are missing the
        // detector's z test compares the accelerometer with an older command, or with none (a
        // velocity-command vehicle has none to log, and its detector does without).
        let no_thrust = rows.iter().filter(|r| r.thrust_acc.is_nan()).count();
        if no_thrust > 0 && v.params.interface == fcr_sim::params::Interface::LowLevel {
            eprintln!(
                "warning: {}: {no_thrust} of {} samples have no thrust_acc (NaN): the detector's z test holds the last command before them, and has none before the first ({} is a low-level vehicle, whose logs carry the thrust command)",
                log.display(),
                rows.len(),
                vehicle.display()
            );
        }
        if let Some(w) = fcr::flight_log::sparse_warning(&rows) {
            eprintln!("warning: {}: {w}", log.display());
        }
        // Without poses nothing tells flight from the ground: the whole log is armed, take-off
        // and landing included, and a detection there counts as a false positive.
        if !rows.is_empty() && rows.iter().all(|r| r.pose.is_none()) {
            eprintln!(
                "warning: {}: no mocap pose in any sample: the whole log counts as armed flight (take-off and landing too), so their detections count as false positives",
                log.display()
            );
        }
        let name = detector.unwrap_or_else(|| v.detector.default.clone());
        // Replaying a log needs a detector: `none`, valid for a flight, is not one here.
        if !fcr_controllers::detector::names().contains(&name.as_str()) {
            eprintln!(
                "error: --detector: a replay needs a detector: expected one of {}, got `{name}`",
                fcr_controllers::detector::names().join(", ")
            );
            return ExitCode::from(EXIT_INPUT);
        }
        if let Some(t) = truth
            .as_ref()
            .and_then(|v| v.iter().find(|t| !t.is_finite()))
        {
            eprintln!("error: --truth: expected finite impact times (s), got {t}");
            return ExitCode::from(EXIT_INPUT);
        }
        // Each impact once, within the log: a time outside it can only be missed, and a time
        // named twice would be scored twice on one detection.
        if let Some(truth) = &truth {
            let (first, last) = (rows[0].t, rows[rows.len() - 1].t);
            if let Some(t) = truth.iter().find(|t| **t < first || **t > last) {
                let msg = format!(
                    "--truth: impact time {t} s lies outside the log {} ({first} to {last} s)",
                    log.display()
                );
                eprintln!("error: {}", fcr::error::compact_numbers(&msg));
                return ExitCode::from(EXIT_INPUT);
            }
            // A detection scores the impacts it follows within the window: two impacts closer
            // than that would be scored on one detection.
            let window = fcr::outcome::DETECTION_WINDOW_S;
            let mut sorted = truth.clone();
            sorted.sort_by(f64::total_cmp);
            if let Some(w) = sorted.windows(2).find(|w| w[1] - w[0] < window) {
                let msg = format!(
                    "--truth: impact times {} and {} s are less than the {window} s apart that a detection is matched to an impact in (one detection would score both): expected each impact once, {window} s or more apart",
                    w[0], w[1]
                );
                eprintln!("error: {}", fcr::error::compact_numbers(&msg));
                return ExitCode::from(EXIT_INPUT);
            }
        }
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
}
