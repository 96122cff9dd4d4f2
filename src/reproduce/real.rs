//! The real flights of `fcr reproduce`: through both detectors, and rebuilt by `fcr
//! reconstruct` over several seeds.

use super::{Options, load};

pub const RECONSTRUCTION_SEEDS: u64 = 5;

/// The real flights present, rebuilt by `fcr reconstruct` into `out/reconstruction/<flight>`
/// (seed 1), and flown again with seeds 2 to [`RECONSTRUCTION_SEEDS`] for the spread.
#[allow(clippy::type_complexity)]
pub(super) fn reconstructions(
    o: &Options,
) -> Result<
    Vec<(
        String,
        crate::reconstruct::Report,
        Vec<crate::reconstruct::Comparison>,
    )>,
    String,
> {
    let vehicle = load(o, "cf_pole_propeller.toml")?.vehicle.path;
    let tmp = std::env::temp_dir().join(format!("fcr-reconstruct-{}", std::process::id()));
    let mut out = Vec::new();
    for (file, t_impact, _) in crate::calibration_report::REAL_FLIGHTS {
        let log = o.logs.join(file);
        if !log.is_file() {
            continue;
        }
        let stem = file.trim_end_matches(".csv");
        eprintln!("reconstruct: {stem}");
        let mut first = None;
        let mut all = Vec::new();
        for seed in 1..=RECONSTRUCTION_SEEDS {
            let dir = if seed == 1 {
                o.out.join("reconstruction").join(stem)
            } else {
                tmp.join(format!("{stem}-{seed}"))
            };
            let req = crate::reconstruct::Request {
                log: log.clone(),
                vehicle: vehicle.clone(),
                impact_t: t_impact,
                radius: REAL_POLE_RADIUS_M,
                offset: None,
                out: dir,
                seed,
            };
            let r = match crate::reconstruct::reconstruct(&req, None) {
                Ok(r) => r,
                Err(
                    crate::reconstruct::Failure::Input(e) | crate::reconstruct::Failure::Run(e),
                ) => return Err(format!("reconstructing {file} (seed {seed}): {e}")),
            };
            if let Some(c) = &r.comparison {
                all.push(c.clone());
            }
            if seed == 1 {
                first = Some(r);
            }
        }
        if let Some(r) = first {
            out.push((stem.to_string(), r, all));
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(out)
}

/// The pole of the paper's lab (calibration notes: r ~ 0.03 m).
pub const REAL_POLE_RADIUS_M: f64 = 0.03;

/// The real flights through both detectors, with their labelled impacts.
pub(super) fn real_flights(
    o: &Options,
) -> Result<Vec<(String, String, crate::replay::ReplayReport)>, String> {
    let mut out = Vec::new();
    // The Crazyflie of the bundled scenarios.
    let vehicle = load(o, "cf_pole_headon.toml")?.vehicle;
    for (file, t_impact, _) in crate::calibration_report::REAL_FLIGHTS {
        let path = o.logs.join(file);
        if !path.is_file() {
            continue;
        }
        let rows = crate::flight_log::read(&path).map_err(|e| e.to_string())?;
        for det in fcr_controllers::detector::names() {
            if let Some(r) = crate::replay::replay(&rows, &vehicle, det, Some(&[t_impact])) {
                out.push((file.to_string(), det.to_string(), r));
            }
        }
    }
    Ok(out)
}
