//! The run's step: its duration and physics rate against the vehicle's loop rates and its
//! contact layer.

use std::path::Path;

use fcr_sim::params::MIN_RATE_HZ;

use super::{FieldError, ScenarioToml, finite_pos};
use crate::config::vehicle_file::Vehicle;
use crate::error::InputError;

/// The highest physics rate a scenario may ask for (Hz).
pub const MAX_PHYSICS_HZ: f64 = 100_000.0;

/// The rates `physics_hz / n` just above and below `rate`, for error messages.
fn nearest_divisors(physics_hz: f64, rate: f64) -> String {
    let n = if rate.is_finite() && rate > 0.0 {
        (physics_hz / rate).max(1.0)
    } else {
        1.0
    };
    let (lo, hi) = (n.floor().max(1.0), n.ceil().max(1.0));
    let mut v = vec![physics_hz / lo];
    if hi != lo {
        v.push(physics_hz / hi);
    }
    v.iter()
        .map(|r| format!("{} Hz", (r * 1e3).round() / 1e3))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// The least common multiple of `rates` (Hz), when they are whole numbers and it is at most
/// the largest physics rate allowed.
fn common_physics_rate(rates: impl IntoIterator<Item = f64>) -> Option<u64> {
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let mut lcm = 1u64;
    for r in rates {
        if !(r.is_finite() && r >= 1.0 && r.fract() == 0.0 && r <= MAX_PHYSICS_HZ) {
            return None;
        }
        let r = r as u64;
        lcm = (lcm / gcd(lcm, r)).checked_mul(r)?;
        if lcm as f64 > MAX_PHYSICS_HZ {
            return None;
        }
    }
    Some(lcm)
}

/// The run's duration and physics rate, which every loop rate of the vehicle must divide.
pub(super) fn check_run(
    err: &FieldError,
    path: &Path,
    t: &ScenarioToml,
    vehicle: &Vehicle,
) -> Result<(), InputError> {
    finite_pos(err, "duration_s", t.duration_s)?;
    if t.duration_s > 86_400.0 {
        return Err(err(
            "duration_s",
            format!("expected at most 86400 s, got {}", t.duration_s),
        ));
    }
    if !(t.physics_hz.is_finite() && (50.0..=MAX_PHYSICS_HZ).contains(&t.physics_hz)) {
        return Err(err(
            "physics_hz",
            format!(
                "expected 50 <= rate <= {MAX_PHYSICS_HZ} Hz, got {}",
                t.physics_hz
            ),
        ));
    }
    if t.duration_s < 1.0 / t.physics_hz {
        return Err(err(
            "duration_s",
            format!(
                "expected at least one physics step ({} s at {} Hz), got {}",
                1.0 / t.physics_hz,
                t.physics_hz,
                t.duration_s
            ),
        ));
    }
    check_contact_layer(path, t.physics_hz, vehicle)?;
    let rates = vehicle.rates();
    for &(field, rate) in &rates {
        if rate.is_nan() || rate < MIN_RATE_HZ {
            return Err(vehicle.error(
                field,
                format!("expected a rate of at least {MIN_RATE_HZ} Hz, got {rate:?}"),
            ));
        }
        let ratio = t.physics_hz / rate;
        if rate > t.physics_hz || (ratio - ratio.round()).abs() > 1e-9 {
            // The scenario's physics_hz may be what to change: the rates every loop divides.
            let physics = common_physics_rate(rates.iter().map(|r| r.1)).map_or(String::new(), |l| {
                // The allowed physics rates start at 50 Hz.
                let from = match l * 50u64.div_ceil(l) {
                    f if f == l => String::new(),
                    f => format!(", from {f} Hz"),
                };
                format!("; or a physics_hz in the scenario that every rate of the vehicle file divides: a multiple of {l} Hz{from}")
            });
            return Err(vehicle.error(
                field,
                format!(
                    "{rate} Hz does not divide the physics rate {} Hz of scenario {}; expected {} Hz divided by a whole number (nearest: {}){physics}",
                    t.physics_hz,
                    path.display(),
                    t.physics_hz,
                    nearest_divisors(t.physics_hz, rate)
                ),
            ));
        }
    }
    Ok(())
}

/// The contact layer must be resolved by the physics step: its fastest period,
/// `2π / ω` ([`fcr_sim::vehicle::contact_layer_omega`]), at least `2π` steps (`ω dt <= 1`,
/// half the explicit step's stability limit of 2: the estimate leaves out the layer's damping,
/// which stiffens it further while it is compressed). A stiffer layer would not fail gently:
/// its runs diverge.
fn check_contact_layer(path: &Path, physics_hz: f64, vehicle: &Vehicle) -> Result<(), InputError> {
    let omega = fcr_sim::vehicle::contact_layer_omega(&vehicle.params);
    if omega <= physics_hz {
        return Ok(());
    }
    let c = &vehicle.params.contact;
    let k_max = c.stiffness * (physics_hz / omega).powi(2);
    let unit = if c.exponent == 1.0 {
        "N/m".to_string()
    } else {
        format!("N/m^{}", c.exponent)
    };
    // Four decimals, or scientific notation for the very large and the very small.
    let num = |x: f64| {
        if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) {
            format!("{x:.3e}")
        } else {
            format!("{x:.4}")
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string()
        }
    };
    let rate = if omega <= MAX_PHYSICS_HZ {
        format!("or a physics_hz of at least {} Hz", omega.ceil())
    } else {
        format!("which no physics_hz resolves (at most {MAX_PHYSICS_HZ} Hz)")
    };
    Err(vehicle.error(
        "contact.stiffness",
        format!(
            "expected a layer the physics step resolves: at most {} {unit} at physics_hz = {physics_hz} Hz of scenario {} (the layer's fastest period, at its lightest contact, must span 2π steps; here {} steps), got {}; soften it, {rate}",
            num(k_max),
            path.display(),
            num(std::f64::consts::TAU * physics_hz / omega),
            num(c.stiffness),
        ),
    ))
}
