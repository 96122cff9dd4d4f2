//! Configuration of the stack: gains and rates from the `[controller]` table of a vehicle file,
//! and the nominal airframe model the stack believes in.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::pid::PidGains;

/// The nominal airframe the stack is designed for. It may differ from the simulated one (for
/// example under Monte Carlo mass variations): the stack never sees the true parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct AirframeModel {
    /// Mass (kg).
    pub mass: f64,
    /// Principal moments of inertia about body x, y, z (kg m²).
    pub inertia_diag: Vector3<f64>,
    /// Rotor hub positions in the body frame (m).
    pub rotor_pos_body: [Vector3<f64>; 4],
    /// Spin direction of each rotor seen from above: +1 counter-clockwise, -1 clockwise.
    pub rotor_spin: [f64; 4],
    /// Yaw reaction torque per unit thrust (m).
    pub yaw_moment_per_thrust: f64,
    /// Minimum and maximum thrust per rotor (N).
    pub thrust_min: f64,
    /// Maximum thrust per rotor (N).
    pub thrust_max: f64,
    /// First-order time constant of the motors (s).
    pub motor_tau: f64,
    /// Angular momentum of a spinning rotor (propeller with the motor's rotor) per square
    /// root of its thrust, `I_p / sqrt(k_f)` (N m s per sqrt(N)), from `T = k_f ω²`; 0 where
    /// it is not modelled.
    pub rotor_momentum_per_sqrt_thrust: f64,
    /// Propeller radius (m).
    pub rotor_radius: f64,
}

impl AirframeModel {
    /// The rotors' angular momentum about body z at thrusts `thrusts` (N m s; 0 where their
    /// spin is not modelled): `Σ s_i (I_p / sqrt(k_f)) sqrt(T_i)`.
    pub fn rotor_momentum(&self, thrusts: &[f64; 4]) -> f64 {
        (0..4)
            .map(|i| {
                self.rotor_spin[i]
                    * self.rotor_momentum_per_sqrt_thrust
                    * thrusts[i].max(0.0).sqrt()
            })
            .sum()
    }
}

/// One step of Euler's equation under `torque` (N m, body), with the gyroscopic torque of the
/// rotors' spin (`momentum`: `I_p / sqrt(k_f)`) at the thrusts `delivered`: the airframe of
/// the controllers' unit tests.
#[cfg(test)]
pub(crate) fn euler_step(
    af: &AirframeModel,
    omega: &mut Vector3<f64>,
    torque: Vector3<f64>,
    delivered: &[f64; 4],
    momentum: f64,
    dt: f64,
) {
    let h = AirframeModel {
        rotor_momentum_per_sqrt_thrust: momentum,
        ..af.clone()
    }
    .rotor_momentum(delivered);
    let j = af.inertia_diag;
    let tau =
        torque - omega.cross(&Vector3::new(0.0, 0.0, h)) - omega.cross(&j.component_mul(omega));
    *omega += tau.component_div(&j) * dt;
}

/// The Crazyflie's nominal airframe (`vehicles/crazyflie2.toml`) without the rotors' spin, for
/// the controllers' unit tests.
#[cfg(test)]
pub(crate) fn test_airframe() -> AirframeModel {
    let a = 0.0325;
    AirframeModel {
        mass: 0.027,
        inertia_diag: Vector3::new(1.66e-5, 1.66e-5, 2.93e-5),
        rotor_pos_body: [
            Vector3::new(a, -a, 0.0),
            Vector3::new(-a, -a, 0.0),
            Vector3::new(-a, a, 0.0),
            Vector3::new(a, a, 0.0),
        ],
        rotor_spin: [-1.0, 1.0, -1.0, 1.0],
        yaw_moment_per_thrust: 0.006,
        thrust_min: 0.0,
        thrust_max: 0.142,
        motor_tau: 0.072,
        rotor_momentum_per_sqrt_thrust: 0.0,
        rotor_radius: 0.023,
    }
}

