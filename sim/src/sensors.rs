//! Sensors: IMU and motion capture, each with its rate, noise and latency.
//!
//! Both turn the true state into the typed messages of `fcr-controllers` shape (plain structs
//! here, converted by the closed loop) and deliver them through a [`DelayLine`].

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::GRAVITY;
use crate::delay::{DelayLine, ticks};
use crate::params::{ImuParams, MocapParams};
use crate::world::TrueState;

/// An IMU sample (body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Time of measurement (s).
    pub t: f64,
    /// Specific force (m/s²).
    pub accel_body: Vector3<f64>,
    /// Angular rate (rad/s).
    pub gyro_body: Vector3<f64>,
}

/// A motion-capture sample (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapReading {
    /// Time of measurement (s).
    pub t: f64,
    /// Position (m).
    pub pos_world: Vector3<f64>,
    /// Velocity (m/s).
    pub vel_world: Vector3<f64>,
    /// Attitude, body to world.
    pub q_world_body: UnitQuaternion<f64>,
}

/// First-order low-pass filter per axis, exact discretization.
#[derive(Debug, Clone)]
pub struct LowPass {
    alpha: f64,
    y: Option<Vector3<f64>>,
}

impl LowPass {
    /// Cut-off `fc_hz` at step `dt`; `fc_hz = 0` passes the input through.
    pub fn new(fc_hz: f64, dt: f64) -> Self {
        let alpha = if fc_hz > 0.0 {
            1.0 - (-std::f64::consts::TAU * fc_hz * dt).exp()
        } else {
            1.0
        };
        Self { alpha, y: None }
    }

    /// Filter one sample.
    pub fn apply(&mut self, x: Vector3<f64>) -> Vector3<f64> {
        let y = match self.y {
            None => x,
            Some(y) => y + self.alpha * (x - y),
        };
        self.y = Some(y);
        y
    }
}

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    if sigma == 0.0 {
        return Vector3::zeros();
    }
    Vector3::from_fn(|_, _| {
        let n: f64 = StandardNormal.sample(rng);
        sigma * n
    })
}

/// Specific force at a point `r_body` of a rigid body, body frame:
/// `f = R^T (a - g) + alpha x r + omega x (omega x r)` with `g = (0, 0, -9.81)`.
pub fn specific_force_at(s: &TrueState, r_body: &Vector3<f64>) -> Vector3<f64> {
    let a_minus_g = s.accel_world + Vector3::new(0.0, 0.0, GRAVITY);
    s.q_world_body.inverse() * a_minus_g
        + s.alpha_body.cross(r_body)
        + s.omega_body.cross(&s.omega_body.cross(r_body))
}

/// The IMU: sensor noise at the physics rate, saturation, on-board low-pass, decimation to the
/// output rate, latency.
pub struct Imu {
    params: ImuParams,
    rng: ChaCha8Rng,
    r_body: Vector3<f64>,
    accel_lpf: LowPass,
    gyro_lpf: LowPass,
    sigma_accel: f64,
    sigma_gyro: f64,
    loop_hz: f64,
    line: DelayLine<ImuReading>,
}

impl Imu {
    /// An IMU for a physics step `dt`, drawing noise from `rng`.
    pub fn new(params: ImuParams, dt: f64, rng: ChaCha8Rng) -> Self {
        let fs = 1.0 / dt;
        Self {
            params,
            rng,
            r_body: Vector3::from(params.position_m),
            accel_lpf: LowPass::new(params.accel_lpf_hz, dt),
            gyro_lpf: LowPass::new(params.gyro_lpf_hz, dt),
            // A white-noise density N sampled at fs has a standard deviation N * sqrt(fs).
            sigma_accel: params.accel_noise_density * fs.sqrt(),
            sigma_gyro: params.gyro_noise_density * fs.sqrt(),
            loop_hz: fs,
            line: DelayLine::new(ticks(params.latency_s, dt)),
        }
    }

