//! The fault detector's settings (`[controller.fault]` of a vehicle file) and their checks.

use serde::Deserialize;

/// Parameters of the rotor fault detector (`[controller.fault]` of a vehicle file).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Window over which the residual torque is averaged (s).
    pub window_s: f64,
    /// Smallest fraction of a rotor's signature (the torque its stopping leaves missing: its
    /// thrust's, less its spin's in a tumble; at hover, its thrust's) found missing that
    /// counts (0..1].
    pub min_loss: f64,
    /// Largest angle between the residual and the rotor's signature (degrees).
    pub max_angle_deg: f64,
    /// How long one rotor must explain the residual without a break (s).
    pub persistence_s: f64,
    /// How long the named rotor must go on explaining the residual, from the start of its
    /// persistence, before the flight computer responds (s): longer than a propeller can be
    /// stalled by a touch and spin up again. A fault that stops before is withdrawn. (Where no
    /// touch can have stalled it, `quiet` answers sooner.)
    pub respond_after_s: f64,
    /// Whether the flight computer responds to a fault: the lost rotor and yaw given up, the
    /// other three hold the thrust axis, and the vehicle descends (false: detection only).
    pub respond: bool,
    /// Descent speed it asks for after a fault (m/s).
    pub descent_mps: f64,
    /// Gain of its vertical speed loop (1/s).
    pub descent_gain_per_s: f64,
    /// The faster path where no touch can have stalled the rotor (absent: none).
    #[serde(default)]
    pub quiet: Option<QuietConfig>,
    /// The faster declaration where no motor is driving a stalled propeller back (absent:
    /// none).
    #[serde(default)]
    pub reaction: Option<ReactionConfig>,
    /// The response's attitude control on the two rotors beside the lost one, about the
    /// airframe's spin ([`crate::spin`]; absent: the rate loop on the three rotors left).
    #[serde(default)]
    pub spin: Option<SpinConfig>,
}

/// The response's reduced-attitude LQR (`[controller.fault.spin]`): Bryson's rule, each state
/// and the input weighted by one over the square of the largest value it should take.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpinConfig {
    /// Largest roll/pitch rate to allow (rad/s).
    pub max_rate_radps: f64,
    /// Largest tilt of the thrust axis from the vertical to allow (degrees).
    pub max_tilt_deg: f64,
    /// Largest thrust difference between the two rotors to ask for (N).
    pub max_thrust_difference_n: f64,
    /// Largest thrust to ask of the rotor opposite the lost one (N; absent: it stays
    /// stopped). It alone gives torque about the axis the two others cannot reach, one way
    /// only: a second input of the LQR, weighted by this limit, used where that gain asks it
    /// for thrust.
    #[serde(default)]
    pub max_opposite_thrust_n: Option<f64>,
}

/// The fault detector's path for a blade gone (`[controller.fault.reaction]`). A motor drives
/// a stalled propeller back to speed, and yaws the airframe against the propeller's spin as
/// it does; a blade gone leaves it nothing to drive. A rotor that explains the residual with
/// a loss near the whole of its signature, and whose motor's reaction the gyro does not feel
/// about yaw, is declared after `persistence_s`. The declaration is confirmed as any other,
/// after `respond_after_s` (or on the quiet path), or with `confirm` as soon as its rotor has
/// shown no reaction that long and no more thrust is missing on body z than that rotor's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionConfig {
    /// How long the rotor must explain the residual, with no reaction felt, before it is
    /// declared (s; at most the detector's `persistence_s`).
    pub persistence_s: f64,
    /// Smallest loss of its signature that counts on this path, on the mean over the streak
    /// (at least the detector's `min_loss`, which each step of the streak reaches, at most 1):
    /// a stalled propeller this short drives its motor's reaction hardest.
    pub min_loss: f64,
    /// Whether a pending declaration is confirmed once its rotor has shown no reaction for
    /// `persistence_s`, where the body-z specific force over those steps falls short by no more
    /// than the rotor's whole thrust (its mean over them; `MAX_LOSS` of it, for the model's
    /// errors): the flight computer responds without waiting out a touch's stall
    /// (needs the quiet path's accelerometer record; default false).
    #[serde(default)]
    pub confirm: bool,
}

/// The fault detector's path where the accelerometer felt no touch (`[controller.fault.quiet]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuietConfig {
    /// How long one rotor must explain the residual, with no touch felt, before the fault is
    /// declared and the flight computer responds (s; at most `persistence_s`).
    pub persistence_s: f64,
    /// Window of the touch test, over which the body-xy specific force is averaged (s): at
    /// least as long as a rotor contact and as the motors' time constant, so that a touch's
    /// whole impulse falls in one window.
    pub touch_window_s: f64,
    /// How long before the rotor first explained the residual no touch may have been felt
    /// (s; at least `respond_after_s`, the longest shortfall of one touch).
    pub horizon_s: f64,
    /// Largest mean body-xy specific force from the start of the residual's window at the
    /// rotor's first step to the answer (m/s²): more is a contact beginning, whose torque and
    /// push can look like a lost rotor before its impulse has grown.
    pub contact_mps2: f64,
}

