//! `fcr reproduce`: regenerate everything under `results/` (seeded, so every number but the
//! timings comes out the same on any machine): the detection study beside the paper's figures,
//! false positives over hours of collision-free aggressive flight, Table I from a 1000-run
//! sweep beside the paper's, the Tello at the wall (Fig. 9 and 10), survival against impact
//! speed with and without recovery, the real flights through the detector, the calibration
//! report and the performance figures; and the results page with the goals.

mod damage;
pub mod envelope;
mod figures;
mod page;
mod real;
mod screenshots;
mod timing;

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::{Scenario, load_scenario, override_detector};
use crate::sweep::output::Row;
use crate::sweep::{STOP, Summary, SweepOptions, read_runs, sweep, write_reports};
pub use damage::{AT_ONCE_WINDOW_STEPS, Damage, OFF_CONFIRMING};

pub use figures::{Trace, by_speed, trace};
pub use real::{REAL_POLE_RADIUS_M, RECONSTRUCTION_SEEDS};
use real::{real_flights, reconstructions};
use screenshots::screenshots;
use timing::throughput;

/// What `fcr reproduce` does.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output directory (`results`).
    pub out: PathBuf,
    /// Directory of the bundled scenarios.
    pub scenarios: PathBuf,
    /// Directory of the real flight logs (skipped when absent).
    pub logs: PathBuf,
    /// Few runs per study: checks the pipeline, not the numbers.
    pub quick: bool,
    /// Worker threads (0: one per core).
    pub jobs: usize,
    /// README whose results block is replaced (none: leave it).
    pub readme: Option<PathBuf>,
}

/// One sweep of the reproduction.
pub struct Study {
    /// Its summary.
    pub summary: Summary,
    /// Its rows, sorted by index.
    pub rows: Vec<Row>,
    /// Wall time (s).
    pub seconds: f64,
    /// Runs flown.
    pub runs: usize,
}

impl Study {
    /// Minutes flown.
    pub fn minutes(&self) -> f64 {
        self.sum("flight_time_s") / 60.0
    }

    /// Sum of a numeric column.
    pub fn sum(&self, col: &str) -> f64 {
        self.rows
            .iter()
            .filter_map(|r| r.get(col)?.parse::<f64>().ok())
            .sum()
    }
}

fn load(o: &Options, file: &str) -> Result<Scenario, String> {
    // What `check_inputs` loads before anything flies: a study's scenario must be on its list.
    if !SCENARIOS.contains(&file) {
        return Err(format!(
            "{file}: not among the scenarios checked before the studies fly (reproduce's SCENARIOS)"
        ));
    }
    load_scenario(&o.scenarios.join(file)).map_err(|e| e.to_string())
}

/// Sweep `file` with the detector overrides into `out/dir` (fresh), `quick_runs` runs in quick
/// mode, else the scenario's own count.
fn study(
    o: &Options,
    file: &str,
    dir: &str,
    detector: Option<&str>,
    data: Option<&str>,
    quick_runs: u64,
) -> Result<Study, String> {
    let mut sc = load(o, file)?;
    override_detector(&mut sc, detector, data)?;
    run_study(o, sc, file, dir, quick_runs)
}

/// The bundled Crazyflie pole sweep (recovery on, consistency detector on board) with its
/// vehicle file edited by `edit`.
fn pole_sweep_with_vehicle(
    o: &Options,
    dir: &str,
    edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
) -> Result<Study, String> {
    study_with_vehicle(
        o,
        "sweep_cf_pole.toml",
        dir,
        (Some("consistency"), Some("onboard")),
        40,
        edit,
    )
}

/// Sweep `file` (with the detector overrides) with its vehicle file edited by `edit`.
fn study_with_vehicle(
    o: &Options,
    file: &str,
    dir: &str,
    (detector, data): (Option<&str>, Option<&str>),
    quick_runs: u64,
    edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
) -> Result<Study, String> {
    let mut sc = load(o, file)?;
    override_detector(&mut sc, detector, data)?;
    let mut t: toml::Table = toml::from_str(&sc.vehicle.text).map_err(|e| e.to_string())?;
    edit(&mut t)?;
    let text = toml::to_string(&t).map_err(|e| e.to_string())?;
    let damage = sc.vehicle.params.damage;
    sc.vehicle = crate::config::parse_vehicle(&sc.vehicle.path, text).map_err(|e| e.to_string())?;
    // The scenario's own `[damage]` stays.
    sc.vehicle.params.damage = damage;
    run_study(o, sc, file, dir, quick_runs)
}

