//! The figures of the results page (plotters SVG): the Tello at the wall like the paper's Fig. 9
//! (top view) and Fig. 10 (acceleration and velocity commands), and survival and goal-reached
//! rates against impact speed with and without recovery.

use std::path::Path;

use fcr_sim::world::ObstacleKind;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::closed_loop::{Observer, TickView, run};
use crate::config::Scenario;
use crate::outcome::Outcome;
use crate::sweep::output::Row;
use crate::sweep::stats::{Rate, wilson};

/// What a Tello flight shows in Fig. 9 and 10.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// (t, x, y) of the true position at 100 Hz.
    pub path: Vec<(f64, f64, f64)>,
    /// (t, a_x, a_y) of the IMU telemetry the ground computer receives (body frame).
    pub accel: Vec<(f64, f64, f64)>,
    /// (t, v_x, v_y) of the velocity commands the vehicle receives.
    pub command: Vec<(f64, f64, f64)>,
    /// The wall as a segment (x0, y0, x1, y1).
    pub wall: Option<(f64, f64, f64, f64)>,
}

impl Observer for Trace {
    fn on_start(&mut self, sc: &Scenario, _w: &fcr_sim::World, _seed: u64) {
        self.wall = sc.obstacles.iter().find_map(|o| match o.kind {
            ObstacleKind::Wall { center, size, yaw } => {
                let (dx, dy) = (yaw.cos() * size[0] / 2.0, yaw.sin() * size[0] / 2.0);
                Some((
                    center[0] - dx,
                    center[1] - dy,
                    center[0] + dx,
                    center[1] + dy,
                ))
            }
            _ => None,
        });
    }

    fn on_tick(&mut self, v: &TickView<'_>) {
        let s = v.state;
        if v.tick.is_multiple_of(10) {
            self.path.push((s.t, s.pos_world.x, s.pos_world.y));
        }
        for r in v.telemetry {
            self.accel.push((r.t, r.accel_body.x, r.accel_body.y));
        }
        if let Some(c) = v.velocity_target
            && v.tick.is_multiple_of(10)
        {
            self.command.push((s.t, c.vel_world.x, c.vel_world.y));
        }
    }
}

/// Fly `sc` with `seed`, tracing it.
pub fn trace(sc: &Scenario, seed: u64) -> (Outcome, Trace) {
    let mut t = Trace::default();
    let out = run(sc, seed, &mut t);
    (out, t)
}

