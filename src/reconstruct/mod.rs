//! `fcr reconstruct`: rebuild a logged crash in the simulator and compare the two crashes.
//!
//! From a flight log (real or simulated) and the time of its first touch:
//! 1. The approach: a least-squares line through the mocap positions of the last
//!    [`FIT_WINDOW_S`] before the touch (each pose stamped with its age, the vehicle's mocap
//!    latency) gives the position of the center of mass at the touch and the velocity; the
//!    heading is the mocap yaw, the altitude the fitted height.
//! 2. The pole: a vertical cylinder of the given radius, placed so that the vehicle's footprint
//!    (rotor disks or guard rings, and the central body, at the logged heading) moving along the
//!    approach first touches it exactly at the touch. Its lateral offset from the line of motion
//!    is chosen among the leading parts by the sign of the logged yaw response ([`choose_offset`]):
//!    an off-centre blow and a spinning propeller each turn the airframe one way, so the sign of
//!    the first yaw rate says which rotor met the pole. Only the sign is used, never a magnitude.
//! 3. The scenario: the vehicle starts [`LEAD_S`] before the touch on that approach, at the real
//!    speed, with the mission flying the same line at the same speed, `recovery = false` and the
//!    detector on, so the first 300 ms after the touch are physics and sensors.
//! 4. The comparison ([`compare`]): peak |a_xy| in the 100 ms after the touch, peak |gz| and
//!    |(gx, gy)| in the 50 ms after it (the blow) and in the 300 ms after it (blow and response),
//!    the times from the touch to the peaks, and the correlation of the traces over 300 ms, the
//!    simulated trace sampled at the real samples' times since the touch.

mod approach;
mod compare;
mod output;
mod placement;

pub use approach::*;
pub use compare::*;
pub use output::{write_rerun, write_svg};
pub use placement::*;

use std::path::{Path, PathBuf};

use fcr_sim::params::VehicleParams;
use serde::Serialize;

use crate::error::InputError;
use crate::flight_log::LogRow;

/// Mocap history used for the approach line (s).
pub const FIT_WINDOW_S: f64 = 0.3;
/// Flight before the touch in the rebuilt scenario (s).
pub const LEAD_S: f64 = 1.5;
/// Window of the |a_xy| peak after the touch (s).
pub const BLOW_ACCEL_S: f64 = 0.1;
/// Window of the blow's gyro peaks (s).
pub const BLOW_GYRO_S: f64 = 0.05;
/// Window of the blow and the response (s).
pub const RESPONSE_S: f64 = 0.3;
/// A yaw-rate change smaller than this in the blow window says nothing about the side (rad/s):
/// several times the gyro noise and vibration of steady flight.
pub const YAW_SIGN_MIN_RADPS: f64 = 1.0;
/// The log must reach this far past the touch (s): the response window.
pub const AFTER_TOUCH_S: f64 = RESPONSE_S;

/// What `fcr reconstruct` is asked to do.
#[derive(Debug, Clone)]
pub struct Request {
    /// The flight log.
    pub log: PathBuf,
    /// The vehicle file.
    pub vehicle: PathBuf,
    /// Time of the first touch in the log (s).
    pub impact_t: f64,
    /// Pole radius (m).
    pub radius: f64,
    /// Lateral offset of the pole from the line of motion (m, left positive); `None`: chosen.
    pub offset: Option<f64>,
    /// Output directory.
    pub out: PathBuf,
    /// Seed of the simulated flight.
    pub seed: u64,
}

/// Everything the reconstruction found and flew.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The log.
    pub log: String,
    /// The vehicle file.
    pub vehicle: String,
    /// The approach.
    pub approach: Approach,
    /// The pole: where its axis stands (m), its radius, and how it was placed.
    pub pole: PoleReport,
    /// The simulated flight's touch.
    pub simulated_touch: Option<SimTouch>,
    /// The comparison (absent when the simulated vehicle did not touch the pole).
    pub comparison: Option<Comparison>,
    /// Signs that the rebuilt crash is not the logged one (another part touched first, the
    /// airframe spun the other way): try `--offset`.
    pub warnings: Vec<String>,
}

