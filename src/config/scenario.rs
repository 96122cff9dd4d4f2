//! Scenario files (`scenarios/*.toml`): vehicle, start, mission, obstacles, duration, physics
//! rate, seed.

use std::path::{Path, PathBuf};

use fcr_controllers::mission::MissionSpec;
use fcr_sim::ObstacleSpec;
use fcr_sim::params::Material;
use nalgebra::Vector3;

use super::monte_carlo::{MonteCarlo, monte_carlo};
use super::obstacle::material;
use super::vehicle_file::{Vehicle, load_vehicle};

mod checks;
mod schema;
mod step;
use crate::error::InputError;
use checks::{check_above_ground, check_clearance, check_start_and_mission, named_obstacles};
use schema::{DetectorData, GROUND, MotorFailureToml, ScenarioToml, WindToml};
use step::check_run;

/// A checked `start.velocity_mps`: finite, and slower than a run may fly before it counts as
/// diverged.
fn start_velocity(
    err: &impl Fn(&str, String) -> InputError,
    v: &[f64; 3],
) -> Result<(), InputError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(err(
            &format!("start.velocity_mps[{i}]"),
            format!("expected a finite speed (m/s), got {}", v[i]),
        ));
    }
    let speed = Vector3::from(*v).norm();
    if speed >= crate::outcome::DIVERGED_SPEED {
        return Err(err(
            "start.velocity_mps",
            format!(
                "a start speed of {speed} m/s: expected below {} m/s, where a run counts as diverged",
                crate::outcome::DIVERGED_SPEED
            ),
        ));
    }
    Ok(())
}

/// A checked `[wind]`: the steady wind (m/s, world), the gusts' std (m/s) and time constant
/// (s).
fn wind(
    err: &impl Fn(&str, String) -> InputError,
    w: Option<&WindToml>,
) -> Result<(Vector3<f64>, f64, f64), InputError> {
    let (wind, gust_std, gust_tau) = w.map_or((Vector3::zeros(), 0.0, 1.0), |w| {
        (
            Vector3::from(w.velocity_mps),
            w.gust_std_mps,
            w.gust_time_constant_s,
        )
    });
    // Air faster than a run may fly before it counts as diverged is no test of a quadrotor.
    let max_air = crate::outcome::DIVERGED_SPEED;
    if !(gust_std.is_finite() && (0.0..max_air).contains(&gust_std)) {
        return Err(err(
            "wind.gust_std_mps",
            format!("expected 0 <= std < {max_air} m/s, got {gust_std}"),
        ));
    }
    if !(gust_tau.is_finite() && gust_tau > 0.0) {
        return Err(err(
            "wind.gust_time_constant_s",
            format!("expected a finite number > 0, got {gust_tau}"),
        ));
    }
    if let Some(i) = wind
        .iter()
        .position(|x| !(x.is_finite() && x.abs() < max_air))
    {
        return Err(err(
            &format!("wind.velocity_mps[{i}]"),
            format!("expected a wind speed below {max_air} m/s, got {}", wind[i]),
        ));
    }
    if wind.norm() >= max_air {
        return Err(err(
            "wind.velocity_mps",
            format!(
                "expected a wind speed below {max_air} m/s, got {:.1} m/s ({}, {}, {})",
                wind.norm(),
                wind.x,
                wind.y,
                wind.z
            ),
        ));
    }
    Ok((wind, gust_std, gust_tau))
}

/// A checked `[motor_failure]`.
fn motor_failure(
    err: &impl Fn(&str, String) -> InputError,
    f: &MotorFailureToml,
) -> Result<MotorFailure, InputError> {
    if !(1..=4).contains(&f.rotor) {
        return Err(err(
            "motor_failure.rotor",
            format!(
                "expected a rotor number 1-4 (the vehicle file's order), got {}",
                f.rotor
            ),
        ));
    }
    if !(f.at_s.is_finite() && f.at_s >= 0.0) {
        return Err(err(
            "motor_failure.at_s",
            format!("expected a finite time >= 0 (s), got {}", f.at_s),
        ));
    }
    if !(f.thrust_fraction.is_finite() && (0.0..=1.0).contains(&f.thrust_fraction)) {
        return Err(err(
            "motor_failure.thrust_fraction",
            format!("expected a number in [0, 1], got {}", f.thrust_fraction),
        ));
    }
    Ok(MotorFailure {
        rotor: (f.rotor - 1) as usize,
        at_s: f.at_s,
        thrust_fraction: f.thrust_fraction,
    })
}

