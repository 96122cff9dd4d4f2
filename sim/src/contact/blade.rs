//! A propeller's spin as the contact model sees it: slowed by strikes, driven back by its
//! motor, broken for good.

use nalgebra::Vector3;

/// A propeller's spin as the contact model sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blade {
    /// Hub, body frame (m).
    pub hub_body: Vector3<f64>,
    /// +1 counter-clockwise about body z, -1 clockwise.
    pub spin: f64,
    /// Propeller and motor rotor inertia about the axis (kg m²).
    pub inertia: f64,
    /// Thrust coefficient `T = k_f ω²` (N per (rad/s)²).
    pub kf: f64,
    /// Motor time constant (s).
    pub tau: f64,
    /// Speed the delivered thrust implies (rad/s).
    pub omega_cmd: f64,
    /// Speed lost to strikes, recovered by the motor (rad/s, 0 to `omega_cmd`).
    pub deficit: f64,
    /// Largest torque the motor drives the propeller back with (N m): a first-order motor
    /// brings it from rest to full speed in about 2.5 time constants (Bitcraze: 0 to 25k rpm
    /// in 180 ms, 2.5 x 72 ms), `I_p ω_max / (2.5 τ)`.
    pub max_recovery_torque: f64,
    /// Share of the propeller left, and of its spinning inertia (1: intact; 0: its blade gone
    /// or its motor stopped). A broken propeller delivers this share of its thrust; what is
    /// left of it spins, strikes and recovers with this share of the inertia (assumed: the
    /// blade carries the inertia).
    pub share: f64,
}

impl Blade {
    /// Current speed (rad/s).
    pub fn omega(&self) -> f64 {
        (self.omega_cmd - self.deficit).max(0.0)
    }

    /// Thrust delivered per thrust of the unstruck propeller: `(ω / ω_cmd)²`.
    pub fn thrust_factor(&self) -> f64 {
        if self.omega_cmd > 0.0 {
            (self.omega() / self.omega_cmd).powi(2)
        } else {
            1.0
        }
    }

    /// Torque of the motor driving the propeller back to speed over a step `dt` (N m, along
    /// the spin): the first-order recovery `I_p Δω / τ`, at most the motor's; a motor with no
    /// lag (τ below the step) has it back within the step.
    pub fn recovery_torque(&self, dt: f64) -> f64 {
        (self.spinning_inertia() * self.deficit / self.tau.max(dt)).min(self.max_recovery_torque)
    }

    /// Inertia of what is left of the propeller (kg m²).
    pub fn spinning_inertia(&self) -> f64 {
        self.inertia * self.share
    }

    /// Whether a blade is left that spins fast enough to strike as a blade.
    pub fn spinning(&self) -> bool {
        self.share > 0.0 && self.omega() > BLADE_STILL_RADPS
    }

    /// Angular momentum of the propeller about body z (N m s).
    pub fn angular_momentum(&self) -> f64 {
        self.spin * self.spinning_inertia() * self.omega()
    }
}

/// Below this speed a propeller is a still disk (rad/s).
const BLADE_STILL_RADPS: f64 = 1.0;
