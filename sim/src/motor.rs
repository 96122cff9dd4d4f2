//! Motors: first-order lag from commanded to delivered thrust, thrust limits, prop strike.

use crate::params::MotorParams;

/// The four motors of a quadrotor.
///
/// Each delivered thrust follows its command through a first-order lag with time constant
/// `tau`, discretized exactly: `T += (1 - exp(-dt / tau)) (T_cmd - T)`, so a step reaches
/// `1 - 1/e` (63.2 %) of its final value after `tau` to within one step. Commands are clamped to
/// the thrust limits. A struck rotor delivers only `strike_fraction` of its thrust until its
/// strike timer runs out.
#[derive(Debug, Clone)]
pub struct Motors {
    params: MotorParams,
    alpha: f64,
    thrust: [f64; 4],
    command: [f64; 4],
    strike_until: [f64; 4],
    strike_fraction: f64,
    strike_duration: f64,
}

impl Motors {
    /// Motors at `initial` thrust (N per rotor) for physics step `dt`.
    pub fn new(
        params: MotorParams,
        strike_fraction: f64,
        strike_duration: f64,
        dt: f64,
        initial: f64,
    ) -> Self {
        let alpha = if params.tau_s > 0.0 {
            1.0 - (-dt / params.tau_s).exp()
        } else {
            1.0
        };
        let t0 = initial.clamp(params.thrust_min_n, params.thrust_max_n);
        Self {
            params,
            alpha,
            thrust: [t0; 4],
            command: [t0; 4],
            strike_until: [f64::NEG_INFINITY; 4],
            strike_fraction,
            strike_duration,
        }
    }

    /// Set the thrust commands (N); they are clamped to the limits.
    pub fn command(&mut self, cmd: &[f64; 4]) {
        for (c, &x) in self.command.iter_mut().zip(cmd) {
            *c = x.clamp(self.params.thrust_min_n, self.params.thrust_max_n);
        }
    }

    /// Advance one physics step ending at time `t`; returns the delivered thrusts (N).
    #[allow(clippy::needless_range_loop)] // four parallel arrays, one index
    pub fn step(&mut self, t: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        for i in 0..4 {
            self.thrust[i] += self.alpha * (self.command[i] - self.thrust[i]);
            let k = if t < self.strike_until[i] {
                self.strike_fraction
            } else {
                1.0
            };
            out[i] = k * self.params.thrust_scale * self.thrust[i];
        }
        out
    }

    /// Rotor `i` hit something at time `t`.
    pub fn strike(&mut self, i: usize, t: f64) {
        self.strike_until[i] = self.strike_until[i].max(t + self.strike_duration);
    }

    /// Thrust commands as clamped (N).
    pub fn commands(&self) -> [f64; 4] {
        self.command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(tau: f64) -> MotorParams {
        MotorParams {
            thrust_min_n: 0.0,
            thrust_max_n: 1.0,
            tau_s: tau,
            yaw_moment_per_thrust_m: 0.006,
            thrust_scale: 1.0,
        }
    }

    #[test]
    fn step_reaches_63_percent_at_tau_within_one_step() {
        let dt = 1e-3;
        let tau = 0.072;
        let mut m = Motors::new(params(tau), 0.0, 0.0, dt, 0.0);
        m.command(&[1.0; 4]);
        let target = 1.0 - (-1.0f64).exp();
        let mut k_cross = None;
        for k in 1..1000u64 {
            let t = m.step(k as f64 * dt)[0];
            if t >= target && k_cross.is_none() {
                k_cross = Some(k);
            }
        }
        let t_cross = k_cross.unwrap() as f64 * dt;
        assert!(
            (t_cross - tau).abs() <= dt + 1e-12,
            "63 % at {t_cross} s, tau {tau} s"
        );
    }

    #[test]
    fn commands_are_clamped_and_strikes_cut_thrust() {
        let mut m = Motors::new(params(0.0), 0.1, 0.5, 1e-3, 0.5);
        m.command(&[2.0, -1.0, 0.5, 0.5]);
        let t = m.step(0.001);
        assert_eq!(t, [1.0, 0.0, 0.5, 0.5]);
        m.strike(2, 0.001);
        let t = m.step(0.002);
        assert!((t[2] - 0.05).abs() < 1e-12);
        let t = m.step(0.6);
        assert_eq!(t[2], 0.5);
    }
}