/// Where and how the vehicle starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// Position of the center of mass (m, world).
    pub position: Vector3<f64>,
    /// Heading (rad).
    pub yaw: f64,
    /// Initial roll and pitch (rad): a vehicle thrown or dropped, or upside down.
    pub roll_pitch: (f64, f64),
    /// Initial velocity (m/s, world).
    pub velocity: Vector3<f64>,
}

/// A loaded and validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from.
    pub path: PathBuf,
    /// Name used in outputs (the `name` field, or the file stem).
    pub name: String,
    /// One line about the scenario.
    pub description: String,
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Default seed.
    pub seed: u64,
    /// Longest flight (s).
    pub duration_s: f64,
    /// Physics rate (Hz).
    pub physics_hz: f64,
    /// Start.
    pub start: Start,
    /// Mission.
    pub mission: MissionSpec,
    /// Hold the goal this long to count it reached (s).
    pub goal_hold_s: f64,
    /// End the run once the goal is reached and held.
    pub stop_at_goal: bool,
    /// Obstacles (without the ground).
    pub obstacles: Vec<ObstacleSpec>,
    /// The ground's material.
    pub ground: Material,
    /// Constant wind (m/s, world).
    pub wind: Vector3<f64>,
    /// Gusts: standard deviation per axis (m/s) and time constant (s) of a first-order
    /// Gauss-Markov process added to the wind.
    pub gust: (f64, f64),
    /// Collision detector: `paper`, `consistency`, or `none`.
    pub detector: String,
    /// Whether the detector runs on board on the full-rate IMU (else on the ground telemetry).
    pub detector_onboard: bool,
    /// Whether detections reach the recovery supervisor (false: the detector only watches and
    /// is scored, the mission flies on; for studies of the detector alone).
    pub recovery: bool,
    /// Whether the flight computer is told of a lost rotor (its first break, or the motor
    /// failure) as it is lost, and responds at once: an oracle in place of the fault
    /// detector's confirmation, to study the response apart from detection (the detector
    /// still runs and is scored).
    pub fault_oracle: bool,
    /// How long after the loss the oracle tells the flight computer (s; 0: at once): the
    /// response as a detector of that latency would start it.
    pub fault_oracle_delay_s: f64,
    /// The Monte Carlo sweep definition, if any.
    pub monte_carlo: Option<MonteCarlo>,
    /// A motor that fails at a given time, without any collision.
    pub motor_failure: Option<MotorFailure>,
    /// The scenario file's text (for sweeps, which vary it), shared by the scenario's copies.
    pub text: std::sync::Arc<str>,
    /// The airframe the flight stack believes in, when it differs from the simulated vehicle
    /// (a sweep varies the vehicle, not the stack's model of it); `None`: the vehicle's own.
    pub nominal_airframe: Option<fcr_controllers::config::AirframeModel>,
}

impl Scenario {
    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        1.0 / self.physics_hz
    }

    /// Number of physics steps in the longest flight.
    pub fn steps(&self) -> u64 {
        (self.duration_s * self.physics_hz).round() as u64
    }
}

/// Load and validate a scenario file and its vehicle.
pub fn load_scenario(path: &Path) -> Result<Scenario, InputError> {
    let text = super::read(path, "scenario")?;
    parse_scenario(path, &text)
}

/// Parse scenario `text` from `path` with an already loaded vehicle (sweeps vary both files).
pub fn parse_scenario_with_vehicle(
    path: &Path,
    text: &str,
    vehicle: Vehicle,
) -> Result<Scenario, InputError> {
    parse(path, text, Some(vehicle))
}

/// Coordinates and sizes beyond this many metres from the origin are refused. rapier holds
/// positions in f32, whose spacing grows with the distance from the origin: 6e-5 m at 1 km,
/// so that there a body moving slower than 3 cm/s at 1 kHz moves in whole spacings or not at
/// all, and at 8 km a hovering vehicle did not move. 1 km keeps that spacing far below the
/// millimetre-scale contact compressions and the mocap's noise.
pub const MAX_EXTENT_M: f64 = 1.0e3;

/// Parse and validate scenario TOML `text` that came from `path`.
pub fn parse_scenario(path: &Path, text: &str) -> Result<Scenario, InputError> {
    parse(path, text, None)
}

/// The error maker every check of one scenario file shares: `(field, message)` to an error at
/// the field's line.
type FieldError<'a> = dyn Fn(&str, String) -> InputError + 'a;