/// Rates of the stack's loops (Hz). Each must divide the physics rate.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Off-board loop: mission and position controller, and the radio link (Hz).
    pub offboard_hz: f64,
    /// On-board attitude loop (Hz).
    pub attitude_hz: f64,
    /// On-board body-rate loop and mixer (Hz).
    pub rate_hz: f64,
}

/// Position controller gains. Outputs are accelerations (m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionGains {
    /// Horizontal axes: acceleration per metre of error (kp), per metre-second (ki), per m/s (kd).
    pub xy: PidGains,
    /// Vertical axis, same units.
    pub z: PidGains,
    /// Largest tilt the controller asks for (degrees).
    pub max_tilt_deg: f64,
    /// Position error is clamped to this length before the PID (m).
    pub max_error_m: f64,
}

/// Attitude loop: proportional on the attitude error, output a body-rate target (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeGains {
    /// Roll and pitch: rate target per radian of error (1/s).
    pub kp_rp: f64,
    /// Yaw: rate target per radian of error (1/s).
    pub kp_yaw: f64,
    /// Largest roll/pitch rate target (rad/s).
    pub max_rate_rp: f64,
    /// Largest yaw rate target (rad/s).
    pub max_rate_yaw: f64,
}

/// Body-rate loop: angular acceleration per rad/s of rate error (1/s); the torque is the nominal
/// inertia times this acceleration plus the gyroscopic term.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateGains {
    /// Roll rate PID.
    pub roll: PidGains,
    /// Pitch rate PID.
    pub pitch: PidGains,
    /// Yaw rate PID.
    pub yaw: PidGains,
}

/// On-board attitude estimator.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorGains {
    /// Fraction of the attitude error to a mocap sample corrected at each sample (0..1).
    pub mocap_attitude_gain: f64,
    /// How old a mocap attitude is when it reaches the flight computer (s): each sample is
    /// compared with the estimate of that age, not with the current one. 0: compared with the
    /// current estimate.
    #[serde(default)]
    pub mocap_latency_s: f64,
}

/// Off-board velocity commands for a vehicle with a closed internal controller (Tello).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityCommandGains {
    /// Velocity per metre of position error to the reference point (1/s).
    pub kp: f64,
    /// Yaw rate per radian of yaw error (1/s).
    pub kp_yaw: f64,
}

/// Everything the `[controller]` table of a vehicle file holds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackConfig {
    /// Loop rates.
    pub rates: Rates,
    /// Position controller (low-level vehicles).
    pub position: Option<PositionGains>,
    /// Attitude controller (low-level vehicles).
    pub attitude: Option<AttitudeGains>,
    /// Body-rate controller (low-level vehicles).
    pub body_rate: Option<RateGains>,
    /// On-board estimator (low-level vehicles).
    pub estimator: Option<EstimatorGains>,
    /// Velocity commands (velocity-command vehicles).
    pub velocity: Option<VelocityCommandGains>,
    /// Gain schedule of the attitude loop on tilt (low-level vehicles; none: fixed gains).
    pub attitude_schedule: Option<AttitudeSchedule>,
    /// Rotor fault detection on board (low-level vehicles; none: no fault detection).
    #[serde(default)]
    pub fault: Option<crate::fault::FaultConfig>,
}

/// Attitude gains scheduled on the current tilt: piecewise linear between breakpoints, held
/// beyond the ends. Near level the nominal gains apply; at large tilt (after a collision) the
/// loop is stiffer and allowed faster rates, for an aggressive return to level.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeSchedule {
    /// Tilt breakpoints (degrees), increasing.
    pub tilt_deg: Vec<f64>,
    /// Roll/pitch gain at each breakpoint (1/s).
    pub kp_rp: Vec<f64>,
    /// Roll/pitch rate limit at each breakpoint (rad/s).
    pub max_rate_rp: Vec<f64>,
    /// Fraction of the yaw-rate error the rate loop acts on at each breakpoint, in [0, 1]
    /// (default 1 everywhere). Below 1 at large tilt, the rotors are not spent on stopping a
    /// collision's yaw spin while roll and pitch still need them (the paper's Table I: failed
    /// recoveries spun faster in yaw; it proposes ignoring yaw during the initial recovery).
    #[serde(default)]
    pub yaw_authority: Option<Vec<f64>>,
}