/// The placed pole.
#[derive(Debug, Clone, Serialize)]
pub struct PoleReport {
    /// Base center (m).
    pub base_m: [f64; 2],
    /// Radius (m).
    pub radius_m: f64,
    /// The placement.
    pub placement: Placement,
    /// The part expected to touch first.
    pub part: String,
    /// How the offset was chosen.
    pub offset_from: String,
    /// The logged yaw-rate change in the blow (rad/s), whose sign chose the part.
    pub logged_yaw_change_radps: f64,
}

/// The simulated flight's first touch.
#[derive(Debug, Clone, Serialize)]
pub struct SimTouch {
    /// Time (s).
    pub t_s: f64,
    /// Speed of the center of mass (m/s).
    pub speed_mps: f64,
    /// Part.
    pub part: String,
}

/// Validate a request's numbers and read its inputs. Errors name the file or option.
pub fn read_inputs(req: &Request) -> Result<(Vec<LogRow>, crate::config::Vehicle), InputError> {
    let option = |field: &str, message: String| InputError {
        file: req.log.clone(),
        location: None,
        field: Some(field.into()),
        message,
    };
    // A pole is a pole: up to 1 m (wider, the rebuilt approach starts inside it).
    if !(req.radius.is_finite() && req.radius > 0.0 && req.radius <= 1.0) {
        return Err(option(
            "--radius",
            format!("expected a pole radius > 0 and <= 1 m, got {}", req.radius),
        ));
    }
    let vehicle = crate::config::load_vehicle(&req.vehicle)?;
    let (rows, has_pose) = crate::flight_log::read_with_pose_columns(&req.log)?;
    if let Some(w) = crate::flight_log::sparse_warning(&rows) {
        eprintln!("warning: {}: {w}", req.log.display());
    }
    if !has_pose {
        return Err(InputError {
            file: req.log.clone(),
            location: Some((1, 1)),
            field: Some("header".into()),
            message: "the log has no mocap columns (x y z qw qx qy qz vx vy vz): the approach \
                      cannot be rebuilt without the pose"
                .into(),
        });
    }
    let (t0, t1) = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (a.t, b.t),
        _ => {
            return Err(InputError::file(&req.log, "the log has no rows"));
        }
    };
    if !(req.impact_t.is_finite() && req.impact_t > t0 && req.impact_t < t1) {
        return Err(option(
            "--impact",
            format!(
                "expected a time inside the log ({t0} to {t1} s), got {}",
                req.impact_t
            ),
        ));
    }
    if req.impact_t + AFTER_TOUCH_S > t1 {
        return Err(option(
            "--impact",
            format!(
                "the log ends {:.3} s after the impact at {} s: the comparison needs {AFTER_TOUCH_S} s of it",
                t1 - req.impact_t,
                req.impact_t
            ),
        ));
    }
    Ok((rows, vehicle))
}

