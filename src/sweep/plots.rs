//! SVG plots of a sweep (plotters): survival against each varied parameter, and the detection
//! latency histogram.

use std::path::Path;

use plotters::prelude::*;

use super::output::Row;

/// Survival rate in 10 equal bins of `param`, as (bin center, rate, runs).
pub fn survival_bins(rows: &[Row], param: &str) -> Vec<(f64, f64, usize)> {
    let pts: Vec<(f64, bool)> = rows
        .iter()
        .filter_map(|r| Some((r.num(param)?, r.get("survived")?.parse::<bool>().ok()?)))
        .collect();
    if pts.is_empty() {
        return Vec::new();
    }
    let lo = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let n = 10;
    let w = ((hi - lo) / n as f64).max(1e-12);
    (0..n)
        .filter_map(|b| {
            let (a, z) = (lo + b as f64 * w, lo + (b + 1) as f64 * w);
            let inb: Vec<bool> = pts
                .iter()
                .filter(|p| p.0 >= a && (p.0 < z || (b == n - 1 && p.0 <= z)))
                .map(|p| p.1)
                .collect();
            (!inb.is_empty()).then(|| {
                (
                    a + w / 2.0,
                    inb.iter().filter(|s| **s).count() as f64 / inb.len() as f64,
                    inb.len(),
                )
            })
        })
        .collect()
}

fn file_name(param: &str) -> String {
    param
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Write `survival_<param>.svg` for each parameter and `latency.svg` into `dir`.
pub fn write_plots(dir: &Path, params: &[String], rows: &[Row]) -> Result<(), String> {
    for p in params {
        let bins = survival_bins(rows, p);
        if bins.is_empty() {
            continue;
        }
        let path = dir.join(format!("survival_{}.svg", file_name(p)));
        picture(&path, |root| {
            let (x0, x1) = (bins[0].0, bins[bins.len() - 1].0);
            let pad = ((x1 - x0) * 0.1).max(1e-6);
            let mut chart = ChartBuilder::on(root)
                .caption(format!("Survival against {p}"), ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0..1.05)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .light_line_style(TRANSPARENT)
                .x_desc(p.as_str())
                .y_desc("survival rate")
                .draw()
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(bins.iter().map(|b| (b.0, b.1)), &BLUE))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(
                    bins.iter()
                        .map(|b| Circle::new((b.0, b.1), 4, BLUE.filled())),
                )
                .map_err(|e| e.to_string())?;
            Ok(())
        })?;
    }
    let lat: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.num("latency_s"))
        .map(|s| s * 1e3)
        .collect();
    if !lat.is_empty() {
        picture(&dir.join("latency.svg"), |root| {
            let max = lat.iter().copied().fold(0.0, f64::max).max(1.0);
            let bin = (max / 30.0).max(1.0).ceil();
            let nb = (max / bin).ceil() as usize + 1;
            let mut counts = vec![0u32; nb];
            for l in &lat {
                counts[((l / bin) as usize).min(nb - 1)] += 1;
            }
            let top = *counts.iter().max().unwrap_or(&1) as f64 * 1.1;
            let mut chart = ChartBuilder::on(root)
                .caption(
                    format!("Detection latency ({} detected collisions)", lat.len()),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d(0.0..(nb as f64 * bin), 0.0..top)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .light_line_style(TRANSPARENT)
                .x_desc("latency (ms)")
                .y_desc("runs")
                .draw()
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(counts.iter().enumerate().map(|(i, &c)| {
                    Rectangle::new(
                        [(i as f64 * bin, 0.0), ((i + 1) as f64 * bin, c as f64)],
                        BLUE.mix(0.6).filled(),
                    )
                }))
                .map_err(|e| e.to_string())?;
            Ok(())
        })?;
    }
    Ok(())
}

/// Draw a 640 x 400 picture on white with `draw` and write it to `path` (see [`save`]).
fn picture(
    path: &Path,
    draw: impl FnOnce(&DrawingArea<SVGBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (640, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    save(path, &svg)
}

/// Write `svg` to `path` whole or not at all: a disk that fills up leaves no half a picture.
fn save(path: &Path, svg: &str) -> Result<(), String> {
    let tmp = path.with_extension("svg.partial");
    let written = std::fs::write(&tmp, svg).and_then(|()| std::fs::rename(&tmp, path));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write {}: {e}", path.display())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_count_survival_per_parameter_range() {
        let rows: Vec<Row> = (0..100)
            .map(|i| {
                Row::from_pairs(&[
                    ("v", format!("{}", i as f64 / 99.0)),
                    ("survived", (i < 50).to_string()),
                ])
            })
            .collect();
        let b = survival_bins(&rows, "v");
        assert_eq!(b.len(), 10);
        assert_eq!(b.iter().map(|x| x.2).sum::<usize>(), 100);
        assert_eq!((b[0].1, b[9].1), (1.0, 0.0));
    }

    #[test]
    fn a_picture_that_cannot_be_written_is_named_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        // A directory where the picture should go: the rename onto it fails.
        let path = dir.path().join("latency.svg");
        std::fs::create_dir(&path).unwrap();
        let e = save(&path, "<svg/>").err().unwrap();
        assert!(e.contains("latency.svg"), "{e}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "only the directory"
        );
        let ok = dir.path().join("ok.svg");
        save(&ok, "<svg/>").unwrap();
        assert_eq!(std::fs::read_to_string(ok).unwrap(), "<svg/>");
    }
}