impl AttitudeSchedule {
    /// Check the breakpoints; the message names the field at fault.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let n = self.tilt_deg.len();
        if n == 0 || self.kp_rp.len() != n || self.max_rate_rp.len() != n {
            return Err((
                "tilt_deg",
                format!("expected equally long, non-empty arrays (tilt_deg has {n})"),
            ));
        }
        if self
            .tilt_deg
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
            || self.tilt_deg.iter().any(|t| !t.is_finite())
        {
            return Err((
                "tilt_deg",
                "expected finite, strictly increasing breakpoints".into(),
            ));
        }
        if self
            .kp_rp
            .iter()
            .chain(&self.max_rate_rp)
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(("kp_rp", "expected finite gains and rate limits > 0".into()));
        }
        if let Some(y) = &self.yaw_authority {
            if y.len() != n {
                return Err((
                    "yaw_authority",
                    format!("expected {n} values, one per tilt_deg breakpoint"),
                ));
            }
            if y.iter().any(|v| !(0.0..=1.0).contains(v)) {
                return Err(("yaw_authority", "expected fractions in [0, 1]".into()));
            }
        }
        Ok(())
    }

    /// The yaw authority at `tilt_rad` (1 without a `yaw_authority` row).
    pub fn yaw_at(&self, tilt_rad: f64) -> f64 {
        self.yaw_authority.as_ref().map_or(1.0, |y| {
            interpolate(&self.tilt_deg, y, tilt_rad.to_degrees())
        })
    }

    /// (kp_rp, max_rate_rp) at `tilt_rad`.
    pub fn at(&self, tilt_rad: f64) -> (f64, f64) {
        let t = tilt_rad.to_degrees();
        let lerp = |v: &[f64]| interpolate(&self.tilt_deg, v, t);
        (lerp(&self.kp_rp), lerp(&self.max_rate_rp))
    }
}

/// Piecewise linear through (x[i], v[i]), held beyond the ends.
fn interpolate(x: &[f64], v: &[f64], t: f64) -> f64 {
    if t <= x[0] {
        return v[0];
    }
    for i in 1..x.len() {
        if t <= x[i] {
            let s = (t - x[i - 1]) / (x[i] - x[i - 1]);
            return v[i - 1] + s * (v[i] - v[i - 1]);
        }
    }
    v[v.len() - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_interpolates_and_holds_at_the_ends() {
        let s = AttitudeSchedule {
            tilt_deg: vec![10.0, 30.0, 60.0],
            kp_rp: vec![3.5, 6.0, 8.0],
            max_rate_rp: vec![8.0, 12.0, 16.0],
            yaw_authority: None,
        };
        s.validate().unwrap();
        assert_eq!(s.at(0.0), (3.5, 8.0));
        assert_eq!(s.yaw_at(1.0), 1.0);
        let y = AttitudeSchedule {
            yaw_authority: Some(vec![1.0, 0.5, 0.0]),
            ..s.clone()
        };
        y.validate().unwrap();
        assert!((y.yaw_at(45f64.to_radians()) - 0.25).abs() < 1e-9);
        assert_eq!(y.yaw_at(0.0), 1.0);
        for bad in [vec![1.0, 0.5], vec![1.0, 1.5, 0.0]] {
            let b = AttitudeSchedule {
                yaw_authority: Some(bad),
                ..s.clone()
            };
            assert_eq!(b.validate().unwrap_err().0, "yaw_authority");
        }
        let (k, r) = s.at(20f64.to_radians());
        assert!((k - 4.75).abs() < 1e-9 && (r - 10.0).abs() < 1e-9);
        assert_eq!(s.at(90f64.to_radians()), (8.0, 16.0));
        let bad = AttitudeSchedule {
            tilt_deg: vec![10.0, 5.0],
            ..s.clone()
        };
        assert!(bad.validate().is_err());
    }
}
