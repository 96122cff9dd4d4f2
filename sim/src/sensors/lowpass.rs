//! The IMU's on-board low-pass filters: one pole, or the Crazyflie firmware's two-pole
//! Butterworth.
//!
//! The firmware (`filter.c`, `lpf2p`; the PX4 `LowPassFilter2p` design) filters each axis of the
//! gyro at 80 Hz and of the accelerometer at 30 Hz, at the 1 kHz sensor rate, through a
//! second-order Butterworth section discretized by the bilinear transform with the cut-off
//! prewarped: `ω = tan(π fc / fs)`, `c = 1 + √2 ω + ω²`, `b0 = ω² / c`, `b1 = 2 b0`, `b2 = b0`,
//! `a1 = 2 (ω² - 1) / c`, `a2 = (1 - √2 ω + ω²) / c`, in direct form II. Its delay at low
//! frequencies is `√2 / (2π fc)`: 7.5 ms at 30 Hz and 2.8 ms at 80 Hz, as the calibration
//! notes give them; a one-pole filter at the same cut-off delays by `1 / (2π fc)` and rolls off
//! half as steeply. Both start at their first input held (no start-up transient: the firmware
//! starts from zero at boot, long before a flight).

use nalgebra::Vector3;

/// A low-pass filter per axis, with its state: `None` until its first input.
#[derive(Debug, Clone)]
pub enum LowPass {
    /// One pole: the last output.
    OnePole { alpha: f64, y: Option<Vector3<f64>> },
    /// Two poles: the two delay elements, newest first.
    TwoPole {
        b0: f64,
        a1: f64,
        a2: f64,
        d: Option<[Vector3<f64>; 2]>,
    },
    /// No cut-off: the input passes.
    Through,
}

impl LowPass {
    /// A one-pole filter with cut-off `fc_hz` at step `dt`, discretized exactly (the step
    /// response of `1 / (1 + s / (2π fc))` at the samples); `fc_hz = 0` passes the input
    /// through.
    pub fn new(fc_hz: f64, dt: f64) -> Self {
        let alpha = if fc_hz > 0.0 {
            1.0 - (-std::f64::consts::TAU * fc_hz * dt).exp()
        } else {
            1.0
        };
        Self::OnePole { alpha, y: None }
    }

    /// A filter of `order` 1 ([`LowPass::new`]) or 2 (the two-pole Butterworth of the module
    /// doc) with cut-off `fc_hz` at step `dt`; `fc_hz = 0` passes the input through. A two-pole
    /// cut-off must lie below half the sample rate (the vehicle file's checks hold it there).
    pub fn with_order(order: u8, fc_hz: f64, dt: f64) -> Self {
        if order != 2 {
            return Self::new(fc_hz, dt);
        }
        if fc_hz <= 0.0 {
            return Self::Through;
        }
        let w = (std::f64::consts::PI * fc_hz * dt).tan();
        let r2 = std::f64::consts::SQRT_2;
        let c = 1.0 + r2 * w + w * w;
        Self::TwoPole {
            b0: w * w / c,
            a1: 2.0 * (w * w - 1.0) / c,
            a2: (1.0 - r2 * w + w * w) / c,
            d: None,
        }
    }