fn finite_pos(err: &FieldError, field: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("expected a finite number > 0, got {v}")))
    }
}

fn finite3(err: &FieldError, field: &str, v: &[f64]) -> Result<(), InputError> {
    match v.iter().position(|x| x.is_nan() || x.abs() > MAX_EXTENT_M) {
        Some(i) => Err(err(
            &format!("{field}[{i}]"),
            format!(
                "expected a finite number within ±{MAX_EXTENT_M} m, got {}",
                v[i]
            ),
        )),
        None => Ok(()),
    }
}

fn parse(path: &Path, text: &str, given_vehicle: Option<Vehicle>) -> Result<Scenario, InputError> {
    let t: ScenarioToml = super::from_toml(path, text)?;
    let err = |field: &str, msg: String| InputError::field(path, text, field, msg);
    let vehicle = scenario_vehicle(&err, path, &t, given_vehicle)?;
    check_run(&err, path, &t, &vehicle)?;
    check_start_and_mission(&err, &t)?;
    let ground = match &t.ground {
        Some(g) => material(&err, "ground", g.restitution, g.friction)?,
        None => GROUND,
    };
    let obstacles = named_obstacles(&err, &t)?;
    check_clearance(
        &err,
        &t,
        &obstacles,
        fcr_sim::vehicle::bounding_radius(&vehicle.params),
    )?;
    check_above_ground(&err, &t, &vehicle)?;
    let (mission, start_velocity) = mission_spec(&t);
    let name = t.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(|| "scenario".into(), |s| s.to_string_lossy().into_owned())
    });
    let detector = t
        .detector
        .clone()
        .unwrap_or_else(|| vehicle.detector.default.clone());
    if let Err(msg) = check_detector_for(&detector, &vehicle.detector) {
        return Err(err("detector", msg));
    }
    let monte_carlo = match &t.monte_carlo {
        None => None,
        Some(mc) => Some(monte_carlo(&err, mc, path, text, &vehicle)?),
    };
    let (wind, gust_std, gust_tau) = wind(&err, t.wind.as_ref())?;
    let motor_failure = t
        .motor_failure
        .as_ref()
        .map(|f| motor_failure(&err, f))
        .transpose()?;
    if let Some(f) = motor_failure
        && f.at_s >= t.duration_s
    {
        return Err(err(
            "motor_failure.at_s",
            format!(
                "the motor would fail at {} s, at or after the run's end (duration_s = {} s)",
                f.at_s, t.duration_s
            ),
        ));
    }
    if t.fault_oracle && !vehicle.stack.fault.is_some_and(|f| f.respond) {
        return Err(err(
            "fault_oracle",
            format!(
                "expected false: the vehicle file `{}` has no fault response to tell of a lost \
                 rotor ([controller.fault] with respond = true)",
                vehicle.path.display()
            ),
        ));
    }
    if t.fault_oracle_delay_s != 0.0 {
        let d = t.fault_oracle_delay_s;
        if !t.fault_oracle {
            return Err(err(
                "fault_oracle_delay_s",
                "expected no delay without `fault_oracle = true`: it delays the oracle's answer"
                    .into(),
            ));
        }
        if !(d.is_finite() && d > 0.0 && d < t.duration_s) {
            return Err(err(
                "fault_oracle_delay_s",
                format!(
                    "expected a delay of at least 0 s and under the run's {} s, got {d}",
                    t.duration_s
                ),
            ));
        }
    }
    Ok(Scenario {
        motor_failure,
        fault_oracle: t.fault_oracle,
        fault_oracle_delay_s: t.fault_oracle_delay_s,
        path: path.to_path_buf(),
        name,
        description: t.description,
        vehicle,
        seed: t.seed,
        duration_s: t.duration_s,
        physics_hz: t.physics_hz,
        start: Start {
            position: Vector3::from(t.start.position_m),
            yaw: t.start.yaw_deg.to_radians(),
            roll_pitch: (
                t.start.roll_deg.to_radians(),
                t.start.pitch_deg.to_radians(),
            ),
            velocity: start_velocity,
        },
        mission,
        goal_hold_s: t.mission.goal_hold_s,
        stop_at_goal: t.mission.stop_at_goal,
        obstacles,
        ground,
        wind,
        gust: (gust_std, gust_tau),
        detector,
        detector_onboard: t.detector_data == DetectorData::Onboard,
        recovery: t.recovery,
        monte_carlo,
        text: text.into(),
        nominal_airframe: None,
    })
}

