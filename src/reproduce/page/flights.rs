//! The results page's flights of the Tello at the wall and the real flights.

use std::fmt::Write as _;

use crate::reproduce::Results;

/// The Tello at the wall: the paper's Fig. 9 and 10 and each orientation's detections.
pub(super) fn tello_section(r: &Results) -> String {
    let mut md = String::new();
    md.push_str("\n## Tello at the wall (the paper's Fig. 9 and 10)\n\n![top views](tello_fig9.svg)\n\nStart (green), goal (black triangle), wall (grey), path (blue), detections (red crosses); seed 1 of each scenario.\n\n![acceleration and commands](tello_fig10.svg)\n\n| scenario | detections (s, test) | collisions | goal reached (s) | goal reached, seeds 1-5 |\n|---|---|---|---|---|\n");
    for (name, _, out, _, reached) in &r.tello {
        let dets: Vec<String> = out
            .detections
            .iter()
            .map(|d| format!("{:.2} {}", d.t, d.test))
            .collect();
        let mut hits: Vec<f64> = out.collisions.iter().map(|c| c.t).collect();
        hits.dedup_by(|a, b| (*a - *b).abs() < 0.2);
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {reached}/5 |",
            dets.join(", "),
            hits.len(),
            out.time_to_goal_s.map_or("-".into(), |t| format!("{t:.1}"))
        );
    }
    md
}

/// The real flights present through `fcr detect`.
pub(super) fn real_flights_section(r: &Results) -> String {
    let mut md = String::new();
    md.push_str("\n## Real flights\n\n");
    if r.real.is_empty() {
        md.push_str(
            "The real flight logs (`../shared/flight-logs`) are not present here: skipped.\n",
        );
    } else {
        md.push_str(&format!("The real Crazyflie flights present (100 Hz telemetry) through `fcr detect`, scored against the impact times of `calibration_report::REAL_FLIGHTS` (the first sample of each impact's spike, read off the logs: a latency of 0 means the detector fires on that first sample, not that it beats the physics); armed flight is from {} s after take-off while above {} m.\n\n| flight | detector | detections | impact latency (ms) | false positives | armed flight (min) |\n|---|---|---|---|---|---|\n", crate::flight_log::ARMED_AFTER_TAKEOFF_S, crate::flight_log::ARMED_MIN_HEIGHT_M));
        for (file, det, rep) in &r.real {
            let t = rep.truth.as_ref();
            let _ = writeln!(
                md,
                "| {file} | {det} | {} | {} | {} | {:.2} |",
                rep.detections.len(),
                t.and_then(|t| t.latencies_s.first().copied().flatten())
                    .map_or("missed".into(), |l| format!("{:.0}", 1e3 * l)),
                t.map_or(0, |t| t.false_positives),
                rep.armed_minutes
            );
        }
    }
    md
}
