//! The consistency detector: a horizontal spike counts as an impact only when the body also
//! starts to rotate, or the bias-tracked z residual jumps, or the spike is beyond vibration, or
//! the yaw rate jumps faster than the rotors can turn the airframe.

use serde::Deserialize;

use super::{
    Detection, Detector, Refractory, Registration, Residuals, Test, ThrustHistory, non_negative,
    params, positive,
};
use crate::messages::ImuSample;

/// `consistency`, from `[detector.consistency]`.
pub(super) const REGISTRATION: Registration = Registration {
    name: "consistency",
    build: |table, refractory_s| {
        let c: ConsistencyParams = params(table)?;
        non_negative("t_sigma_s", c.t_sigma_s)?;
        positive("xy_with_rotation_mps2", c.xy_with_rotation_mps2)?;
        positive("angular_accel_radps2", c.angular_accel_radps2)?;
        positive("z_residual_mps2", c.z_residual_mps2)?;
        positive("xy_alone_mps2", c.xy_alone_mps2)?;
        positive("bias_time_constant_s", c.bias_time_constant_s)?;
        non_negative("persistence_s", c.persistence_s)?;
        if let Some(v) = c.yaw_accel_radps2 {
            positive("yaw_accel_radps2", v)?;
        }
        if let Some(v) = c.yaw_rate_radps {
            positive("yaw_rate_radps", v)?;
        }
        Ok(Box::new(ConsistencyDetector::new(c, refractory_s)))
    },
};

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
    /// Some test (any of them, not necessarily the same one) must fire on consecutive samples
    /// spanning this long (s): one sample at 100 Hz, several at 1 kHz, where single vibration
    /// samples are 10 times as frequent.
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
    fn name(&self) -> &str {
        "consistency"
    }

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