/// The scenario's vehicle: `given`, or the file it names (relative to the scenario file), with
/// the scenario's `[damage]` applied.
fn scenario_vehicle(
    err: &FieldError,
    path: &Path,
    t: &ScenarioToml,
    given: Option<Vehicle>,
) -> Result<Vehicle, InputError> {
    let vehicle_path = path.parent().unwrap_or(Path::new(".")).join(&t.vehicle);
    if given.is_none() && !vehicle_path.is_file() {
        return Err(err(
            "vehicle",
            format!(
                "vehicle file `{}` {} (the path is relative to the scenario file)",
                vehicle_path.display(),
                if vehicle_path.exists() {
                    "is not a regular file"
                } else {
                    "not found"
                }
            ),
        ));
    }
    let mut vehicle = match given {
        Some(v) => v,
        None => load_vehicle(&vehicle_path)?,
    };
    if let Some(d) = &t.damage {
        d.apply(&mut vehicle.params.damage);
        if let Err(e) = vehicle.params.validate() {
            return Err(err(&e.field, e.message));
        }
    }
    Ok(vehicle)
}

/// The mission, and the velocity the vehicle starts with.
fn mission_spec(t: &ScenarioToml) -> (MissionSpec, Vector3<f64>) {
    let m = &t.mission;
    // Without a start velocity, a mission with an initial speed starts the vehicle flying its
    // first leg at that speed (at most the cruise speed), so a sweep over the cruise speed
    // meets its obstacles at that speed from a short approach.
    let first_leg = m.waypoints_m.first().copied().unwrap_or(m.goal_m);
    let leg = Vector3::from(first_leg) - Vector3::from(t.start.position_m);
    let start_velocity = match t.start.velocity_mps {
        Some(v) => Vector3::from(v),
        None => {
            leg.try_normalize(1e-9).unwrap_or_default()
                * m.initial_speed_mps.min(m.cruise_speed_mps)
        }
    };
    let mission = MissionSpec {
        start: Vector3::from(t.start.position_m),
        waypoints: m.waypoints_m.iter().map(|w| Vector3::from(*w)).collect(),
        goal: Vector3::from(m.goal_m),
        cruise_speed: m.cruise_speed_mps,
        initial_speed: m.initial_speed_mps,
        max_accel: m.max_accel_mps2,
        max_lead: m.max_lead_m,
        goal_tolerance: m.goal_tolerance_m,
        yaw: m
            .yaw_deg
            .map_or(t.start.yaw_deg.to_radians(), f64::to_radians),
    };
    (mission, start_velocity)
}

/// A scheduled motor failure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorFailure {
    /// Rotor index (0-based; the file gives 1-4).
    pub rotor: usize,
    /// When (s).
    pub at_s: f64,
    /// Fraction of its thrust the rotor delivers from then on.
    pub thrust_fraction: f64,
}

/// Override the scenario's detector (`detector`) and its data path (`data`: `telemetry` or
/// `onboard`), as `--detector` and `--detector-data` do; errors name the flag.
pub fn override_detector(
    sc: &mut Scenario,
    detector: Option<&str>,
    data: Option<&str>,
) -> Result<(), String> {
    if let Some(name) = detector {
        check_detector_for(name, &sc.vehicle.detector).map_err(|m| format!("--detector: {m}"))?;
        sc.detector = name.to_string();
    }
    match data {
        None => {}
        Some("telemetry") => sc.detector_onboard = false,
        Some("onboard") => sc.detector_onboard = true,
        Some(other) => {
            return Err(format!(
                "--detector-data: expected telemetry or onboard, got `{other}`"
            ));
        }
    }
    Ok(())
}

/// Check a detector name (`none` included) and that the vehicle's `[detector]` table has what
/// that detector is built from.
pub fn check_detector_for(
    name: &str,
    cfg: &fcr_controllers::detector::DetectorConfig,
) -> Result<(), String> {
    check_detector_name(name)?;
    fcr_controllers::detector::build(name, cfg)
        .map(|_| ())
        .map_err(|e| format!("`{name}`: {}", e.message))
}

/// Check a detector name (`none` included).
pub fn check_detector_name(name: &str) -> Result<(), String> {
    if name == "none" || fcr_controllers::detector::names().contains(&name) {
        Ok(())
    } else {
        Err(format!(
            "expected one of {}, none; got `{name}`",
            fcr_controllers::detector::names().join(", ")
        ))
    }
}