/// A field's check: `Err((field, "expected ..., got v"))` unless `ok`.
fn check(
    field: &'static str,
    ok: bool,
    expected: String,
    v: f64,
) -> Result<(), (&'static str, String)> {
    if ok {
        Ok(())
    } else {
        Err((field, format!("expected {expected}, got {v}")))
    }
}

/// The same check of several fields: each `ok(v)`, else `expected`.
fn check_each(
    fields: &[(&'static str, f64)],
    ok: fn(f64) -> bool,
    expected: &str,
) -> Result<(), (&'static str, String)> {
    fields
        .iter()
        .try_for_each(|&(field, v)| check(field, ok(v), expected.into(), v))
}

impl FaultConfig {
    /// Check the fields against the loop that runs the detector (`rate_hz`, the rate loop's
    /// rate): `(field, message)` of the first bad one.
    pub fn validate(&self, rate_hz: f64) -> Result<(), (&'static str, String)> {
        let step = 1.0 / rate_hz;
        // The window differences the gyro between its first and last samples: it needs one
        // rate step between two samples, and a rotor fault shows in tens of ms (longer windows
        // only hold memory and time).
        let w = self.window_s;
        check(
            "window_s",
            w.is_finite() && w >= step - 1e-12 && w <= 1.0,
            format!(
                "a window of at least one rate-loop step ({step} s at {rate_hz} Hz) and at most 1 s"
            ),
            w,
        )?;
        check(
            "min_loss",
            self.min_loss > 0.0 && self.min_loss <= 1.0,
            "a fraction of the rotor's thrust, 0 < min_loss <= 1".into(),
            self.min_loss,
        )?;
        check(
            "max_angle_deg",
            self.max_angle_deg > 0.0 && self.max_angle_deg <= 90.0,
            "0 < angle <= 90 degrees (neighbouring arms are 90 degrees apart)".into(),
            self.max_angle_deg,
        )?;
        check_each(
            &[
                ("persistence_s", self.persistence_s),
                ("respond_after_s", self.respond_after_s),
                ("descent_mps", self.descent_mps),
            ],
            |v| v.is_finite() && v >= 0.0,
            "a finite number >= 0",
        )?;
        let g = self.descent_gain_per_s;
        check(
            "descent_gain_per_s",
            g.is_finite() && g > 0.0,
            "a finite gain > 0 (1/s)".into(),
            g,
        )?;
        self.validate_paths(step)
    }

    /// The checks of the faster paths (`[reaction]`, `[quiet]`) and of the response's
    /// `[spin]`, the rate loop's step `step` (s).
    fn validate_paths(&self, step: f64) -> Result<(), (&'static str, String)> {
        // The faster paths' persistences are the slow one's at most.
        let within_persistence = |field: &'static str, v: f64| {
            check(
                field,
                v >= 0.0 && v <= self.persistence_s,
                format!(
                    "a persistence >= 0 and at most persistence_s ({} s)",
                    self.persistence_s
                ),
                v,
            )
        };
        if let Some(r) = self.reaction {
            within_persistence("reaction.persistence_s", r.persistence_s)?;
            check(
                "reaction.min_loss",
                r.min_loss >= self.min_loss && r.min_loss <= 1.0,
                format!("a fraction from min_loss ({}) to 1", self.min_loss),
                r.min_loss,
            )?;
            if r.confirm && self.quiet.is_none() {
                return Err((
                    "reaction.confirm",
                    "expected false without [controller.fault.quiet]: the confirmation compares \
                     the thrust's shortfall on body z from the quiet path's accelerometer record"
                        .into(),
                ));
            }
        }
        if let Some(sp) = self.spin {
            check_each(
                &[
                    ("spin.max_rate_radps", sp.max_rate_radps),
                    ("spin.max_tilt_deg", sp.max_tilt_deg),
                    ("spin.max_thrust_difference_n", sp.max_thrust_difference_n),
                ],
                // Bryson's rule squares their inverses: far outside this the weights overflow
                // and the gain is NaN.
                |v| v.is_finite() && (1e-6..=1e6).contains(&v),
                "a finite number from 1e-6 to 1e6",
            )?;
            if let Some(f) = sp.max_opposite_thrust_n {
                check(
                    "spin.max_opposite_thrust_n",
                    f.is_finite() && (1e-6..=1e6).contains(&f),
                    "a finite thrust from 1e-6 to 1e6 N".into(),
                    f,
                )?;
            }
        }
        if let Some(q) = self.quiet {
            within_persistence("quiet.persistence_s", q.persistence_s)?;
            check(
                "quiet.touch_window_s",
                q.touch_window_s.is_finite()
                    && q.touch_window_s >= step - 1e-12
                    && q.touch_window_s <= 1.0,
                format!("a window of at least one rate-loop step ({step} s) and at most 1 s"),
                q.touch_window_s,
            )?;
            check(
                "quiet.contact_mps2",
                q.contact_mps2 > 0.0 && q.contact_mps2.is_finite(),
                "a finite specific force > 0 (m/s^2)".into(),
                q.contact_mps2,
            )?;
            check(
                "quiet.horizon_s",
                q.horizon_s.is_finite()
                    && q.horizon_s >= self.respond_after_s
                    && q.horizon_s <= 60.0,
                format!(
                    "a horizon of at least respond_after_s ({} s) and at most 60 s",
                    self.respond_after_s
                ),
                q.horizon_s,
            )?;
        }
        Ok(())
    }
}
