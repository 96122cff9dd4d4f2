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

use std::collections::VecDeque;

use serde::Deserialize;

use crate::messages::ImuSample;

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

/// Parameters of the paper's detector (eq. 2 and 3).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperParams {
    /// Δ of eq. (2) (m/s²).
    pub delta_xy_mps2: f64,
    /// Δz of eq. (3) (m/s²); 0 disables the z test.
    pub delta_z_mps2: f64,
    /// t_σ of eq. (3) (s).
    pub t_sigma_s: f64,
}

/// Parameters of the consistency detector.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsistencyParams {
    /// Thrust-to-a_z delay (s).
    pub t_sigma_s: f64,
    /// |a_xy| that counts when the body rotates at the same time (m/s²).
    pub xy_with_rotation_mps2: f64,
    /// Angular acceleration that counts as a rotation onset (rad/s²).
    pub angular_accel_radps2: f64,
    /// Bias-tracked z residual that counts alone (m/s²).
    pub z_residual_mps2: f64,
    /// |a_xy| that counts alone (m/s²).
    pub xy_alone_mps2: f64,
    /// Time constant of the z bias tracker (s).
    pub bias_time_constant_s: f64,
    /// A test must hold on consecutive samples spanning this long (s): one sample at 100 Hz,
    /// several at 1 kHz, where single vibration samples are 10 times as frequent.
    #[serde(default)]
    pub persistence_s: f64,
    /// Yaw acceleration beyond the airframe's own yaw authority that counts, with
    /// [`ConsistencyParams::yaw_rate_radps`], as an outside torque (rad/s²; absent: off).
    #[serde(default)]
    pub yaw_accel_radps2: Option<f64>,
    /// Yaw rate that counts with it (rad/s).
    #[serde(default)]
    pub yaw_rate_radps: Option<f64>,
}

/// The `[detector]` table of a vehicle file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorConfig {
    /// Detector used when the scenario names none: `paper` or `consistency`.
    pub default: String,
    /// Detections closer than this form one event (s).
    pub refractory_s: f64,
    /// The paper's detector.
    pub paper: PaperParams,
    /// The consistency detector.
    pub consistency: ConsistencyParams,
}

/// The detector names `fcr` accepts.
pub const DETECTOR_NAMES: [&str; 2] = ["paper", "consistency"];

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

/// Build the detector `name` from a vehicle's configuration.
pub fn build(name: &str, cfg: &DetectorConfig) -> Option<Box<dyn Detector + Send>> {
    match name {
        "paper" => Some(Box::new(PaperDetector::new(cfg.paper, cfg.refractory_s))),
        "consistency" => Some(Box::new(ConsistencyDetector::new(
            cfg.consistency,
            cfg.refractory_s,
        ))),
        _ => None,
    }
}

/// Suppression of repeated detections within the refractory period.
#[derive(Debug, Clone)]
struct Refractory {
    period: f64,
    last: Option<f64>,
}

impl Refractory {
    fn admit(&mut self, d: Option<Detection>) -> Option<Detection> {
        let d = d?;
        if self.last.is_some_and(|t| d.t - t < self.period) {
            self.last = Some(d.t);
            return None;
        }
        self.last = Some(d.t);
        Some(d)
    }
}

/// The paper's detector, eq. (2) and eq. (3).
#[derive(Debug, Clone)]
pub struct PaperDetector {
    p: PaperParams,
    thrust: ThrustHistory,
    refractory: Refractory,
    last: Residuals,
}

impl PaperDetector {
    /// A detector with the paper's parameters.
    pub fn new(p: PaperParams, refractory_s: f64) -> Self {
        Self {
            p,
            thrust: ThrustHistory::default(),
            refractory: Refractory {
                period: refractory_s,
                last: None,
            },
            last: Residuals::default(),
        }
    }
}

impl Detector for PaperDetector {
    fn on_thrust_command(&mut self, t: f64, thrust_acc: f64) {
        self.thrust.push(t, thrust_acc);
    }

    fn on_imu(&mut self, s: &ImuSample) -> Option<Detection> {
        let a = s.accel_body;
        // Eq. (2).
        let xy = a.x.hypot(a.y);
        // Eq. (3): T_s = T_c(t - t_sigma).
        let z = self
            .thrust
            .at(s.t - self.p.t_sigma_s)
            .map_or(0.0, |ts| a.z - ts);
        self.last = Residuals {
            xy,
            z,
            angular_accel: 0.0,
        };
        let d = |test, residual, threshold| Detection::of(s, test, residual, threshold);
        let fired = if xy > self.p.delta_xy_mps2 {
            Some(d(Test::Xy, xy, self.p.delta_xy_mps2))
        } else if self.p.delta_z_mps2 > 0.0 && z.abs() > self.p.delta_z_mps2 {
            Some(d(Test::Z, z.abs(), self.p.delta_z_mps2))
        } else {
            None
        };
        self.refractory.admit(fired)
    }

