//! A PID controller with integrator clamping (anti-windup) and a filtered derivative.

use serde::Deserialize;

/// PID gains and limits for one axis. Units depend on the loop that uses it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (per second).
    #[serde(default)]
    pub ki: f64,
    /// Derivative gain (seconds).
    #[serde(default)]
    pub kd: f64,
    /// Bound on the integral term's contribution to the output (output units).
    #[serde(default = "default_i_limit")]
    pub i_limit: f64,
    /// Cut-off of the first-order low-pass filter on the derivative (Hz).
    #[serde(default = "default_d_cutoff")]
    pub d_cutoff_hz: f64,
    /// Bound on the output magnitude (output units).
    #[serde(default = "default_out_limit")]
    pub out_limit: f64,
}

fn default_i_limit() -> f64 {
    f64::INFINITY
}
fn default_d_cutoff() -> f64 {
    20.0
}
fn default_out_limit() -> f64 {
    f64::INFINITY
}

impl PidGains {
    /// Check the gains and limits; the error names the field at fault and the valid range.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (field, v) in [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((field, format!("expected a finite gain >= 0, got {v}")));
            }
        }
        if self.i_limit.is_nan() || self.i_limit < 0.0 {
            return Err((
                "i_limit",
                format!(
                    "expected a bound >= 0 (or leave it out), got {}",
                    self.i_limit
                ),
            ));
        }
        if self.out_limit.is_nan() || self.out_limit <= 0.0 {
            return Err((
                "out_limit",
                format!(
                    "expected a bound > 0 (or leave it out), got {}",
                    self.out_limit
                ),
            ));
        }
        if !(self.d_cutoff_hz.is_finite() && self.d_cutoff_hz > 0.0) {
            return Err((
                "d_cutoff_hz",
                format!(
                    "expected a finite frequency > 0 Hz, got {}",
                    self.d_cutoff_hz
                ),
            ));
        }
        Ok(())
    }

    /// Gains with only a proportional term.
    pub fn p(kp: f64) -> Self {
        Self {
            kp,
            ki: 0.0,
            kd: 0.0,
            i_limit: f64::INFINITY,
            d_cutoff_hz: 20.0,
            out_limit: f64::INFINITY,
        }
    }
}

/// State of one PID axis.
///
/// The derivative acts on the measurement (no kick on setpoint steps) and is low-pass filtered.
/// The integrator is clamped to `i_limit` and frozen while the output saturates in the direction
/// that would wind it up further (conditional integration).
#[derive(Debug, Clone)]
pub struct Pid {
    /// The gains in use; may be replaced at run time (gain scheduling).
    pub gains: PidGains,
    integral: f64,
    d_filtered: f64,
    last_measurement: Option<f64>,
}

impl Pid {
    /// A PID at rest.
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
            d_filtered: 0.0,
            last_measurement: None,
        }
    }

    /// Clear the integrator and the derivative memory.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.d_filtered = 0.0;
        self.last_measurement = None;
    }

    /// One update over `dt` seconds. `rate_measurement`, when given, is used as the derivative of
    /// the measurement instead of a finite difference (for example a gyro rate).
    pub fn update(
        &mut self,
        setpoint: f64,
        measurement: f64,
        rate_measurement: Option<f64>,
        dt: f64,
    ) -> f64 {
        let g = self.gains;
        let error = setpoint - measurement;
        let d_meas = match rate_measurement {
            Some(r) => r,
            None => match self.last_measurement {
                Some(last) if dt > 0.0 => (measurement - last) / dt,
                _ => 0.0,
            },
        };
        self.last_measurement = Some(measurement);
        let alpha = if g.d_cutoff_hz > 0.0 {
            let rc = 1.0 / (2.0 * std::f64::consts::PI * g.d_cutoff_hz);
            dt / (rc + dt)
        } else {
            1.0
        };
        self.d_filtered += alpha * (d_meas - self.d_filtered);
        let p = g.kp * error;
        let d = -g.kd * self.d_filtered;
        let unsat = p + self.integral + d;
        let winding_up =
            (unsat > g.out_limit && error > 0.0) || (unsat < -g.out_limit && error < 0.0);
        if !winding_up {
            self.integral = (self.integral + g.ki * error * dt).clamp(-g.i_limit, g.i_limit);
        }
        (p + self.integral + d).clamp(-g.out_limit, g.out_limit)
    }

    /// Current integral term (output units).
    pub fn integral(&self) -> f64 {
        self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proportional_only() {
        let mut pid = Pid::new(PidGains::p(2.0));
        assert_eq!(pid.update(1.0, 0.25, None, 0.01), 1.5);
    }

    #[test]
    fn integrator_is_clamped_and_does_not_wind_up() {
        let mut gains = PidGains::p(0.0);
        gains.ki = 10.0;
        gains.i_limit = 0.5;
        gains.out_limit = 1.0;
        let mut pid = Pid::new(gains);
        for _ in 0..1000 {
            pid.update(1.0, 0.0, None, 0.01);
        }
        assert!((pid.integral() - 0.5).abs() < 1e-12);

        // With an output limit below the integral limit, integration stops at the limit.
        gains.i_limit = 10.0;
        gains.kp = 0.9;
        let mut pid = Pid::new(gains);
        for _ in 0..1000 {
            pid.update(1.0, 0.0, None, 0.01);
        }
        assert!(
            pid.integral() <= 0.2 + 1e-9,
            "integral {} wound up",
            pid.integral()
        );
    }

    #[test]
    fn derivative_on_measurement_is_filtered() {
        let mut gains = PidGains::p(0.0);
        gains.kd = 1.0;
        gains.d_cutoff_hz = 10.0;
        let mut pid = Pid::new(gains);
        pid.update(0.0, 0.0, None, 0.001);
        // A ramp of the measurement at 1 unit/s: the filtered derivative converges to -1.
        let mut out = 0.0;
        for k in 1..2000 {
            out = pid.update(0.0, k as f64 * 0.001, None, 0.001);
        }
        assert!((out + 1.0).abs() < 1e-6);
        // The first step after a jump is attenuated by the filter.
        let mut pid = Pid::new(gains);
        pid.update(0.0, 0.0, None, 0.001);
        let first = pid.update(0.0, 0.001, None, 0.001);
        assert!(first.abs() < 0.1, "unfiltered derivative kick {first}");
    }
}
