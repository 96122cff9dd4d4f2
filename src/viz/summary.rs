//! The summary recording of a sweep: what its envelope looks like.
//!
//! - `world/runs/<outcome>`: every run's path (decimated to 20 ms) in one 3D scene beside the
//!   base scenario's obstacles, one batch per outcome (reached the goal, survived, landed,
//!   crashed), each strip labelled with its run index; `world/contacts/<outcome>`: the first
//!   contact points, labelled likewise.
//! - `envelope/outcome/<outcome>` and `envelope/latency_ms/<detected|missed>`: points on the
//!   `impact_speed_cm_per_s` timeline (the first touch's speed in cm/s), so the plots read as
//!   outcome and latency against impact speed; `envelope/run_index` carries the run index at
//!   each point, and `events` a line per run: `fcr run SWEEP --sweep-run I --rerun ...` opens it.

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, Horizontal, Spatial3DView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

use rerun::{RecordingStream, RecordingStreamResult};

use super::sink::{RerunSink, open_stream, with_panels_collapsed};
use crate::config::Scenario;

/// What the summary needs of one run.
#[derive(Debug, Clone)]
pub struct SummaryRun {
    /// Run index.
    pub index: u64,
    /// Decimated path of the center of mass (m).
    pub path: Vec<[f32; 3]>,
    /// First contact point (m) and the speed at it (m/s).
    pub contact: Option<([f32; 3], f64)>,
    /// Detection latency of the first collision (s).
    pub latency_s: Option<f64>,
    /// Survived.
    pub survived: bool,
    /// Reached the goal.
    pub reached_goal: bool,
    /// Landed by the supervisor.
    pub landed: bool,
}

/// The outcome classes, their colours and their plotted values.
const CLASSES: [(&str, [u8; 3], f64); 4] = [
    ("reached_goal", [40, 170, 60], 1.0),
    ("survived", [60, 120, 220], 0.75),
    ("landed", [230, 150, 30], 0.5),
    ("crashed", [220, 40, 40], 0.0),
];

fn class(r: &SummaryRun) -> usize {
    if !r.survived {
        3
    } else if r.reached_goal {
        0
    } else if r.landed {
        2
    } else {
        1
    }
}

/// Write the summary recording of a sweep of `sc` with `runs`.
pub fn record_envelope(sc: &Scenario, sink: &RerunSink, runs: &[SummaryRun]) -> Result<(), String> {
    let blueprint = with_panels_collapsed(
        Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("Every run, by outcome (green goal, blue survived, orange landed, red crashed)")
                .with_origin("world")
                .into(),
            Vertical::new([
                TimeSeriesView::new("Outcome against impact speed (cm/s): 1 goal, 0.75 survived, 0.5 landed, 0 crashed")
                    .with_origin("envelope/outcome")
                    .into(),
                TimeSeriesView::new("Detection latency (ms) against impact speed (cm/s); missed at -5")
                    .with_origin("envelope/latency_ms")
                    .into(),
                TextLogView::new("Runs").with_origin("events").into(),
            ])
            .into(),
        ])
        .with_column_shares([0.55, 0.45]),
        ),
        TimePanel::new()
            .with_timeline("impact_speed_cm_per_s")
            .with_state(PanelState::Collapsed),
    );
    let rec = open_stream(
        sink,
        &format!("{}-summary", sc.name),
        &format!("{} sweep summary", sc.name),
        blueprint,
    )?;
    log_scene(&rec, sc, runs).map_err(|e| e.to_string())?;
    log_by_speed(&rec, sc, runs).map_err(|e| e.to_string())?;
    super::sink::finish_stream(&rec, sink)
}