    fn residuals(&self) -> Residuals {
        self.last
    }

    fn thresholds(&self) -> (f64, f64) {
        (self.p.delta_xy_mps2, self.p.delta_z_mps2)
    }
}

/// The consistency detector (see the module docs).
#[derive(Debug, Clone)]
pub struct ConsistencyDetector {
    p: ConsistencyParams,
    thrust: ThrustHistory,
    refractory: Refractory,
    bias_z: f64,
    streak: usize,
    last_gyro: Option<(f64, nalgebra::Vector3<f64>)>,
    last: Residuals,
}

impl ConsistencyDetector {
    /// A detector with the given parameters.
    pub fn new(p: ConsistencyParams, refractory_s: f64) -> Self {
        Self {
            p,
            thrust: ThrustHistory::default(),
            refractory: Refractory {
                period: refractory_s,
                last: None,
            },
            bias_z: 0.0,
            streak: 0,
            last_gyro: None,
            last: Residuals::default(),
        }
    }
}

impl Detector for ConsistencyDetector {
    fn on_thrust_command(&mut self, t: f64, thrust_acc: f64) {
        self.thrust.push(t, thrust_acc);
    }

    fn on_imu(&mut self, s: &ImuSample) -> Option<Detection> {
        let p = self.p;
        let a = s.accel_body;
        let xy = a.x.hypot(a.y);
        let (angular_accel, yaw_accel, yaw_before, dt) = match self.last_gyro {
            Some((t0, g0)) if s.t > t0 => (
                (s.gyro_body - g0).norm() / (s.t - t0),
                (s.gyro_body.z - g0.z).abs() / (s.t - t0),
                g0.z.abs(),
                s.t - t0,
            ),
            _ => (0.0, 0.0, f64::INFINITY, 0.0),
        };
        self.last_gyro = Some((s.t, s.gyro_body));
        // Eq. (3) residual with the thrust map's bias tracked away.
        let raw_z = self.thrust.at(s.t - p.t_sigma_s).map(|ts| a.z - ts);
        // The bias starts at zero (the thrust map is taken as right) and follows the residual
        // slowly while it is small, so an impact or a take-off does not teach it.
        let z = raw_z.map_or(0.0, |r| r - self.bias_z);
        if let Some(r) = raw_z
            && z.abs() < 0.5 * p.z_residual_mps2
            && dt > 0.0
        {
            self.bias_z += (r - self.bias_z) * (dt / p.bias_time_constant_s).min(1.0);
        }
        self.last = Residuals {
            xy,
            z,
            angular_accel,
        };
        let d = |test, residual, threshold| Detection::of(s, test, residual, threshold);
        let fired = if xy > p.xy_alone_mps2 {
            Some(d(Test::XyHard, xy, p.xy_alone_mps2))
        } else if xy > p.xy_with_rotation_mps2 && angular_accel > p.angular_accel_radps2 {
            Some(d(Test::XyRotation, xy, p.xy_with_rotation_mps2))
        } else if z.abs() > p.z_residual_mps2 {
            Some(d(Test::Z, z.abs(), p.z_residual_mps2))
        } else if let (Some(acc), Some(rate)) = (p.yaw_accel_radps2, p.yaw_rate_radps)
            && yaw_accel > acc
            && s.gyro_body.z.abs() > rate
            && yaw_before <= rate
        {
            // The onset of a spin from steady yaw: a vehicle already spinning after a collision
            // (the struck propeller's motor driving it back up adds its reaction) is not a new
            // contact.
            Some(d(Test::YawTorque, yaw_accel, acc))
        } else {
            None
        };
        self.streak = if fired.is_some() { self.streak + 1 } else { 0 };
        let needed = if dt > 0.0 {
            ((p.persistence_s / dt) - 1e-9).ceil().max(1.0) as usize
        } else {
            1
        };
        self.refractory
            .admit(fired.filter(|_| self.streak >= needed))
    }

    fn residuals(&self) -> Residuals {
        self.last
    }

    fn thresholds(&self) -> (f64, f64) {
        (self.p.xy_with_rotation_mps2, self.p.z_residual_mps2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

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