    /// Filter one sample.
    pub fn apply(&mut self, x: Vector3<f64>) -> Vector3<f64> {
        match self {
            Self::OnePole { alpha, y } => {
                let out = match *y {
                    None => x,
                    Some(y) => y + *alpha * (x - y),
                };
                *y = Some(out);
                out
            }
            Self::TwoPole { b0, a1, a2, d } => {
                let (b0, a1, a2) = (*b0, *a1, *a2);
                // Held at the first input: the delay elements of a constant input's steady
                // state (the firmware's `lpf2pReset`).
                let [d1, d2] = *d.get_or_insert_with(|| {
                    let h = x / (4.0 * b0);
                    [h, h]
                });
                // As the firmware: a non-finite value does not stay in the filter.
                let d0 =
                    (x - d1 * a1 - d2 * a2).zip_map(&x, |d, xi| if d.is_finite() { d } else { xi });
                *d = Some([d0, d1]);
                (d0 + 2.0 * d1 + d2) * b0
            }
            Self::Through => x,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, SQRT_2, TAU};

    const DT: f64 = 1e-3;

    /// The steady lag of the output behind a unit ramp (s): the filter's delay at low
    /// frequencies.
    fn ramp_lag(mut f: LowPass) -> f64 {
        let mut lag = 0.0;
        for k in 0..5000 {
            let t = k as f64 * DT;
            lag = t - f.apply(Vector3::repeat(t)).x;
        }
        lag
    }

    /// The steady amplitude of the output for a unit sine at `hz` (a whole number of periods
    /// in 10 000 samples), from its projections on the sine and the cosine.
    fn gain(mut f: LowPass, hz: f64) -> f64 {
        let (mut s, mut c) = (0.0, 0.0);
        for k in 0..20_000 {
            let phase = TAU * hz * k as f64 * DT;
            let y = f.apply(Vector3::repeat(phase.sin())).x;
            if k >= 10_000 {
                s += y * phase.sin();
                c += y * phase.cos();
            }
        }
        2.0 * s.hypot(c) / 10_000.0
    }

    #[test]
    fn two_poles_delay_as_the_firmware_filters_do() {
        for (fc, calibration) in [(30.0, 7.5e-3), (80.0, 2.8e-3)] {
            // The analog Butterworth's sqrt 2 / (2 pi fc) at its prewarped cut-off
            // tan(pi fc dt) / (pi dt): the calibration's 7.5 ms (accelerometer, 30 Hz) and
            // 2.8 ms (gyro, 80 Hz) at the 1 kHz sensor rate, less 0.3 % and 2 % of warp.
            let expected = SQRT_2 * DT / (2.0 * (PI * fc * DT).tan());
            let lag = ramp_lag(LowPass::with_order(2, fc, DT));
            assert!(
                (lag / expected - 1.0).abs() < 1e-3,
                "{fc} Hz: lag {lag} vs {expected}"
            );
            assert!(
                (lag / calibration - 1.0).abs() < 0.025,
                "{fc} Hz: lag {lag}"
            );
        }
        // One pole: 1 / (2 pi fc) less the half step its exact discretization leads by.
        let lag = ramp_lag(LowPass::new(30.0, DT));
        let expected = 1.0 / (TAU * 30.0) - DT / 2.0;
        assert!(
            (lag / expected - 1.0).abs() < 0.01,
            "lag {lag} vs {expected}"
        );
    }

    #[test]
    fn two_poles_have_the_butterworth_response_at_the_prewarped_frequencies() {
        let fc = 30.0;
        // |H| = 1 / sqrt(1 + (tan(pi f dt) / tan(pi fc dt))^4): -3 dB at the cut-off, then
        // 40 dB per decade (one pole: 20).
        for f in [3.0, 30.0, 100.0, 300.0] {
            let r = (PI * f * DT).tan() / (PI * fc * DT).tan();
            let expected = 1.0 / (1.0 + r.powi(4)).sqrt();
            let g = gain(LowPass::with_order(2, fc, DT), f);
            assert!(
                (g / expected - 1.0).abs() < 1e-3,
                "{f} Hz: {g} vs {expected}"
            );
        }
        let one = gain(LowPass::new(fc, DT), 300.0);
        assert!(one > 0.1, "one pole at 10 fc: {one}");
    }

    #[test]
    fn a_held_input_passes_unchanged_and_no_cut_off_passes_everything() {
        let x = Vector3::new(0.3, -9.81, 17.0);
        for order in [1, 2] {
            let mut f = LowPass::with_order(order, 30.0, DT);
            for _ in 0..100 {
                let y = f.apply(x);
                assert!((y - x).norm() < 1e-12, "order {order}: {y:?}");
            }
            let mut through = LowPass::with_order(order, 0.0, DT);
            through.apply(x);
            assert_eq!(through.apply(-x), -x, "order {order}");
        }
    }

    #[test]
    fn a_non_finite_input_does_not_stay_in_the_two_pole_filter() {
        let mut f = LowPass::with_order(2, 30.0, DT);
        f.apply(Vector3::zeros());
        assert!(f.apply(Vector3::new(f64::NAN, 0.0, 0.0)).x.is_nan());
        let after: Vec<f64> = (0..3).map(|_| f.apply(Vector3::repeat(1.0)).x).collect();
        // Out of the delay elements two samples later, as in the firmware.
        assert!(
            after[..2].iter().all(|y| y.is_nan()) && after[2].is_finite(),
            "{after:?}"
        );
        for _ in 0..200 {
            f.apply(Vector3::repeat(1.0));
        }
        assert!((f.apply(Vector3::repeat(1.0)).x - 1.0).abs() < 1e-6);
    }
}
