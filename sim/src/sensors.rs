//! Sensors: IMU and motion capture, each with its rate, noise and latency.
//!
//! Both turn the true state into the typed messages of `fcr-controllers` shape (plain structs
//! here, converted by the closed loop) and deliver them through a [`DelayLine`].

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StudentT};

use crate::GRAVITY;
use crate::delay::{DelayLine, ticks};
use crate::params::{ImuParams, MocapParams};
use crate::rng::{standard_normal, uniform01};
use crate::world::TrueState;

mod lowpass;
pub use lowpass::LowPass;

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

/// Physics steps per sample of a sensor at `rate_hz` in a loop at `loop_hz` (at least one).
fn decimation(loop_hz: f64, rate_hz: f64) -> u64 {
    (loop_hz / rate_hz).round().max(1.0) as u64
}

/// Three draws of `normal` (x, then y, then z) times `sigma`; none drawn when it is zero.
fn scaled3(sigma: f64, mut normal: impl FnMut() -> f64) -> Vector3<f64> {
    if sigma == 0.0 {
        return Vector3::zeros();
    }
    let x = normal();
    let y = normal();
    let z = normal();
    Vector3::new(sigma * x, sigma * y, sigma * z)
}

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    scaled3(sigma, || standard_normal(rng))
}

/// Draws made ahead, a block at a time, and handed out in the order they were made: the same
/// values in the same order as drawing each when it is needed (nothing else draws from the
/// stream), for less. A sensor draws a few numbers a step between the stack's and rapier's
/// work, which leave the sampler's tables and code out of the cache; a block of them drawn
/// together finds both there.
struct Ahead<T> {
    rng: ChaCha8Rng,
    block: [T; AHEAD],
    next: usize,
}

/// Draws made in blocks of this many.
const AHEAD: usize = 64;

impl<T: Copy + Default> Ahead<T> {
    fn new(rng: ChaCha8Rng) -> Self {
        Self {
            rng,
            block: [T::default(); AHEAD],
            next: AHEAD,
        }
    }

    /// The next draw, `draw` making a block of them when the last one is used up.
    #[inline]
    fn take(&mut self, draw: impl FnMut(&mut ChaCha8Rng) -> T) -> T {
        if self.next >= AHEAD {
            self.refill(draw);
        }
        let v = self.block[self.next];
        self.next += 1;
        v
    }

    /// A new block (one copy of the sampler's code for every place that draws, not one each).
    #[inline(never)]
    fn refill(&mut self, mut draw: impl FnMut(&mut ChaCha8Rng) -> T) {
        for v in &mut self.block {
            *v = draw(&mut self.rng);
        }
        self.next = 0;
    }
}

impl Ahead<f64> {
    /// Three standard normal draws times `sigma`, as [`gaussian3`] draws them.
    #[inline]
    fn gaussian3(&mut self, sigma: f64) -> Vector3<f64> {
        scaled3(sigma, || self.take(standard_normal))
    }
}

/// How a Student-t draw with `nu` degrees of freedom is made. For an even integer `nu` up to
/// 10 the chi-square part is a sum of `nu / 2` exponentials, `-2 ln(1 - u)` each (exact, and
/// several times faster than the general gamma sampler of [`StudentT`], which serves every
/// other `nu`).
#[derive(Debug, Clone, Copy)]
enum StudentDraw {
    /// `half = nu / 2` exponentials.
    Exponentials { half: u32, nu: f64 },
    /// The general sampler.
    Gamma(StudentT<f64>),
}

impl StudentDraw {
    fn new(nu: f64) -> Self {
        let k = nu.round();
        if (nu - k).abs() < 1e-12 && (2.0..=10.0).contains(&k) && (k as u32).is_multiple_of(2) {
            Self::Exponentials {
                half: k as u32 / 2,
                nu,
            }
        } else {
            Self::Gamma(StudentT::new(nu).expect("validated degrees of freedom"))
        }
    }

    fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Self::Exponentials { half, nu } => {
                let z = standard_normal(rng);
                let mut chi2 = 0.0;
                for _ in 0..*half {
                    let u = uniform01(rng);
                    chi2 -= 2.0 * (1.0 - u).ln();
                }
                z / (chi2 / nu).sqrt()
            }
            Self::Gamma(dist) => dist.sample(rng),
        }
    }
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
    /// The bias walks' and white noise's standard normal draws.
    rng: Ahead<f64>,
    /// The vibration's standard draws of a sample, x and y (the truncated Student-t) and z.
    vibration: Ahead<[f64; 3]>,
    vibration_t: StudentDraw,
    accel_bias: Vector3<f64>,
    gyro_bias: Vector3<f64>,
    sigma_accel_walk: f64,
    sigma_gyro_walk: f64,
    r_body: Vector3<f64>,
    accel_lpf: LowPass,
    gyro_lpf: LowPass,
    sigma_accel: f64,
    sigma_gyro: f64,
    /// Physics steps per output sample.
    decimation: u64,
    line: DelayLine<ImuReading>,
}

