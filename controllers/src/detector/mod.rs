//! Collision detectors on IMU data, and the commanded-thrust history they compare against.
//!
//! - [`PaperDetector`]: the paper's tests exactly. Eq. (2): `|a_xy| > Δ` on the body-frame
//!   horizontal specific force. Eq. (3): `|T_s - a_z| > Δz` with `T_s = T_c(t - t_σ)`, the
//!   commanded collective thrust per unit mass `t_σ` earlier (the paper prints `<`, the
//!   no-collision condition; a collision is flagged when the residual exceeds Δz).
//! - [`ConsistencyDetector`]: a horizontal spike counts as an impact only when the body also
//!   starts to rotate (a contact away from the center of mass exerts a torque; airframe
//!   vibration, which on real Crazyflies reaches 15-22 m/s² in normal flight, does not), or when
//!   the bias-tracked z residual of eq. (3) jumps, or when the spike is beyond the reach of
//!   vibration altogether.
//!
//! Both group detections closer than the refractory period into one event.
//!
//! A detector is one file of this module and one line of [`REGISTRY`]: its name, and how it is
//! built from its own table of the vehicle file, `[detector.NAME]` (parsed and checked there,
//! so a bad value names its field).

use std::collections::{BTreeMap, VecDeque};

use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::messages::ImuSample;

mod consistency;
mod paper;

pub use consistency::{ConsistencyDetector, ConsistencyParams};
pub use paper::{PaperDetector, PaperParams};

/// Which test fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Test {
    /// Eq. (2): horizontal specific force above Δ.
    Xy,
    /// Eq. (3): z residual against the delayed thrust command above Δz.
    Z,
    /// Horizontal spike together with a jump in angular rate.
    XyRotation,
    /// Horizontal spike beyond any vibration.
    XyHard,
    /// A yaw acceleration the rotors cannot make, taking the yaw rate from what steady flight
    /// has to what it never has.
    YawTorque,
    /// A detector from outside this crate, by its own name.
    Named(&'static str),
}

impl Test {
    /// The built-in tests' names ([`Test::name`] of every test but [`Test::Named`]): a
    /// detector from outside must not pass for one of them.
    pub const BUILT_IN_NAMES: [&'static str; 5] =
        ["xy", "z", "xy+rotation", "xy-hard", "yaw-torque"];

    /// Short name used in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Test::Xy => "xy",
            Test::Z => "z",
            Test::XyRotation => "xy+rotation",
            Test::XyHard => "xy-hard",
            Test::YawTorque => "yaw-torque",
            Test::Named(n) => n,
        }
    }
}

/// A detected collision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Time of the sample that fired (s).
    pub t: f64,
    /// The test that fired.
    pub test: Test,
    /// The statistic of that test (m/s² for the acceleration tests).
    pub residual: f64,
    /// The threshold it exceeded.
    pub threshold: f64,
    /// The sample's body specific force (m/s²), for the point-of-collision estimate.
    pub accel_body: [f64; 3],
}

impl Detection {
    /// A detection by `test` on the sample `s`.
    pub fn of(s: &ImuSample, test: Test, residual: f64, threshold: f64) -> Self {
        Self {
            t: s.t,
            test,
            residual,
            threshold,
            accel_body: s.accel_body.into(),
        }
    }
}

/// The statistics of the last sample, for plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residuals {
    /// |a_xy| (m/s²).
    pub xy: f64,
    /// z residual `a_z - T_s` (minus the tracked bias, for the consistency detector) (m/s²).
    pub z: f64,
    /// Angular acceleration magnitude from successive gyro samples (rad/s²).
    pub angular_accel: f64,
}

/// The commanded collective thrust per unit mass over time, to look up `T_c(t - t_σ)`.
#[derive(Debug, Clone, Default)]
pub struct ThrustHistory {
    cmds: VecDeque<(f64, f64)>,
}