/// The 3D scene (obstacles, goal, every run's path and first contact by outcome) and the
/// styles of the plotted series.
fn log_scene(
    rec: &RecordingStream,
    sc: &Scenario,
    runs: &[SummaryRun],
) -> RecordingStreamResult<()> {
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    super::scene::log_obstacles(rec, sc)?;
    rec.log_static(
        "world/mission/goal",
        &rerun::Points3D::new([[
            sc.mission.goal.x as f32,
            sc.mission.goal.y as f32,
            sc.mission.goal.z as f32,
        ]])
        .with_radii([0.03])
        .with_colors([[40u8, 200, 40]])
        .with_labels(["goal"]),
    )?;
    for (k, (name, color, _)) in CLASSES.iter().enumerate() {
        let mine: Vec<&SummaryRun> = runs.iter().filter(|r| class(r) == k).collect();
        if mine.is_empty() {
            continue;
        }
        rec.log_static(
            format!("world/runs/{name}"),
            &rerun::LineStrips3D::new(mine.iter().map(|r| r.path.clone()))
                .with_radii([0.003])
                .with_colors([*color])
                .with_labels(mine.iter().map(|r| format!("run {}", r.index))),
        )?;
        let hits: Vec<&&SummaryRun> = mine.iter().filter(|r| r.contact.is_some()).collect();
        rec.log_static(
            format!("world/contacts/{name}"),
            &rerun::Points3D::new(hits.iter().map(|r| r.contact.unwrap().0))
                .with_radii([0.008])
                .with_colors([*color])
                .with_labels(hits.iter().map(|r| format!("run {}", r.index))),
        )?;
        rec.log_static(
            format!("envelope/outcome/{name}"),
            &rerun::SeriesPoints::new()
                .with_colors([*color])
                .with_names([*name])
                .with_markers([rerun::components::MarkerShape::Circle])
                .with_marker_sizes([3.0]),
        )?;
    }
    for (name, color, marker) in [
        (
            "detected",
            [60u8, 120, 220],
            rerun::components::MarkerShape::Circle,
        ),
        (
            "missed",
            [220, 40, 40],
            rerun::components::MarkerShape::Cross,
        ),
    ] {
        rec.log_static(
            format!("envelope/latency_ms/{name}"),
            &rerun::SeriesPoints::new()
                .with_colors([color])
                .with_names([name])
                .with_markers([marker])
                .with_marker_sizes([3.0]),
        )?;
    }
    rec.log_static(
        "envelope/run_index",
        &rerun::SeriesPoints::new()
            .with_colors([[150u8, 150, 150]])
            .with_names(["run index"])
            .with_markers([rerun::components::MarkerShape::Plus])
            .with_marker_sizes([1.0]),
    )?;
    Ok(())
}

/// Each run's outcome, latency, index and how to fly it, at its impact speed.
fn log_by_speed(
    rec: &RecordingStream,
    sc: &Scenario,
    runs: &[SummaryRun],
) -> RecordingStreamResult<()> {
    let mut hit: Vec<&SummaryRun> = runs.iter().filter(|r| r.contact.is_some()).collect();
    hit.sort_by(|a, b| a.contact.unwrap().1.total_cmp(&b.contact.unwrap().1));
    for r in hit {
        let (_, speed) = r.contact.unwrap();
        rec.set_time_sequence("impact_speed_cm_per_s", (speed * 100.0).round() as i64);
        let (name, _, value) = CLASSES[class(r)];
        rec.log(
            format!("envelope/outcome/{name}"),
            &rerun::Scalars::single(value),
        )?;
        match r.latency_s {
            Some(l) => rec.log(
                "envelope/latency_ms/detected",
                &rerun::Scalars::single(1e3 * l),
            ),
            None => rec.log("envelope/latency_ms/missed", &rerun::Scalars::single(-5.0)),
        }?;
        rec.log(
            "envelope/run_index",
            &rerun::Scalars::single(r.index as f64),
        )?;
        rec.log(
            "events",
            &rerun::TextLog::new(format!(
                "run {}: {} at {speed:.2} m/s, {}; fly it: fcr run {} --sweep-run {} --rerun run.rrd",
                r.index,
                name.replace('_', " "),
                r.latency_s
                    .map_or("not detected".to_string(), |l| format!("detected in {:.0} ms", 1e3 * l)),
                sc.path.display(),
                r.index
            )),
        )
        ?;
    }
    Ok(())
}
