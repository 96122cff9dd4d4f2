//! The scenario file's TOML schema: its tables as serde reads them, with their defaults.

use fcr_sim::params::Material;
use serde::Deserialize;

use crate::config::monte_carlo::MonteCarloToml;
use crate::config::obstacle::ObstacleToml;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ScenarioToml {
    pub(super) name: Option<String>,
    #[serde(default)]
    pub(super) description: String,
    pub(super) vehicle: String,
    #[serde(default)]
    pub(super) seed: u64,
    pub(super) duration_s: f64,
    #[serde(default = "default_physics_hz")]
    pub(super) physics_hz: f64,
    pub(super) start: StartToml,
    pub(super) mission: MissionToml,
    pub(super) ground: Option<MaterialToml>,
    #[serde(default)]
    pub(super) obstacles: Vec<ObstacleToml>,
    pub(super) wind: Option<WindToml>,
    pub(super) detector: Option<String>,
    #[serde(default)]
    pub(super) detector_data: DetectorData,
    #[serde(default = "default_true")]
    pub(super) recovery: bool,
    #[serde(default)]
    pub(super) fault_oracle: bool,
    #[serde(default)]
    pub(super) fault_oracle_delay_s: f64,
    pub(super) monte_carlo: Option<MonteCarloToml>,
    pub(super) motor_failure: Option<MotorFailureToml>,
    pub(super) damage: Option<DamageToml>,
}

/// A scenario's `[damage]`: the vehicle file's propeller damage, field by field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct DamageToml {
    pub(super) enabled: Option<bool>,
    pub(super) break_normal_speed_mps: Option<f64>,
    pub(super) broken_thrust_fraction: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MotorFailureToml {
    pub(super) rotor: i64,
    pub(super) at_s: f64,
    #[serde(default)]
    pub(super) thrust_fraction: f64,
}

impl DamageToml {
    /// Set the fields it gives on the vehicle file's damage.
    pub(super) fn apply(&self, v: &mut fcr_sim::params::DamageParams) {
        v.enabled = self.enabled.unwrap_or(v.enabled);
        v.break_normal_speed_mps = self
            .break_normal_speed_mps
            .unwrap_or(v.break_normal_speed_mps);
        v.broken_thrust_fraction = self
            .broken_thrust_fraction
            .unwrap_or(v.broken_thrust_fraction);
    }
}

pub(super) fn default_physics_hz() -> f64 {
    1000.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct StartToml {
    #[serde(deserialize_with = "fcr_sim::strict::array")]
    pub(super) position_m: [f64; 3],
    #[serde(default)]
    pub(super) yaw_deg: f64,
    #[serde(default)]
    pub(super) roll_deg: f64,
    #[serde(default)]
    pub(super) pitch_deg: f64,
    #[serde(default, deserialize_with = "fcr_sim::strict::option_array")]
    pub(super) velocity_mps: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MissionToml {
    #[serde(deserialize_with = "fcr_sim::strict::array")]
    pub(super) goal_m: [f64; 3],
    #[serde(default, deserialize_with = "fcr_sim::strict::vec_of_arrays")]
    pub(super) waypoints_m: Vec<[f64; 3]>,
    pub(super) cruise_speed_mps: f64,
    #[serde(default)]
    pub(super) initial_speed_mps: f64,
    #[serde(default = "default_accel")]
    pub(super) max_accel_mps2: f64,
    #[serde(default = "default_lead")]
    pub(super) max_lead_m: f64,
    #[serde(default = "default_tolerance")]
    pub(super) goal_tolerance_m: f64,
    #[serde(default = "default_hold")]
    pub(super) goal_hold_s: f64,
    #[serde(default = "default_true")]
    pub(super) stop_at_goal: bool,
    pub(super) yaw_deg: Option<f64>,
}

pub(super) fn default_accel() -> f64 {
    1.0
}
pub(super) fn default_lead() -> f64 {
    0.5
}
pub(super) fn default_tolerance() -> f64 {
    0.1
}
pub(super) fn default_hold() -> f64 {
    1.0
}
pub(super) fn default_true() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MaterialToml {
    #[serde(default = "default_ground_restitution")]
    pub(super) restitution: f64,
    #[serde(default = "default_ground_friction")]
    pub(super) friction: f64,
}

/// The ground's material where the scenario does not say (a hard floor).
pub(super) const GROUND: Material = Material {
    restitution: 0.5,
    friction: 0.8,
};

pub(super) fn default_ground_restitution() -> f64 {
    GROUND.restitution
}

pub(super) fn default_ground_friction() -> f64 {
    GROUND.friction
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WindToml {
    #[serde(deserialize_with = "fcr_sim::strict::array")]
    pub(super) velocity_mps: [f64; 3],
    #[serde(default)]
    pub(super) gust_std_mps: f64,
    #[serde(default = "default_gust_tau")]
    pub(super) gust_time_constant_s: f64,
}

pub(super) fn default_gust_tau() -> f64 {
    1.0
}

/// Which IMU data the detector sees.
#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub(super) enum DetectorData {
    /// The telemetry at the ground computer (the paper's 100 Hz data path).
    #[default]
    Telemetry,
    /// The on-board IMU at its full rate; detections go down the telemetry link.
    Onboard,
}
