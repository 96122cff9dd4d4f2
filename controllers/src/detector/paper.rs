//! The paper's detector, eq. (2) and (3).

use serde::Deserialize;

use super::{
    Detection, Detector, Refractory, Registration, Residuals, Test, ThrustHistory, non_negative,
    params, positive,
};
use crate::messages::ImuSample;

/// `paper`, from `[detector.paper]`.
pub(super) const REGISTRATION: Registration = Registration {
    name: "paper",
    build: |table, refractory_s| {
        let p: PaperParams = params(table)?;
        positive("delta_xy_mps2", p.delta_xy_mps2)?;
        non_negative("delta_z_mps2", p.delta_z_mps2)?;
        non_negative("t_sigma_s", p.t_sigma_s)?;
        Ok(Box::new(PaperDetector::new(p, refractory_s)))
    },
};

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
    fn name(&self) -> &str {
        "paper"
    }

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