impl ThrustHistory {
    /// Record the command `thrust_acc` (m/s²) sent at time `t`.
    pub fn push(&mut self, t: f64, thrust_acc: f64) {
        if thrust_acc.is_finite() {
            self.cmds.push_back((t, thrust_acc));
            // Keep a few seconds: enough for any delay.
            while self.cmds.front().is_some_and(|(t0, _)| t - t0 > 5.0) {
                self.cmds.pop_front();
            }
        }
    }

    /// The command in force at time `t` (the latest sent at or before `t`).
    pub fn at(&self, t: f64) -> Option<f64> {
        self.cmds
            .iter()
            .rev()
            .find(|(tc, _)| *tc <= t + 1e-9)
            .map(|(_, v)| *v)
    }
}
/// The `[detector]` table of a vehicle file: the default, the refractory period, and each
/// detector's own table by name (`[detector.paper]`, ...), read by that detector.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DetectorConfig {
    /// Detector used when the scenario names none (a name of [`REGISTRY`]).
    pub default: String,
    /// Detections closer than this form one event (s).
    pub refractory_s: f64,
    /// The detectors' tables, by name.
    #[serde(flatten)]
    pub tables: BTreeMap<String, toml::Value>,
}

/// A bad parameter of a detector's table: the field (in the table; none for the table as a
/// whole) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// The field in `[detector.NAME]`, when one is at fault.
    pub field: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl ParamError {
    /// An error about `field`.
    pub fn field(field: &str, message: impl Into<String>) -> Self {
        Self {
            field: Some(field.to_string()),
            message: message.into(),
        }
    }
}

/// A detector built from its table, or what is wrong with the table.
pub type Built = Result<Box<dyn Detector + Send + Sync>, ParamError>;

/// A detector the testbed knows by name.
pub struct Registration {
    /// Its name in scenario and vehicle files and on the command line.
    pub name: &'static str,
    /// Build it from its table of the vehicle file, with the refractory period (s).
    pub build: fn(&toml::Value, f64) -> Built,
}

/// The built-in detectors. A new detector: a file in this module and a line here.
pub const REGISTRY: &[Registration] = &[paper::REGISTRATION, consistency::REGISTRATION];

/// The names of [`REGISTRY`].
pub fn names() -> Vec<&'static str> {
    REGISTRY.iter().map(|r| r.name).collect()
}

/// A detector's parameters from its table (unknown and missing fields are errors).
pub fn params<T: DeserializeOwned>(table: &toml::Value) -> Result<T, ParamError> {
    table
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| ParamError {
            field: None,
            message: e.message().to_string(),
        })
}

/// A finite value > 0, or the error about `field`.
pub fn positive(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::field(
            field,
            format!("expected a finite number > 0, got {v}"),
        ))
    }
}

/// A finite value >= 0, or the error about `field`.
pub fn non_negative(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::field(
            field,
            format!("expected a finite number >= 0, got {v}"),
        ))
    }
}

/// A collision detector. Only [`Detector::on_imu`] is required: a detector that does not use
/// the thrust commands, or has no statistics to plot, leaves the others as they are.
pub trait Detector {
    /// Its name in outcomes (`detector`); the built-in ones go by their `fcr` names.
    fn name(&self) -> &str {
        "outside"
    }
    /// The ground computer sent a thrust command (collective thrust per unit mass, m/s²).
    fn on_thrust_command(&mut self, _t: f64, _thrust_acc: f64) {}
    /// An IMU sample arrives; returns a detection when one fires.
    fn on_imu(&mut self, s: &ImuSample) -> Option<Detection>;
    /// The statistics of the last sample, for plots.
    fn residuals(&self) -> Residuals {
        Residuals::default()
    }
    /// Thresholds, for plots: (xy, z); not a number where there is none.
    fn thresholds(&self) -> (f64, f64) {
        (f64::NAN, f64::NAN)
    }
}
/// Build the detector `name` from a vehicle's configuration: `Ok(None)` for a name no detector
/// has (`none`), an error when its table is absent or bad.
pub fn build(
    name: &str,
    cfg: &DetectorConfig,
) -> Result<Option<Box<dyn Detector + Send + Sync>>, ParamError> {
    let Some(r) = REGISTRY.iter().find(|r| r.name == name) else {
        return Ok(None);
    };
    let table = cfg.tables.get(name).ok_or_else(|| ParamError {
        field: None,
        message: format!("the vehicle file has no [detector.{name}] table"),
    })?;
    (r.build)(table, cfg.refractory_s).map(Some)
}