pub(super) fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Fig. 9: one top view per flight (start, goal, wall, path, detections).
pub fn fig9(path: &Path, flights: &[(String, Scenario, Outcome, Trace)]) -> Result<(), String> {
    let root = SVGBackend::new(path, (420 * flights.len() as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, flights.len().max(1)));
    for ((title, sc, out, tr), area) in flights.iter().zip(panels.iter()) {
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(40)
            .build_cartesian_2d(-1.25f64..1.25, -1.75f64..1.5)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(err)?;
        if let Some((x0, y0, x1, y1)) = tr.wall {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x0, y0), (x1, y1)],
                    ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(6),
                )))
                .map_err(err)?;
        }
        chart
            .draw_series(LineSeries::new(
                tr.path.iter().map(|p| (p.1, p.2)),
                ShapeStyle::from(&BLUE).stroke_width(2),
            ))
            .map_err(err)?;
        let start = (sc.start.position[0], sc.start.position[1]);
        chart
            .draw_series(std::iter::once(Circle::new(start, 6, GREEN.filled())))
            .map_err(err)?;
        let goal = (sc.mission.goal[0], sc.mission.goal[1]);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                goal,
                9,
                BLACK.filled(),
            )))
            .map_err(err)?;
        let at = |t: f64| {
            tr.path
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .map(|p| (p.1, p.2))
        };
        chart
            .draw_series(
                out.detections
                    .iter()
                    .filter_map(|d| at(d.t))
                    .map(|p| Cross::new(p, 7, ShapeStyle::from(&RED).stroke_width(2))),
            )
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Fig. 10: the telemetry's horizontal acceleration and the velocity commands of one flight,
/// with its detections.
pub fn fig10(path: &Path, title: &str, out: &Outcome, tr: &Trace) -> Result<(), String> {
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(280);
    let t_end = tr.path.last().map_or(1.0, |p| p.0);
    let series = [
        (&top, &tr.accel[..], "acceleration (m/s²)", "a_x, a_y"),
        (
            &bottom,
            &tr.command[..],
            "velocity command (m/s)",
            "v_x, v_y",
        ),
    ];
    for (k, (area, data, ydesc, names)) in series.into_iter().enumerate() {
        let lim = data
            .iter()
            .map(|p| p.1.abs().max(p.2.abs()))
            .fold(0.1f64, f64::max)
            * 1.1;
        let caption = if k == 0 {
            format!("{title}: {names} (IMU telemetry)")
        } else {
            format!("{names} (commands)")
        };
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, -lim..lim)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .x_desc("t (s)")
            .y_desc(ydesc)
            .draw()
            .map_err(err)?;
        for (axis, color) in [(1usize, RED), (2, BLUE)] {
            let label = if axis == 1 { "x" } else { "y" };
            chart
                .draw_series(LineSeries::new(
                    data.iter()
                        .map(|p| (p.0, if axis == 1 { p.1 } else { p.2 })),
                    &color,
                ))
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        }
        chart
            .draw_series(
                out.detections
                    .iter()
                    .map(|d| PathElement::new(vec![(d.t, -lim), (d.t, lim)], BLACK.mix(0.5))),
            )
            .map_err(err)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Survival and goal-reached (of survived) rates in impact-speed bins of `width` m/s, over
/// the runs with a collision: (bin center, survival, goal reached if survived).
pub fn by_speed(rows: &[Row], width: f64) -> Vec<(f64, Rate, Rate)> {
    let runs: Vec<(f64, bool, bool)> = rows
        .iter()
        .filter_map(|r| {
            let v: f64 = r.get("impact_speed_mps")?.parse().ok()?;
            let s: bool = r.get("survived")?.parse().ok()?;
            let g: bool = r.get("reached_goal")?.parse().ok()?;
            Some((v, s, g))
        })
        .collect();
    let top = runs.iter().map(|r| r.0).fold(0.0, f64::max);
    let n = (top / width).ceil() as usize;
    (0..n)
        .filter_map(|b| {
            let (lo, hi) = (b as f64 * width, (b + 1) as f64 * width);
            let inb: Vec<_> = runs.iter().filter(|r| r.0 > lo && r.0 <= hi).collect();
            let survived = inb.iter().filter(|r| r.1).count();
            let goal = inb.iter().filter(|r| r.1 && r.2).count();
            (!inb.is_empty()).then(|| {
                (
                    lo + width / 2.0,
                    wilson(survived, inb.len()),
                    wilson(goal, survived),
                )
            })
        })
        .collect()
}

/// Survival and goal-reached rates against impact speed, with recovery and without.
pub fn speed_plot(
    path: &Path,
    recovery: &[(f64, Rate, Rate)],
    none: &[(f64, Rate, Rate)],
) -> Result<(), String> {
    let root = SVGBackend::new(path, (760, 440)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let x1 = recovery.iter().chain(none).map(|b| b.0).fold(0.0, f64::max) + 0.25;
    let mut chart = rate_chart(
        &root,
        "Crazyflie pole impacts: survival and goal reached",
        0.0..x1,
    )?;
    let lines = [
        (recovery, true, BLUE, "survival, recovery"),
        (recovery, false, GREEN, "goal reached if survived, recovery"),
        (none, true, RED, "survival, no recovery"),
        (
            none,
            false,
            MAGENTA,
            "goal reached if survived, no recovery",
        ),
    ];
    for (bins, surv, color, label) in lines {
        let pts: Vec<(f64, f64)> = bins
            .iter()
            .map(|b| (b.0, if surv { b.1 } else { b.2 }))
            .filter(|p| p.1.n > 0)
            .map(|p| (p.0, p.1.rate))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), &color))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(err)?;
    }
    legend_and_present(&mut chart, &root)
}

/// A chart of rates (0 to 1) against impact speed over `x` (m/s), with its caption and mesh.
pub(super) fn rate_chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    x: std::ops::Range<f64>,
) -> Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>, String> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(x, 0.0..1.05)
        .map_err(err)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .x_desc("impact speed (m/s)")
        .y_desc("rate")
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Draw a rate chart's legend (lower left) and write the file.
pub(super) fn legend_and_present<'a, 'b>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    root: &DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
) -> Result<(), String>
where
    'b: 'a,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}