/// The placement for a request: the user's offset, or the one chosen from the logged yaw.
pub fn placement(
    req: &Request,
    rows: &[LogRow],
    p: &VehicleParams,
    a: &Approach,
) -> Result<(Placement, String, f64), String> {
    let heading = a.heading_deg.to_radians();
    let course = a.course_deg.to_radians();
    let yaw = yaw_change(rows, req.impact_t);
    match req.offset {
        Some(s) if !s.is_finite() => Err(format!(
            "--offset: expected a finite lateral offset of the pole (m), got {s}"
        )),
        Some(s) => placement_at(p, heading, course, req.radius, s)
            .map(|pl| (pl, "--offset".to_string(), yaw))
            .ok_or_else(|| format!("--offset: a pole at lateral offset {s} m misses the vehicle")),
        None => {
            // Friction of a rotor on a default obstacle (the scenario's pole keeps the defaults).
            let mu = (p.contact.rotor.friction * crate::config::DEFAULT_OBSTACLE_FRICTION).sqrt();
            let c = candidates(p, heading, course, req.radius, mu);
            choose_offset(&c, yaw)
                .map(|pl| {
                    let how = if yaw.abs() < YAW_SIGN_MIN_RADPS {
                        "line of motion (no yaw response to read a side from)".to_string()
                    } else {
                        format!(
                            "the part whose blow turns the airframe the logged way ({} rad/s), \
                             nearest the line of motion",
                            r3(yaw)
                        )
                    };
                    (pl, how, yaw)
                })
                .ok_or_else(|| "no placement of the pole touches the vehicle".to_string())
        }
    }
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The scenario that flies the approach into the placed pole.
pub fn scenario_text(
    req: &Request,
    a: &Approach,
    base: [f64; 2],
    vehicle_file: &str,
    detector: &str,
) -> String {
    let c = a.course_deg.to_radians();
    let u = [c.cos(), c.sin()];
    let v = a.speed_mps;
    let p = a.position_m;
    let start = [p[0] - u[0] * v * LEAD_S, p[1] - u[1] * v * LEAD_S, p[2]];
    // The goal 1 m past the far side of the pole (the mission flies on: recovery is off).
    let beyond = (base[0] - p[0]).hypot(base[1] - p[1]) + req.radius + 1.0;
    let goal = [p[0] + u[0] * beyond, p[1] + u[1] * beyond, p[2]];
    let height = (p[2] + 1.0).max(2.0);
    let f = |x: f64| format!("{:.6}", x);
    let log_name = req.log.file_name().map_or_else(
        || req.log.display().to_string(),
        |f| f.to_string_lossy().into_owned(),
    );
    format!(
        "# Rebuilt by `fcr reconstruct` from {log} (touch at t = {t} s).\n\
         # The vehicle flies the logged approach ({speed} m/s, course {course} deg, heading {heading} deg,\n\
         # {alt} m high) into a pole placed so that the first touch comes {lead} s after the start;\n\
         # recovery is off, so the first 300 ms after the touch are physics and sensors.\n\
         description = {description}\n\
         vehicle = {vehicle}\n\
         duration_s = {dur}\n\
         seed = {seed}\n\
         detector = \"{detector}\"\n\
         recovery = false\n\n\
         [start]\n\
         position_m = [{sx}, {sy}, {sz}]\n\
         yaw_deg = {heading}\n\
         velocity_mps = [{vx}, {vy}, 0.0]\n\n\
         [mission]\n\
         goal_m = [{gx}, {gy}, {gz}]\n\
         cruise_speed_mps = {v}\n\
         initial_speed_mps = {v}\n\
         max_accel_mps2 = 2.0\n\
         max_lead_m = 0.5\n\
         stop_at_goal = false\n\n\
         [[obstacles]]\n\
         type = \"pole\"\n\
         name = \"pole\"\n\
         base_m = [{bx}, {by}]\n\
         radius_m = {r}\n\
         height_m = {height}\n",
        log = log_name.replace('\n', " "),
        description = toml::Value::String(format!(
            "reconstruction of {log_name} at t = {} s",
            req.impact_t
        )),
        vehicle = toml::Value::String(vehicle_file.to_string()),
        t = req.impact_t,
        speed = f(v),
        course = f(a.course_deg),
        heading = f(a.heading_deg),
        alt = f(p[2]),
        lead = LEAD_S,
        dur = LEAD_S + 1.0,
        seed = req.seed,
        sx = f(start[0]),
        sy = f(start[1]),
        sz = f(start[2]),
        vx = f(u[0] * v),
        vy = f(u[1] * v),
        gx = f(goal[0]),
        gy = f(goal[1]),
        gz = f(goal[2]),
        v = f(v),
        bx = f(base[0]),
        by = f(base[1]),
        r = req.radius,
        height = f(height),
    )
}

/// Path of `to` relative to the directory `from_dir` (both made absolute first).
pub fn relative_path(from_dir: &Path, to: &Path) -> PathBuf {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (a, b) = (abs(from_dir), abs(to));
    let ac: Vec<_> = a.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = ac.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..ac.len() {
        out.push("..");
    }
    for c in &bc[common..] {
        out.push(c.as_os_str());
    }
    out
}

/// Why a reconstruction stopped.
#[derive(Debug)]
pub enum Failure {
    /// Bad input (exit 2).
    Input(String),
    /// The reconstruction could not be carried out or written (exit 1).
    Run(String),
}

/// Warnings where the rebuilt crash differs from the logged one in kind: another part touched
/// first, or the airframe spun the other way (`logged_yaw`, rad/s).
fn mismatches(
    t: &SimTouch,
    expected_part: &str,
    sim_rows: &[crate::flight_log::LogRow],
    logged_yaw: f64,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if t.part != expected_part {
        warnings.push(format!(
            "the rebuilt pole was first touched by {}, not by {expected_part} as placed",
            t.part
        ));
    }
    let sim_yaw = yaw_change(sim_rows, t.t_s);
    if logged_yaw.abs() >= YAW_SIGN_MIN_RADPS
        && sim_yaw.abs() >= YAW_SIGN_MIN_RADPS
        && sim_yaw.signum() != logged_yaw.signum()
    {
        warnings.push(format!(
            "the rebuilt airframe spun the other way ({} rad/s against {} rad/s logged): the pole is likely on the other side of the part; set --offset",
            r3(sim_yaw),
            r3(logged_yaw)
        ));
    }
    warnings
}

/// The files [`reconstruct`] writes into its output directory.
const OUTPUTS: [&str; 5] = [
    "flight.csv",
    "run.json",
    "compare.json",
    "compare.svg",
    "scenario.toml",
];

/// Writing an output over an input would lose the input (`--out` the log's own directory).
fn refuse_outputs_over_inputs(req: &Request) -> Result<(), Failure> {
    crate::sweep::dir::not_a_file(&req.out, "the reconstruction").map_err(Failure::Input)?;
    for name in OUTPUTS {
        let written = req.out.join(name);
        if let Some(input) = crate::files::same_file(&written, &[&req.log, &req.vehicle]) {
            return Err(Failure::Input(format!(
                "--out {}: it would write {name} over the input {}: expected another directory",
                req.out.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Rebuild the crash of `req`, fly it, and write `scenario.toml`, `run.json`, `flight.csv`,
/// `compare.json` and `compare.svg` into `req.out` (and one Rerun recording to `rerun`).
pub fn reconstruct(
    req: &Request,
    rerun: Option<&crate::viz::RerunSink>,
) -> Result<Report, Failure> {
    refuse_outputs_over_inputs(req)?;
    let (rows, vehicle) = read_inputs(req).map_err(|e| Failure::Input(e.to_string()))?;
    let p = &vehicle.params;
    let a = approach(&rows, req.impact_t, p.mocap.latency_s).map_err(|e| {
        Failure::Input(format!(
            "{}: --impact {}: {e}",
            req.log.display(),
            req.impact_t
        ))
    })?;
    if a.speed_mps < 0.05 {
        return Err(Failure::Input(format!(
            "{}: --impact {}: the vehicle was not moving before the touch ({:.3} m/s): no approach to rebuild",
            req.log.display(),
            req.impact_t,
            a.speed_mps
        )));
    }
    let (pl, how, yaw) = placement(req, &rows, p, &a).map_err(Failure::Input)?;
    let base = pole_base(&a, &pl);
    let out = &req.out;
    let wr = |e: std::io::Error, what: &Path| {
        Failure::Run(format!("cannot write {}: {e}", what.display()))
    };
    let sc = write_scenario(req, &a, base, &vehicle.detector.default)?;

    let log_path = out.join("flight.csv");
    let mut writer =
        crate::flight_log::FlightLogWriter::create(&log_path).map_err(|e| wr(e, &log_path))?;
    let mut collector = crate::flight_log::LogCollector::default();
    let outcome = crate::run(
        &sc,
        req.seed,
        &mut crate::closed_loop::Observers(vec![&mut writer, &mut collector]),
    );
    writer.finish().map_err(Failure::Run)?;
    let run_path = out.join("run.json");
    std::fs::write(
        &run_path,
        serde_json::to_string_pretty(&outcome).expect("outcome serializes") + "\n",
    )
    .map_err(|e| wr(e, &run_path))?;
    let touch = outcome.collisions.first().map(|c| SimTouch {
        t_s: c.t,
        speed_mps: c.speed,
        part: c.part.clone(),
    });
    let comparison = touch
        .as_ref()
        .map(|t| compare(&rows, req.impact_t, &collector.rows, t.t_s));
    let expected_part = pl.part.map_or("body".to_string(), |i| format!("rotor{i}"));
    let warnings = touch.as_ref().map_or_else(Vec::new, |t| {
        mismatches(t, &expected_part, &collector.rows, yaw)
    });
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let report = Report {
        log: req.log.display().to_string(),
        vehicle: req.vehicle.display().to_string(),
        approach: a,
        pole: PoleReport {
            base_m: base,
            radius_m: req.radius,
            placement: pl,
            part: expected_part,
            offset_from: how,
            logged_yaw_change_radps: yaw,
        },
        simulated_touch: touch.clone(),
        comparison,
        warnings,
    };
    let cmp_path = out.join("compare.json");
    std::fs::write(
        &cmp_path,
        serde_json::to_string_pretty(&report).expect("report serializes") + "\n",
    )
    .map_err(|e| wr(e, &cmp_path))?;
    let Some(t) = touch else {
        return Err(Failure::Run(format!(
            "the simulated vehicle never touched the rebuilt pole (see {})",
            run_path.display()
        )));
    };
    let name = req
        .log
        .file_stem()
        .map_or("log".into(), |s| s.to_string_lossy().into_owned());
    let title = format!("{name} at t = {} s: logged vs simulated", req.impact_t);
    let svg = out.join("compare.svg");
    write_svg(&svg, &title, &rows, req.impact_t, &collector.rows, t.t_s)
        .map_err(|e| Failure::Run(format!("cannot write {}: {e}", svg.display())))?;
    if let Some(sink) = rerun {
        let height = (a.position_m[2] + 1.0).max(2.0);
        write_rerun(
            sink,
            &format!("reconstruct-{name}"),
            &rows,
            req.impact_t,
            &collector.rows,
            t.t_s,
            (base, req.radius, height),
        )
        .map_err(|e| Failure::Run(format!("--rerun: {e}")))?;
    }
    Ok(report)
}

/// Write `OUT/scenario.toml`, the approach `a` into a pole at `base`, and the scenario it
/// loads as. It is checked before it is written: what it refuses came from the log (its mocap
/// before the impact) or the vehicle file, and the error names them, not a file the user never
/// wrote; nothing is written then, not the directory either.
fn write_scenario(
    req: &Request,
    a: &Approach,
    base: [f64; 2],
    detector: &str,
) -> Result<crate::Scenario, Failure> {
    let out = &req.out;
    let wr = |e: std::io::Error, what: &Path| {
        Failure::Run(format!("cannot write {}: {e}", what.display()))
    };
    let created = !out.exists();
    std::fs::create_dir_all(out).map_err(|e| wr(e, out))?;
    let vehicle_rel = relative_path(out, &req.vehicle);
    let scenario_path = out.join("scenario.toml");
    let text = scenario_text(
        req,
        a,
        base,
        &vehicle_rel.to_string_lossy().replace('\\', "/"),
        detector,
    );
    let sc = crate::config::parse_scenario(&scenario_path, &text).map_err(|e| {
        if created {
            let _ = std::fs::remove_dir(out);
        }
        if e.file != scenario_path {
            // The vehicle file's own error, at its line.
            return Failure::Input(e.to_string());
        }
        Failure::Input(format!(
            "{}: the approach before --impact {} cannot be flown with {}: the rebuilt scenario's {}{}",
            req.log.display(),
            req.impact_t,
            req.vehicle.display(),
            e.field.as_deref().map_or_else(String::new, |f| format!("`{f}`: ")),
            e.message
        ))
    })?;
    std::fs::write(&scenario_path, &text).map_err(|e| wr(e, &scenario_path))?;
    Ok(sc)
}

#[cfg(test)]
mod tests;