/// Check a vehicle's `[detector]` table: every detector table names a registered detector and
/// builds, and the default is one of them. The error's field is the dotted path.
pub fn validate(cfg: &DetectorConfig) -> Result<(), (String, String)> {
    for (name, table) in &cfg.tables {
        if !table.is_table() || !REGISTRY.iter().any(|r| r.name == name) {
            return Err((
                format!("detector.{name}"),
                format!("expected a detector's table, one of {}", names().join(", ")),
            ));
        }
        build(name, cfg).map_err(|e| {
            let field = e.field.map_or(format!("detector.{name}"), |f| {
                format!("detector.{name}.{f}")
            });
            (field, e.message)
        })?;
    }
    if !cfg.tables.contains_key(&cfg.default) {
        return Err((
            "detector.default".into(),
            format!(
                "expected one of the detectors with a table here ({}), got `{}`",
                cfg.tables.keys().cloned().collect::<Vec<_>>().join(", "),
                cfg.default
            ),
        ));
    }
    Ok(())
}

/// Suppression of repeated detections within the refractory period.
#[derive(Debug, Clone)]
pub(crate) struct Refractory {
    pub(crate) period: f64,
    pub(crate) last: Option<f64>,
}

impl Refractory {
    pub(crate) fn admit(&mut self, d: Option<Detection>) -> Option<Detection> {
        let d = d?;
        if self.last.is_some_and(|t| d.t - t < self.period) {
            self.last = Some(d.t);
            return None;
        }
        self.last = Some(d.t);
        Some(d)
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn the_built_in_test_names_are_the_tests_names() {
        let all = [
            Test::Xy,
            Test::Z,
            Test::XyRotation,
            Test::XyHard,
            Test::YawTorque,
        ];
        assert_eq!(all.map(Test::name), Test::BUILT_IN_NAMES);
    }

    fn paper() -> PaperDetector {
        PaperDetector::new(
            PaperParams {
                delta_xy_mps2: 20.0,
                delta_z_mps2: 5.0,
                t_sigma_s: 0.08,
            },
            0.2,
        )
    }

    fn consistency() -> ConsistencyDetector {
        ConsistencyDetector::new(
            ConsistencyParams {
                t_sigma_s: 0.08,
                xy_with_rotation_mps2: 12.0,
                angular_accel_radps2: 150.0,
                z_residual_mps2: 5.0,
                xy_alone_mps2: 45.0,
                bias_time_constant_s: 1.0,
                persistence_s: 0.003,
                yaw_accel_radps2: None,
                yaw_rate_radps: None,
            },
            0.2,
        )
    }

    fn sample(t: f64, a: [f64; 3], g: [f64; 3]) -> ImuSample {
        ImuSample {
            t,
            accel_body: Vector3::from(a),
            gyro_body: Vector3::from(g),
        }
    }

    /// Feed `n` samples at 100 Hz with the thrust command equal to the hover value.
    fn feed(
        d: &mut dyn Detector,
        n: usize,
        f: impl Fn(usize) -> ([f64; 3], [f64; 3]),
    ) -> Vec<Detection> {
        let mut out = Vec::new();
        for i in 0..n {
            let t = i as f64 * 0.01;
            d.on_thrust_command(t, 9.81);
            let (a, g) = f(i);
            out.extend(d.on_imu(&sample(t, a, g)));
        }
        out
    }

    #[test]
    fn quiet_flight_gives_no_detection() {
        let quiet = |i: usize| {
            let w = (i as f64 * 0.37).sin();
            ([3.0 * w, -2.0 * w, 9.81 + 0.4 * w], [0.1 * w, 0.05, 0.0])
        };
        assert!(feed(&mut paper(), 1000, quiet).is_empty());
        assert!(feed(&mut consistency(), 1000, quiet).is_empty());
    }

    #[test]
    fn paper_eq2_fires_on_a_horizontal_spike_once_per_event() {
        let spike = |i: usize| {
            if (500..503).contains(&i) {
                ([25.0, 5.0, 9.81], [0.0; 3])
            } else {
                ([0.0, 0.0, 9.81], [0.0; 3])
            }
        };
        let d = feed(&mut paper(), 1000, spike);
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].test, d[0].t), (Test::Xy, 5.0));
    }

    #[test]
    fn paper_eq3_compares_with_the_delayed_command() {
        // The command steps up at 5 s; a_z follows 80 ms later: no detection.
        let mut det = paper();
        let mut fired = Vec::new();
        for i in 0..1000 {
            let t = i as f64 * 0.01;
            det.on_thrust_command(t, if t >= 5.0 { 17.0 } else { 9.81 });
            let az = if t >= 5.08 - 1e-9 { 17.0 } else { 9.81 };
            fired.extend(det.on_imu(&sample(t, [0.0, 0.0, az], [0.0; 3])));
        }
        assert!(fired.is_empty(), "{fired:?}");
        // A drop of a_z with no command change fires the z test.
        let drop = |i: usize| ([0.0, 0.0, if i == 600 { 3.0 } else { 9.81 }], [0.0; 3]);
        let d = feed(&mut paper(), 1000, drop);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].test, Test::Z);
        assert!((d[0].residual - 6.81).abs() < 1e-9);
    }

    #[test]
    fn consistency_ignores_vibration_bursts_but_not_impacts() {
        // A burst of 22 m/s² for 40 ms with a steady gyro: vibration.
        let burst = |i: usize| {
            if (300..304).contains(&i) {
                ([20.0, 9.0, 9.81], [0.9, 0.3, 0.0])
            } else {
                ([0.5, 0.0, 9.81], [0.9, 0.3, 0.0])
            }
        };
        assert!(feed(&mut consistency(), 1000, burst).is_empty());
        assert_eq!(
            feed(&mut paper(), 1000, burst).len(),
            1,
            "the paper's eq. (2) fires on it"
        );
        // The same spike with the yaw rate jumping by 2.4 rad/s in 10 ms: an impact.
        let impact = |i: usize| {
            let g = if i >= 300 { [0.0, 0.0, 2.4] } else { [0.0; 3] };
            if (300..304).contains(&i) {
                ([17.0, 4.0, 9.81], g)
            } else {
                ([0.5, 0.0, 9.81], g)
            }
        };
        let d = feed(&mut consistency(), 1000, impact);
        assert_eq!(d.len(), 1);
        assert_eq!((d[0].test, d[0].t), (Test::XyRotation, 3.0));
    }

    #[test]
    fn consistency_tracks_a_biased_thrust_map() {
        // a_z sits 2 m/s² above the command (a biased map), then drops by 6 m/s² at 5 s.
        let biased = |i: usize| {
            (
                [0.0, 0.0, if i == 500 { 11.81 - 6.0 } else { 11.81 }],
                [0.0; 3],
            )
        };
        let d = feed(&mut consistency(), 1000, biased);
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].test, Test::Z);
        assert!((d[0].residual - 6.0).abs() < 0.1);
    }
}