impl Imu {
    /// An IMU for a physics step `dt`, drawing sensor noise from `rng` and vibration from
    /// `vibration_rng`.
    pub fn new(params: ImuParams, dt: f64, rng: ChaCha8Rng, vibration_rng: ChaCha8Rng) -> Self {
        let fs = 1.0 / dt;
        Self {
            params,
            rng: Ahead::new(rng),
            vibration: Ahead::new(vibration_rng),
            vibration_t: StudentDraw::new(params.vibration_dof),
            accel_bias: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            sigma_accel_walk: params.accel_bias_walk * dt.sqrt(),
            sigma_gyro_walk: params.gyro_bias_walk * dt.sqrt(),
            r_body: Vector3::from(params.position_m),
            accel_lpf: LowPass::with_order(params.lpf_order, params.accel_lpf_hz, dt),
            gyro_lpf: LowPass::with_order(params.lpf_order, params.gyro_lpf_hz, dt),
            // A white-noise density N sampled at fs: standard deviation N * sqrt(fs), as Gazebo's
            // IMU model, RotorS and Kalibr take a datasheet's density. (Read as a one-sided
            // density, whose noise in a band B is N * sqrt(B) as the MPU-9250's 0.1 deg/s over
            // 92 Hz is, the band-limited samples would have N * sqrt(fs / 2), 1/sqrt 2 of this.)
            sigma_accel: params.accel_noise_density * fs.sqrt(),
            sigma_gyro: params.gyro_noise_density * fs.sqrt(),
            decimation: decimation(fs, params.rate_hz),
            line: DelayLine::new(ticks(params.latency_s, dt)),
        }
    }