/// The pole sweep with a yaw authority row in the attitude schedule: the paper's proposal to
/// ignore yaw during the initial recovery.
fn yaw_authority_study(o: &Options, dir: &str, authority: [f64; 3]) -> Result<Study, String> {
    pole_sweep_with_vehicle(o, dir, |t| {
        let sched = t
            .get_mut("controller")
            .and_then(|c| c.get_mut("attitude_schedule"))
            .and_then(|s| s.as_table_mut())
            .ok_or("the Crazyflie vehicle file has no [controller.attitude_schedule]")?;
        sched.insert(
            "yaw_authority".into(),
            toml::Value::Array(authority.iter().map(|&v| toml::Value::Float(v)).collect()),
        );
        Ok(())
    })
}

/// The pole sweep with the crash model of the previous release: no blade strike (a struck
/// propeller keeps `[prop_strike]`'s fraction of its thrust) and the rotor plane 8 mm above
/// the center of mass. Shows how the crash model moved the survival figures.
fn previous_crash_model_study(o: &Options, dir: &str) -> Result<Study, String> {
    pole_sweep_with_vehicle(o, dir, |t| {
        let rotors = t
            .get_mut("rotors")
            .and_then(|r| r.as_table_mut())
            .ok_or("the Crazyflie vehicle file has no [rotors]")?;
        rotors.insert("prop_inertia_kgm2".into(), toml::Value::Float(0.0));
        if let Some(toml::Value::Array(hubs)) = rotors.get_mut("positions_m") {
            for h in hubs.iter_mut() {
                if let toml::Value::Array(xyz) = h
                    && xyz.len() == 3
                {
                    xyz[2] = toml::Value::Float(PREVIOUS_ROTOR_HEIGHT_M);
                }
            }
        }
        Ok(())
    })
}

/// Height of the rotor plane above the center of mass in the previous crash model (m).
pub const PREVIOUS_ROTOR_HEIGHT_M: f64 = 0.008;

/// The envelope studies of [`ENVELOPE`], and a plot per vehicle.
fn envelope_studies(o: &Options) -> Result<Vec<(String, String, String, Study)>, String> {
    let mut envelope = Vec::new();
    for (vehicle, obstacle, file, data) in ENVELOPE {
        let dir = format!(
            "envelope/{}_{obstacle}{}",
            vehicle.to_lowercase(),
            data.map_or(String::new(), |d| format!("_{d}"))
        );
        let st = study(o, file, &dir, None, data, 40)?;
        envelope.push((
            vehicle.to_string(),
            obstacle.to_string(),
            data.unwrap_or("default").to_string(),
            st,
        ));
    }
    for vehicle in ["Crazyflie", "Tello"] {
        let series: Vec<(String, Vec<envelope::Bin>)> = envelope
            .iter()
            .filter(|e| e.0 == vehicle && e.2 != "telemetry")
            .map(|e| (e.1.clone(), envelope::bins(&e.3.rows).0))
            .collect();
        let refs: Vec<(&str, &[envelope::Bin])> = series
            .iter()
            .map(|(o, b)| (o.as_str(), b.as_slice()))
            .collect();
        envelope::plot(
            &o.out
                .join(format!("envelope_{}.svg", vehicle.to_lowercase())),
            vehicle,
            &refs,
        )?;
    }
    Ok(envelope)
}

/// The envelope studies: (vehicle, obstacle, scenario, detector data path; `None`: the
/// scenario's). Recovery on, the vehicle's default detector.
pub const ENVELOPE: [(&str, &str, &str, Option<&str>); 5] = [
    (
        "Crazyflie",
        "pole",
        "envelope_cf_pole.toml",
        Some("onboard"),
    ),
    (
        "Crazyflie",
        "pole",
        "envelope_cf_pole.toml",
        Some("telemetry"),
    ),
    (
        "Crazyflie",
        "wall",
        "envelope_cf_wall.toml",
        Some("onboard"),
    ),
    ("Tello", "pole", "envelope_tello_pole.toml", None),
    ("Tello", "wall", "envelope_tello_wall.toml", None),
];