#[cfg(test)]
mod yaw_torque_tests_support {
    pub use super::*;
    use nalgebra::Vector3;

    /// Feed 100 Hz samples with no horizontal push and the yaw rate `gz(i)`.
    pub fn feed_yaw(gz: impl Fn(usize) -> f64) -> Vec<Detection> {
        let mut d = ConsistencyDetector::new(
            ConsistencyParams {
                t_sigma_s: 0.08,
                xy_with_rotation_mps2: 8.0,
                angular_accel_radps2: 100.0,
                z_residual_mps2: 5.0,
                xy_alone_mps2: 45.0,
                bias_time_constant_s: 1.0,
                persistence_s: 0.001,
                yaw_accel_radps2: Some(120.0),
                yaw_rate_radps: Some(1.0),
            },
            0.2,
        );
        let mut out = Vec::new();
        for i in 0..300 {
            let t = i as f64 * 0.01;
            d.on_thrust_command(t, 9.81);
            out.extend(d.on_imu(&ImuSample {
                t,
                accel_body: Vector3::new(1.0, 0.5, 9.81),
                gyro_body: Vector3::new(0.0, 0.0, gz(i)),
            }));
        }
        out
    }
}

#[cfg(test)]
mod yaw_torque_tests {
    use super::yaw_torque_tests_support::*;