    /// Sense the state at the end of physics step `tick`; `thrust_ratio` is the total rotor
    /// thrust over the hover thrust (it scales the vibration).
    ///
    /// Chain: true specific force at the IMU (lever arm) and true rate, plus bias (random walk)
    /// and white noise at the physics rate -> saturation at the range -> on-board low-pass ->
    /// decimation to the output rate, where airframe vibration is added (heavy-tailed on x/y,
    /// as on real Crazyflies) and the range applies again -> latency.
    pub fn sense(&mut self, tick: u64, s: &TrueState, thrust_ratio: f64) {
        let a_range = self.params.accel_range_mps2;
        let g_range = self.params.gyro_range_radps;
        if self.sigma_accel_walk > 0.0 {
            self.accel_bias += self.rng.gaussian3(self.sigma_accel_walk);
        }
        if self.sigma_gyro_walk > 0.0 {
            self.gyro_bias += self.rng.gaussian3(self.sigma_gyro_walk);
        }
        let f = specific_force_at(s, &self.r_body)
            + self.accel_bias
            + self.rng.gaussian3(self.sigma_accel);
        let w = s.omega_body + self.gyro_bias + self.rng.gaussian3(self.sigma_gyro);
        let f = f.map(|x| x.clamp(-a_range, a_range));
        let w = w.map(|x| x.clamp(-g_range, g_range));
        let f = self.accel_lpf.apply(f);
        let w = self.gyro_lpf.apply(w);
        if tick.is_multiple_of(self.decimation) {
            let k = thrust_ratio.max(0.0);
            let p = &self.params;
            let vib = if p.vibration_xy_mps2 > 0.0 || p.vibration_z_mps2 > 0.0 {
                let t = &self.vibration_t;
                let [vx, vy, vz] = self.vibration.take(|r| {
                    // Truncated by rejection (validated: the bound is at least one scale, so
                    // more than half of the draws are kept for any degrees of freedom above 2).
                    let bound = p.vibration_max_mps2 / p.vibration_xy_mps2.max(1e-12);
                    let mut draw = || loop {
                        let v = t.sample(r);
                        if v.abs() <= bound {
                            break v;
                        }
                    };
                    let vx = draw();
                    let vy = draw();
                    [vx, vy, standard_normal(r)]
                });
                Vector3::new(
                    p.vibration_xy_mps2 * vx,
                    p.vibration_xy_mps2 * vy,
                    p.vibration_z_mps2 * vz,
                ) * k
            } else {
                Vector3::zeros()
            };
            self.line.push(
                tick,
                ImuReading {
                    t: s.t,
                    accel_body: (f + vib).map(|x| x.clamp(-a_range, a_range)),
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
    /// Physics steps per sample.
    decimation: u64,
    line: DelayLine<MocapReading>,
}

impl Mocap {
    /// A mocap system for physics step `dt`, drawing noise from `rng`.
    pub fn new(params: MocapParams, dt: f64, rng: ChaCha8Rng) -> Self {
        Self {
            params,
            rng,
            decimation: decimation(1.0 / dt, params.rate_hz),
            line: DelayLine::new(ticks(params.latency_s, dt)),
        }
    }

    /// Sense the state at the end of physics step `tick`.
    pub fn sense(&mut self, tick: u64, s: &TrueState) {
        if !tick.is_multiple_of(self.decimation) {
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

    pub(super) fn rest() -> TrueState {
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

#[cfg(test)]
mod imu_tests {
    use super::*;
    use crate::rng::{Stream, stream};

    fn quiet(rate_hz: f64) -> ImuParams {
        ImuParams {
            rate_hz,
            latency_s: 0.0,
            position_m: [0.0; 3],
            accel_noise_density: 0.0,
            gyro_noise_density: 0.0,
            accel_range_mps2: 160.0,
            gyro_range_radps: 35.0,
            accel_lpf_hz: 0.0,
            gyro_lpf_hz: 0.0,
            lpf_order: 1,
            accel_bias_walk: 0.0,
            gyro_bias_walk: 0.0,
            vibration_xy_mps2: 0.0,
            vibration_z_mps2: 0.0,
            vibration_dof: 4.0,
            vibration_max_mps2: f64::INFINITY,
        }
    }

    fn imu(p: ImuParams, seed: u64) -> Imu {
        Imu::new(
            p,
            1e-3,
            stream(seed, Stream::Imu),
            stream(seed, Stream::Vibration),
        )
    }

    fn state(t: f64) -> TrueState {
        TrueState {
            t,
            ..super::tests::rest()
        }
    }

    fn collect(imu: &mut Imu, n: u64, s: impl Fn(u64) -> TrueState) -> Vec<(u64, ImuReading)> {
        let mut out = Vec::new();
        for k in 0..n {
            imu.sense(k, &s(k), 1.0);
            while let Some(r) = imu.deliver(k) {
                out.push((k, r));
            }
        }
        out
    }

    fn std(x: &[f64]) -> f64 {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn at_rest_it_reads_plus_g_within_noise() {
        let mut p = quiet(1000.0);
        p.accel_noise_density = 2.94e-3;
        let mut m = imu(p, 1);
        let out = collect(&mut m, 2000, |k| state(k as f64 * 1e-3));
        let mean = out.iter().map(|(_, r)| r.accel_body).sum::<Vector3<f64>>() / out.len() as f64;
        let sigma_mean = 2.94e-3 * 1000f64.sqrt() / (out.len() as f64).sqrt();
        assert!(
            (mean - Vector3::new(0.0, 0.0, GRAVITY)).norm() < 5.0 * sigma_mean,
            "mean {mean:?}"
        );
    }

    #[test]
    fn white_noise_std_matches_density_and_bandwidth() {
        let nd = 2.94e-3;
        let mut p = quiet(1000.0);
        p.accel_noise_density = nd;
        let out = collect(&mut imu(p, 2), 100_000, |k| state(k as f64 * 1e-3));
        let x: Vec<f64> = out.iter().map(|(_, r)| r.accel_body.x).collect();
        let expected = nd * 1000f64.sqrt();
        assert!(
            (std(&x) / expected - 1.0).abs() < 0.02,
            "std {} vs {expected}",
            std(&x)
        );
        // Through the first-order low-pass the std shrinks to sigma * sqrt(a / (2 - a)),
        // a = 1 - exp(-2 pi fc dt): about sqrt(pi fc / fs) for fc << fs.
        p.accel_lpf_hz = 30.0;
        let out = collect(&mut imu(p, 3), 100_000, |k| state(k as f64 * 1e-3));
        let x: Vec<f64> = out.iter().map(|(_, r)| r.accel_body.x).collect();
        let a = 1.0 - (-std::f64::consts::TAU * 30.0 * 1e-3).exp();
        let filtered = expected * (a / (2.0 - a)).sqrt();
        assert!(
            (std(&x) / filtered - 1.0).abs() < 0.05,
            "std {} vs {filtered}",
            std(&x)
        );
    }

    #[test]
    fn bias_walks_spread_as_their_density_says() {
        // Gyro bias walk alone: the reading is the true rate (zero) plus the bias.
        let density = 3e-5;
        let mut p = quiet(1000.0);
        p.gyro_bias_walk = density;
        let finals: Vec<f64> = (0..400)
            .map(|seed| {
                let out = collect(&mut imu(p, 100 + seed), 2000, |k| state(k as f64 * 1e-3));
                out.last().unwrap().1.gyro_body.x
            })
            .collect();
        // 2000 steps of 1 ms by the end: variance density^2 * 2 s (std within 12 %, 3.4 times
        // the 3.5 % standard error of a std of 400 draws).
        let expected = density * 2f64.sqrt();
        assert!(
            (std(&finals) / expected - 1.0).abs() < 0.12,
            "std {} vs {expected}",
            std(&finals)
        );
    }

    #[test]
    fn saturation_clips_at_the_range() {
        let p = quiet(1000.0);
        let mut m = imu(p, 4);
        let out = collect(&mut m, 10, |k| {
            let mut s = state(k as f64 * 1e-3);
            s.accel_world = Vector3::new(1000.0, -500.0, 0.0);
            s.omega_body = Vector3::new(0.0, 50.0, -1.0);
            s
        });
        let r = out.last().unwrap().1;
        assert_eq!(r.accel_body.x, 160.0);
        assert_eq!(r.accel_body.y, -160.0);
        assert_eq!(r.gyro_body.y, 35.0);
        assert_eq!(r.gyro_body.z, -1.0);
    }

    #[test]
    fn latency_shifts_samples_by_exactly_the_delay() {
        let mut p = quiet(500.0);
        p.accel_noise_density = 1e-2;
        let a = collect(&mut imu(p, 5), 1000, |k| state(k as f64 * 1e-3));
        p.latency_s = 0.013;
        let b = collect(&mut imu(p, 5), 1000, |k| state(k as f64 * 1e-3));
        // Samples are taken every 2 ticks; the six taken in the last 13 ticks are still in flight.
        assert_eq!(a.len() - b.len(), 6);
        for ((ka, ra), (kb, rb)) in a.iter().zip(&b) {
            assert_eq!(kb - ka, 13);
            assert_eq!(ra, rb, "same samples, only later");
        }
    }

    #[test]
    fn vibration_is_heavier_on_xy_and_scales_with_thrust() {
        let mut p = quiet(100.0);
        p.vibration_xy_mps2 = 2.0;
        p.vibration_z_mps2 = 0.4;
        let run = |p: ImuParams, ratio: f64| {
            let mut m = imu(p, 6);
            let mut xs = Vec::new();
            let mut zs = Vec::new();
            for k in 0..200_000u64 {
                m.sense(k, &state(k as f64 * 1e-3), ratio);
                while let Some(r) = m.deliver(k) {
                    xs.push(r.accel_body.x);
                    zs.push(r.accel_body.z - GRAVITY);
                }
            }
            (xs, zs)
        };
        let (x1, z1) = run(p, 1.0);
        let (x2, _) = run(p, 2.0);
        // Unbounded: some draws beyond 10 scales (the t(4) tail, P = 5.6e-4 per sample: about
        // 110 of these 200 000).
        assert!(x1.iter().any(|x| x.abs() > 20.0));
        p.vibration_max_mps2 = 10.0;
        let (xb, _) = run(p, 1.0);
        let (xb2, _) = run(p, 2.0);
        let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(
            max(&xb) <= 10.0 + 1e-9 && max(&xb) > 9.0,
            "bounded at 10: {}",
            max(&xb)
        );
        assert!(
            max(&xb2) <= 20.0 + 1e-9 && max(&xb2) > 18.0,
            "bound grows with thrust"
        );
        assert!(std(&x1) > 3.0 * std(&z1));
        assert!((std(&x2) / std(&x1) - 2.0).abs() < 1e-9);
        // Student-t with 4 degrees of freedom: std = scale * sqrt(2).
        assert!(
            (std(&x1) / (2.0 * 2f64.sqrt()) - 1.0).abs() < 0.1,
            "std {}",
            std(&x1)
        );
        let kurtosis = |v: &[f64]| {
            let s = std(v);
            v.iter().map(|x| (x / s).powi(4)).sum::<f64>() / v.len() as f64
        };
        assert!(
            kurtosis(&x1) > 4.5 && kurtosis(&z1) < 3.3,
            "x/y spiky, z Gaussian"
        );
    }
}