    /// Sense the state at the end of physics step `tick`.
    pub fn sense(&mut self, tick: u64, s: &TrueState) {
        let a_range = self.params.accel_range_mps2;
        let g_range = self.params.gyro_range_radps;
        let f = specific_force_at(s, &self.r_body) + gaussian3(&mut self.rng, self.sigma_accel);
        let w = s.omega_body + gaussian3(&mut self.rng, self.sigma_gyro);
        let f = f.map(|x| x.clamp(-a_range, a_range));
        let w = w.map(|x| x.clamp(-g_range, g_range));
        let f = self.accel_lpf.apply(f);
        let w = self.gyro_lpf.apply(w);
        let div = (self.loop_hz / self.params.rate_hz).round().max(1.0) as u64;
        if tick.is_multiple_of(div) {
            self.line.push(
                tick,
                ImuReading {
                    t: s.t,
                    accel_body: f,
                    gyro_body: w,
                },
            );
        }
    }

    /// The next sample due for delivery at `tick`.
    pub fn deliver(&mut self, tick: u64) -> Option<ImuReading> {
        self.line.pop_due(tick)
    }
}

/// Motion capture: sampled at its rate with Gaussian noise and dropouts, delivered after its
/// latency.
pub struct Mocap {
    params: MocapParams,
    rng: ChaCha8Rng,
    loop_hz: f64,
    line: DelayLine<MocapReading>,
}

impl Mocap {
    /// A mocap system for physics step `dt`, drawing noise from `rng`.
    pub fn new(params: MocapParams, dt: f64, rng: ChaCha8Rng) -> Self {
        Self {
            params,
            rng,
            loop_hz: 1.0 / dt,
            line: DelayLine::new(ticks(params.latency_s, dt)),
        }
    }

    /// Sense the state at the end of physics step `tick`.
    pub fn sense(&mut self, tick: u64, s: &TrueState) {
        let div = (self.loop_hz / self.params.rate_hz).round().max(1.0) as u64;
        if !tick.is_multiple_of(div) {
            return;
        }
        if let Some(r) = self.measure(s) {
            self.line.push(tick, r);
        }
    }

    /// One noisy sample of the state, or `None` for a dropout, outside the delivery schedule
    /// (used to warm-start the stack with the pose the vehicle held before the run).
    pub fn measure(&mut self, s: &TrueState) -> Option<MocapReading> {
        let p = self.params;
        // Draw every random number of the sample before deciding on a dropout, so that the noise
        // stream does not depend on the dropout probability.
        let dp = gaussian3(&mut self.rng, p.position_noise_m);
        let dv = gaussian3(&mut self.rng, p.velocity_noise_mps);
        let dq = gaussian3(&mut self.rng, p.attitude_noise_rad);
        let u: f64 = rand::RngExt::random(&mut self.rng);
        if u < p.dropout_probability {
            return None;
        }
        Some(MocapReading {
            t: s.t,
            pos_world: s.pos_world + dp,
            vel_world: s.vel_world + dv,
            q_world_body: s.q_world_body * UnitQuaternion::from_scaled_axis(dq),
        })
    }

    /// The next sample due for delivery at `tick`.
    pub fn deliver(&mut self, tick: u64) -> Option<MocapReading> {
        self.line.pop_due(tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rest() -> TrueState {
        TrueState {
            t: 0.0,
            pos_world: Vector3::zeros(),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::identity(),
            omega_body: Vector3::zeros(),
            accel_world: Vector3::zeros(),
            alpha_body: Vector3::zeros(),
        }
    }

    #[test]
    fn level_at_rest_reads_plus_g_and_free_fall_reads_zero() {
        let s = rest();
        let f = specific_force_at(&s, &Vector3::new(0.01, 0.0, 0.0));
        assert!((f - Vector3::new(0.0, 0.0, GRAVITY)).norm() < 1e-12);
        let mut fall = s;
        fall.accel_world = Vector3::new(0.0, 0.0, -GRAVITY);
        assert!(specific_force_at(&fall, &Vector3::zeros()).norm() < 1e-12);
    }

    #[test]
    fn lever_arm_adds_the_centripetal_term() {
        let mut s = rest();
        s.accel_world = Vector3::new(0.0, 0.0, -GRAVITY); // free fall, isolate the rotation
        s.omega_body = Vector3::new(0.0, 0.0, 10.0);
        let r = Vector3::new(0.02, 0.0, 0.0);
        let f = specific_force_at(&s, &r);
        // omega x (omega x r) = -omega² r
        assert!((f - Vector3::new(-100.0 * 0.02, 0.0, 0.0)).norm() < 1e-12);
    }
}
