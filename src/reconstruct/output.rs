//! The comparison drawn: an SVG of the logged and simulated traces, and one Rerun recording
//! holding both flights on one timeline.

use std::path::Path;

use plotters::prelude::*;
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TimeSeriesView, Vertical};

use crate::flight_log::LogRow;
use crate::viz::{RerunSink, open_stream};

/// Time before the touch that the drawings show (s).
const BEFORE_S: f64 = 0.05;
/// Time after the touch that the drawings show (s).
const AFTER_S: f64 = 0.3;

type Channel = (&'static str, &'static str, fn(&LogRow) -> f64);

const CHANNELS: [Channel; 3] = [
    ("|a_xy| (m/s²)", "accel_xy", |r| {
        r.accel[0].hypot(r.accel[1])
    }),
    ("gz (rad/s)", "gyro_z", |r| r.gyro[2]),
    ("|(gx, gy)| (rad/s)", "gyro_xy", |r| {
        r.gyro[0].hypot(r.gyro[1])
    }),
];

fn window(rows: &[LogRow], t0: f64, f: fn(&LogRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.t >= t0 - BEFORE_S && r.t <= t0 + AFTER_S)
        .map(|r| ((r.t - t0) * 1000.0, f(r)))
        .collect()
}

/// Three panels (|a_xy|, gz, |(gx, gy)|) against the time since the touch, the logged flight in
/// blue and the simulated one in red.
pub fn write_svg(
    path: &Path,
    title: &str,
    real: &[LogRow],
    t_real: f64,
    sim: &[LogRow],
    t_sim: f64,
) -> Result<(), String> {
    let root = SVGBackend::new(path, (760, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 18))
        .map_err(|e| e.to_string())?;
    let panels = root.split_evenly((3, 1));
    for (panel, (label, _, f)) in panels.iter().zip(CHANNELS) {
        let a = window(real, t_real, f);
        let b = window(sim, t_sim, f);
        let lo = a.iter().chain(&b).map(|p| p.1).fold(0.0f64, f64::min);
        let hi = a.iter().chain(&b).map(|p| p.1).fold(0.0f64, f64::max);
        let pad = ((hi - lo) * 0.08).max(0.5);
        let mut chart = ChartBuilder::on(panel)
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(52)
            .build_cartesian_2d(
                (-BEFORE_S * 1000.0)..(AFTER_S * 1000.0),
                (lo - pad)..(hi + pad),
            )
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .light_line_style(TRANSPARENT)
            .x_desc("time since the touch (ms)")
            .y_desc(label)
            .draw()
            .map_err(|e| e.to_string())?;
        for (pts, color, name) in [
            (a, RGBColor(30, 90, 200), "logged"),
            (b, RGBColor(210, 40, 40), "simulated"),
        ] {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 2, color.filled())))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// One recording with the logged flight under `real/` and the simulated one under `sim/`, the
/// logged clock shifted so that both touches fall at the simulated touch on `sim_time`; the 3D
/// scene holds both mocap paths (the logged one moved onto the rebuilt approach) and the pole.
#[allow(clippy::too_many_arguments)]
pub fn write_rerun(
    sink: &RerunSink,
    id: &str,
    real: &[LogRow],
    t_real: f64,
    sim: &[LogRow],
    t_sim: f64,
    pole: ([f64; 2], f64, f64),
) -> Result<(), String> {
    let mut panels = Vec::new();
    for (label, name, _) in CHANNELS {
        panels.push(
            TimeSeriesView::new(format!("{label}: logged vs simulated"))
                .with_origin(format!("plots/{name}"))
                .into(),
        );
    }
    let blueprint = Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("Approach").with_origin("world").into(),
            Vertical::new(panels).into(),
        ])
        .with_column_shares([0.45, 0.55]),
    );
    let rec = open_stream(sink, id, id, blueprint)?;
    let err = |e: rerun::RecordingStreamError| e.to_string();
    let blue = rerun::Color::from_rgb(30, 90, 200);
    let red = rerun::Color::from_rgb(210, 40, 40);
    for (_, name, _) in CHANNELS {
        for (who, color) in [("real", blue), ("sim", red)] {
            rec.log_static(
                format!("plots/{name}/{who}"),
                &rerun::SeriesLines::new()
                    .with_names([if who == "real" { "logged" } else { "simulated" }])
                    .with_colors([color]),
            )
            .map_err(err)?;
        }
    }
    let (base, radius, height) = pole;
    rec.log_static(
        "world/pole",
        &rerun::Cylinders3D::from_lengths_and_radii([height as f32], [radius as f32])
            .with_centers([(base[0] as f32, base[1] as f32, (height / 2.0) as f32)])
            .with_colors([rerun::Color::from_rgb(150, 150, 160)])
            .with_fill_mode(rerun::FillMode::Solid),
    )
    .map_err(err)?;
    // The logged path moved so that its position at the touch is the simulated one's.
    let at = |rows: &[LogRow], t: f64| {
        rows.iter()
            .filter(|r| r.t <= t)
            .filter_map(|r| r.pose)
            .next_back()
            .map(|p| p.pos)
    };
    let shift = match (at(real, t_real), at(sim, t_sim)) {
        (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        _ => [0.0; 3],
    };
    for (who, rows, t0, color, d) in [
        ("real", real, t_real, blue, shift),
        ("sim", sim, t_sim, red, [0.0; 3]),
    ] {
        let mut path: Vec<[f32; 3]> = Vec::new();
        for r in rows
            .iter()
            .filter(|r| r.t >= t0 - 1.0 && r.t <= t0 + AFTER_S)
        {
            let t = r.t - t0 + t_sim;
            rec.set_duration_secs("sim_time", t);
            for (_, name, f) in CHANNELS {
                rec.log(format!("plots/{name}/{who}"), &rerun::Scalars::single(f(r)))
                    .map_err(err)?;
            }
            if let Some(p) = r.pose {
                let q = [
                    (p.pos[0] + d[0]) as f32,
                    (p.pos[1] + d[1]) as f32,
                    (p.pos[2] + d[2]) as f32,
                ];
                if path.last() != Some(&q) {
                    path.push(q);
                    rec.log(
                        format!("world/{who}/path"),
                        &rerun::LineStrips3D::new([path.clone()])
                            .with_radii([0.002])
                            .with_colors([color]),
                    )
                    .map_err(err)?;
                    rec.log(
                        format!("world/{who}/vehicle"),
                        &rerun::Points3D::new([q])
                            .with_radii([0.01])
                            .with_colors([color]),
                    )
                    .map_err(err)?;
                }
            }
        }
    }
    rec.set_duration_secs("sim_time", t_sim);
    rec.log(
        "events",
        &rerun::TextLog::new("touch (both flights)").with_level(rerun::TextLogLevel::WARN),
    )
    .map_err(err)?;
    crate::viz::finish_stream(&rec, sink)
}