    #[test]
    fn a_yaw_kick_the_rotors_cannot_make_is_a_contact_without_any_push() {
        // A slow push on a propeller: the yaw rate jumps by 2 rad/s in one 10 ms sample
        // (200 rad/s², over three times the Crazyflie's yaw authority), with no |a_xy| spike.
        let d = feed_yaw(|i| if i >= 150 { 2.0 } else { 0.0 });
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].test, d[0].t), (Test::YawTorque, 1.5));
        // The stack's own yaw manoeuvre, at the authority's 50 rad/s² up to 3 rad/s: nothing.
        let d = feed_yaw(|i| (0.5 * (i as f64 - 100.0).max(0.0)).min(3.0));
        assert!(d.is_empty(), "{d:?}");
        // A jump below the yaw rate that steady flight never exceeds: nothing.
        assert!(feed_yaw(|i| if i >= 150 { 0.8 } else { 0.0 }).is_empty());
    }
}

#[cfg(test)]
mod yaw_onset_tests {
    use super::yaw_torque_tests_support::*;

    #[test]
    fn a_vehicle_already_spinning_is_not_a_new_contact() {
        // Spinning at 5 rad/s after a collision, the yaw rate kicked again by 2 rad/s: no onset.
        let d = feed_yaw(|i| if i >= 150 { 7.0 } else { 5.0 });
        assert!(d.is_empty(), "{d:?}");
    }
}

#[cfg(test)]
mod registry_tests {
    use super::*;

    fn cfg(text: &str) -> DetectorConfig {
        toml::from_str(text).unwrap()
    }

    const PAPER: &str = "[paper]\ndelta_xy_mps2 = 20.0\ndelta_z_mps2 = 5.0\nt_sigma_s = 0.08\n";

    #[test]
    fn each_detector_reads_and_checks_its_own_table() {
        let ok = cfg(&format!("default = \"paper\"\nrefractory_s = 0.2\n{PAPER}"));
        validate(&ok).unwrap();
        assert!(build("paper", &ok).unwrap().is_some());
        assert!(build("none", &ok).unwrap().is_none());
        // A detector without its table cannot be built, and cannot be the default.
        let Err(e) = build("consistency", &ok) else {
            panic!("built without a table")
        };
        assert!(e.message.contains("[detector.consistency]"), "{e:?}");
        let bad_default = cfg(&format!(
            "default = \"consistency\"\nrefractory_s = 0.2\n{PAPER}"
        ));
        assert_eq!(validate(&bad_default).unwrap_err().0, "detector.default");
        // A bad value names its field; an unknown table names itself.
        let bad = cfg(&format!(
            "default = \"paper\"\nrefractory_s = 0.2\n{}",
            PAPER.replace("20.0", "-1.0")
        ));
        assert_eq!(
            validate(&bad).unwrap_err().0,
            "detector.paper.delta_xy_mps2"
        );
        let unknown = cfg(&format!(
            "default = \"paper\"\nrefractory_s = 0.2\n{PAPER}[papr]\nx = 1\n"
        ));
        assert_eq!(validate(&unknown).unwrap_err().0, "detector.papr");
        let field = cfg(&format!(
            "default = \"paper\"\nrefractory_s = 0.2\n{PAPER}extra = 1.0\n"
        ));
        let (path, msg) = validate(&field).unwrap_err();
        assert_eq!(path, "detector.paper");
        assert!(msg.contains("extra"), "{msg}");
    }
}