/// Seeds each real crash is rebuilt with (the crash is chaotic: the spread is reported).
fn run_study(
    o: &Options,
    sc: Scenario,
    file: &str,
    dir: &str,
    quick_runs: u64,
) -> Result<Study, String> {
    let out = o.out.join(dir);
    if out.exists() {
        std::fs::remove_dir_all(&out)
            .map_err(|e| format!("cannot clear {}: {e}", out.display()))?;
    }
    let runs = if o.quick {
        quick_runs
    } else {
        sc.monte_carlo.as_ref().map_or(1, |m| m.runs)
    };
    eprintln!("{dir}: {runs} runs of {file}");
    let t0 = Instant::now();
    let done = sweep(
        &sc,
        &SweepOptions {
            runs: Some(runs),
            jobs: o.jobs,
            out: out.clone(),
            resume: false,
            shard: (1, 1),
            rerun: None,
        },
    )?
    .runs;
    let seconds = t0.elapsed().as_secs_f64();
    if STOP.load(std::sync::atomic::Ordering::Relaxed) || (done as u64) < runs {
        return Err(format!(
            "interrupted during {dir} ({done} of {runs} runs); the finished runs are in {}",
            out.display()
        ));
    }
    // Rows sorted by index (a sweep writes them as they finish), so that the committed files
    // and every sum over them are the same from one regeneration to the next.
    let csv = out.join("runs.csv");
    let (names, mut rows) = read_runs(&csv)?;
    rows.sort_by_key(|r| r.get("index").and_then(|i| i.parse::<u64>().ok()));
    let text = std::fs::read_to_string(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    let header = text.lines().next().unwrap_or_default();
    let mut sorted = String::with_capacity(text.len());
    for line in std::iter::once(header).chain(rows.iter().map(|r| r.line())) {
        sorted.push_str(line);
        sorted.push('\n');
    }
    write(&csv, &sorted)?;
    let summary = write_reports(&out, &names, &rows)?;
    Ok(Study {
        summary,
        rows,
        seconds,
        runs: runs as usize,
    })
}

/// The detector configurations of the studies, every registered detector on both data paths:
/// (directory, label, detector, data path).
pub fn configs() -> Vec<(String, String, &'static str, &'static str)> {
    let paths = [
        ("100hz", "100 Hz telemetry", "telemetry"),
        ("1khz", "1 kHz on board", "onboard"),
    ];
    fcr_controllers::detector::names()
        .into_iter()
        .flat_map(|d| {
            paths.iter().map(move |(dir, label, data)| {
                (format!("{d}_{dir}"), format!("{d}, {label}"), d, *data)
            })
        })
        .collect()
}

/// The yaw authority at the schedule's tilt breakpoints (10°, 30°, 60°) for the study of the
/// paper's proposal.
pub const YAW_AUTHORITY: [f64; 3] = [1.0, 0.3, 0.0];

/// Everything the results page reports.
pub struct Results {
    /// Detection studies, per configuration.
    pub detection: Vec<Study>,
    /// False-positive studies, per configuration.
    pub false_positives: Vec<Study>,
    /// The 1000-run sweep with recovery (Table I, survival against speed).
    pub recovery: Study,
    /// The same sweep without recovery.
    pub none: Study,
    /// The same sweep with the yaw authority of [`YAW_AUTHORITY`] in the attitude schedule.
    pub yaw: Study,
    /// The same sweep (recovery on) with the previous crash model.
    pub previous: Study,
    /// The envelope studies: (vehicle, obstacle, detector data path, study).
    pub envelope: Vec<(String, String, String, Study)>,
    /// Broken propellers: the Crazyflie's pole envelope with damage on, and motor failures in
    /// hover.
    pub damage: Damage,
    /// The real crashes present, rebuilt: (flight, report of seed 1, comparisons of seeds
    /// 1 to [`RECONSTRUCTION_SEEDS`]).
    pub reconstruction: Vec<(
        String,
        crate::reconstruct::Report,
        Vec<crate::reconstruct::Comparison>,
    )>,
    /// Tello flights at the wall: (scenario name, scenario, seed-1 outcome, trace, goal
    /// reached over seeds 1-5).
    pub tello: Vec<(String, Scenario, crate::Outcome, Trace, usize)>,
    /// Real flights: (file, detector, report).
    pub real: Vec<(String, String, crate::replay::ReplayReport)>,
    /// Performance.
    pub bench: crate::bench::BenchReport,
    /// Sweep throughput: (runs, jobs, seconds, world-steps) with one job and with all, then
    /// (runs in all, workers, seconds, world-steps) of independent one-job sweeps side by side
    /// (the machine's ceiling).
    pub throughput: Vec<(usize, usize, f64, u64)>,
    /// What became of the viewer screenshots.
    pub screenshots: Vec<String>,
    /// Whether this was a quick run.
    pub quick: bool,
    /// The varied parameters of the swept scenario files, by file name: the page describes
    /// the studies from them.
    pub vary: Vec<(String, Vec<(String, crate::config::Dist)>)>,
}

impl Results {
    /// The detection and false-positive studies of the configuration in directory `dir` of
    /// [`configs`].
    pub fn config(&self, dir: &str) -> (&Study, &Study) {
        let i = configs()
            .iter()
            .position(|c| c.0 == dir)
            .expect("a configuration of configs()");
        (&self.detection[i], &self.false_positives[i])
    }
}

/// Every bundled scenario the studies fly ([`load`] refuses any other).
const SCENARIOS: [&str; 15] = [
    "study_detection.toml",
    "study_false_positives.toml",
    "sweep_cf_pole.toml",
    "cf_pole_headon.toml",
    "cf_pole_propeller.toml",
    "cf_motor_failure.toml",
    "envelope_cf_pole.toml",
    "envelope_cf_pole_damage.toml",
    "envelope_cf_wall.toml",
    "envelope_cf_wall_damage.toml",
    "envelope_tello_pole.toml",
    "envelope_tello_wall.toml",
    "tello_wall_0.toml",
    "tello_wall_30.toml",
    "tello_wall_m30.toml",
];

/// What [`reproduce`] reads before it flies anything: every scenario it flies loads, and the
/// README whose results block it rewrites is there. An error here is the input's.
pub fn check_inputs(o: &Options) -> Result<(), String> {
    for file in SCENARIOS {
        load(o, file).map_err(|e| format!("--scenarios {}: {e}", o.scenarios.display()))?;
    }
    if let Some(readme) = &o.readme {
        std::fs::metadata(readme)
            .ok()
            .filter(std::fs::Metadata::is_file)
            .ok_or_else(|| {
                format!(
                    "--readme {}: no such file (the README whose results block is rewritten; --no-readme to leave it)",
                    readme.display()
                )
            })?;
    }
    Ok(())
}

/// Regenerate the results; returns the path of the results page.
pub fn reproduce(o: &Options) -> Result<PathBuf, String> {
    std::fs::create_dir_all(&o.out)
        .map_err(|e| format!("cannot create {}: {e}", o.out.display()))?;
    let mut detection = Vec::new();
    let mut false_positives = Vec::new();
    for (dir, _, det, data) in configs() {
        detection.push(study(
            o,
            "study_detection.toml",
            &format!("detection/{dir}"),
            Some(det),
            Some(data),
            24,
        )?);
        false_positives.push(study(
            o,
            "study_false_positives.toml",
            &format!("false_positives/{dir}"),
            Some(det),
            Some(data),
            6,
        )?);
    }
    let recovery = study(
        o,
        "sweep_cf_pole.toml",
        "pole_recovery",
        Some("consistency"),
        Some("onboard"),
        40,
    )?;
    let none = study(o, "sweep_cf_pole.toml", "pole_none", Some("none"), None, 40)?;
    let yaw = yaw_authority_study(o, "pole_yaw_authority", YAW_AUTHORITY)?;
    let previous = previous_crash_model_study(o, "pole_recovery_previous_crash_model")?;
    let envelope = envelope_studies(o)?;
    eprintln!("broken propellers");
    let damage = damage::studies(o)?;

    let tello = tello_flights(o)?;
    figures::speed_plot(
        &o.out.join("survival_vs_impact_speed.svg"),
        &by_speed(&recovery.rows, page::SPEED_BIN_MPS),
        &by_speed(&none.rows, page::SPEED_BIN_MPS),
    )?;

    let real = real_flights(o)?;
    let reconstruction = reconstructions(o)?;

    eprintln!("calibration");
    let sim = crate::calibration_report::simulate(&o.scenarios).map_err(|e| e.to_string())?;
    let real_facts = crate::calibration_report::real(&o.logs).map_err(|e| e.to_string())?;
    let cal = crate::calibration_report::markdown(&sim, &real_facts, &o.logs);
    write(&o.out.join("calibration.md"), &cal)?;

    let screenshots = if o.quick {
        vec!["skipped in a quick run".to_string()]
    } else {
        screenshots(o)
    };

    eprintln!("performance");
    let bench_sc = load(o, "cf_pole_headon.toml")?;
    let bench = crate::bench::bench(&bench_sc, if o.quick { 5_000 } else { 200_000 });
    let throughput = throughput(o)?;
    let vary = [
        "study_detection.toml",
        "study_false_positives.toml",
        "sweep_cf_pole.toml",
        "envelope_cf_pole.toml",
        "envelope_cf_wall.toml",
        "envelope_tello_wall.toml",
    ]
    .iter()
    .map(|f| {
        let sc = load(o, f)?;
        Ok((
            f.to_string(),
            sc.monte_carlo.map(|m| m.vary).unwrap_or_default(),
        ))
    })
    .collect::<Result<Vec<_>, String>>()?;

    let results = Results {
        damage,
        vary,
        detection,
        false_positives,
        recovery,
        none,
        yaw,
        previous,
        envelope,
        reconstruction,
        tello,
        real,
        bench,
        throughput,
        screenshots,
        quick: o.quick,
    };
    if STOP.load(std::sync::atomic::Ordering::Relaxed) {
        return Err("interrupted: the results page and the README were left as they were".into());
    }
    let text = page::page(&results);
    let path = o.out.join("README.md");
    write(&path, &text)?;
    if let Some(readme) = &o.readme {
        page::update_readme(readme, &page::readme_block(&results))?;
    }
    Ok(path)
}

/// The Tello at the wall in its three orientations: seed 1 of each flown and traced for the
/// paper's Fig. 9 and 10 (written), and the goal reached over seeds 1-5.
#[allow(clippy::type_complexity)]
fn tello_flights(
    o: &Options,
) -> Result<Vec<(String, Scenario, crate::Outcome, Trace, usize)>, String> {
    eprintln!("tello: the three wall orientations");
    let mut tello = Vec::new();
    for name in ["tello_wall_0", "tello_wall_30", "tello_wall_m30"] {
        let sc = load(o, &format!("{name}.toml"))?;
        let (out, tr) = trace(&sc, 1);
        let reached = (1..=5)
            .filter(|&s| crate::run(&sc, s, &mut crate::NoObserver).reached_goal)
            .count();
        tello.push((name.to_string(), sc, out, tr, reached));
    }
    let flights: Vec<_> = tello
        .iter()
        .map(|(n, sc, out, tr, _)| {
            let title = format!("{} (wall yaw {})", n, wall_yaw_label(n));
            (title, sc.clone(), out.clone(), tr.clone())
        })
        .collect();
    figures::fig9(&o.out.join("tello_fig9.svg"), &flights)?;
    figures::fig10(
        &o.out.join("tello_fig10.svg"),
        "tello_wall_0",
        &tello[0].2,
        &tello[0].3,
    )?;
    Ok(tello)
}

fn wall_yaw_label(name: &str) -> &'static str {
    match name {
        "tello_wall_30" => "30°",
        "tello_wall_m30" => "-30°",
        _ => "0°",
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
