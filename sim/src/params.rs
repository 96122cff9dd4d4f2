//! Vehicle parameters, one TOML file per vehicle (see `vehicles/`). Every field carries its unit
//! in its name or doc; the vehicle files cite a source for every number.

use serde::Deserialize;

mod validate;

/// A parameter outside its valid range: the dotted field path and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// Dotted path of the field, e.g. `body.mass_kg`.
    pub field: String,
    /// What was expected.
    pub message: String,
}

impl ParamError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Rigid-body properties.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyParams {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Moments of inertia about the body x, y, z axes through the center of mass (kg m²).
    #[serde(deserialize_with = "crate::strict::array")]
    pub inertia_kgm2: [f64; 3],
    /// Products of inertia Ixy, Ixz, Iyz (kg m²); zero for a symmetric airframe.
    #[serde(default, deserialize_with = "crate::strict::array")]
    pub inertia_products_kgm2: [f64; 3],
    /// Half extents of the central body box, body frame (m).
    #[serde(deserialize_with = "crate::strict::array")]
    pub half_extents_m: [f64; 3],
}

/// How the rotors are protected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Protection {
    /// Bare propellers: each rotor is a thin disk that can strike obstacles.
    Exposed,
    /// A ring guard around each propeller.
    Guard,
}

/// Spin direction of a rotor seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spin {
    /// Counter-clockwise: the reaction torque on the body is clockwise (negative z).
    Ccw,
    /// Clockwise: the reaction torque on the body is counter-clockwise (positive z).
    Cw,
}

impl Spin {
    /// +1 for counter-clockwise, -1 for clockwise.
    pub fn sign(self) -> f64 {
        match self {
            Spin::Ccw => 1.0,
            Spin::Cw => -1.0,
        }
    }
}

/// Rotor layout and protection.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorParams {
    /// Hub positions in the body frame (m), four rotors.
    #[serde(deserialize_with = "crate::strict::array_of_arrays")]
    pub positions_m: [[f64; 3]; 4],
    /// Spin direction of each rotor.
    #[serde(deserialize_with = "crate::strict::array")]
    pub spin: [Spin; 4],
    /// Propeller radius (m).
    pub radius_m: f64,
    /// Exposed propellers or ring guards.
    pub protection: Protection,
    /// Thickness of the propeller disk collider (m), exposed rotors.
    #[serde(default = "default_disk_thickness")]
    pub disk_thickness_m: f64,
    /// Radius of the guard ring's center line (m), guarded rotors.
    #[serde(default)]
    pub guard_radius_m: f64,
    /// Radius of the guard ring's tube (m), guarded rotors.
    #[serde(default)]
    pub guard_tube_radius_m: f64,
    /// Height of the guard ring above the hub plane (m).
    #[serde(default)]
    pub guard_height_m: f64,
    /// Thrust per squared propeller speed, `T = k_f ω²` (N per (rad/s)²), exposed rotors: sets
    /// the blade speed that a propeller striking an obstacle has (0: not modelled).
    #[serde(default)]
    pub thrust_coefficient_n_per_radps2: f64,
    /// Moment of inertia of a propeller with the motor's rotor about its axis (kg m²),
    /// exposed rotors: the spin a strike can take out of it (0: blade strikes not modelled).
    #[serde(default)]
    pub prop_inertia_kgm2: f64,
}

impl RotorParams {
    /// Angular momentum of a spinning rotor per square root of its thrust, `I_p / sqrt(k_f)`
    /// (N m s per sqrt(N), from `T = k_f ω²`), where the propellers' spin is modelled (exposed
    /// rotors with both numbers); `None` elsewhere.
    pub fn momentum_per_sqrt_thrust(&self) -> Option<f64> {
        (self.protection == Protection::Exposed
            && self.prop_inertia_kgm2 > 0.0
            && self.thrust_coefficient_n_per_radps2 > 0.0)
            .then(|| self.prop_inertia_kgm2 / self.thrust_coefficient_n_per_radps2.sqrt())
    }
}

fn default_disk_thickness() -> f64 {
    0.004
}

/// Motor and propeller.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Minimum thrust per rotor (N).
    pub thrust_min_n: f64,
    /// Maximum thrust per rotor (N).
    pub thrust_max_n: f64,
    /// First-order time constant from commanded to delivered thrust (s).
    pub tau_s: f64,
    /// Yaw reaction torque per newton of thrust (N m / N = m).
    pub yaw_moment_per_thrust_m: f64,
    /// Delivered thrust per commanded thrust: the error of the stack's thrust map (1: none).
    #[serde(default = "one")]
    pub thrust_scale: f64,
}

fn one() -> f64 {
    1.0
}

/// The radio link between the ground computer and the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// Transport delay of commands, ground to vehicle (s).
    pub command_delay_s: f64,
}

/// Aerodynamic drag on the body, in the body frame, per axis:
/// `F = -(c1 * v + c2 * |v| * v + k_r * (Σ ω_i) * v)`, with `ω_i = sqrt(T_i / k_f)` the speed
/// of the propeller delivering thrust `T_i` (`rotors.thrust_coefficient_n_per_radps2`).
///
/// The last term is the rotors' drag (blade flapping and induced drag), the form Förster's
/// system identification of the Crazyflie 2.0 (2015) fits: it grows with the rotors' speed, so
/// it falls where the thrust does (a stopped or broken rotor drags nothing).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragParams {
    /// Linear coefficients per body axis (N per m/s).
    #[serde(default, deserialize_with = "crate::strict::array")]
    pub linear_n_per_mps: [f64; 3],
    /// Quadratic coefficients per body axis (N per (m/s)²).
    #[serde(default, deserialize_with = "crate::strict::array")]
    pub quadratic_n_per_mps2: [f64; 3],
    /// Rotor drag per body axis, per m/s and per rad/s of the rotors' summed speed (kg/rad).
    #[serde(default, deserialize_with = "crate::strict::array")]
    pub rotor_kg_per_rad: [f64; 3],
}

/// Surface properties of one vehicle part.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Coefficient of restitution (0..1].
    pub restitution: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

/// Compliant contact model of the vehicle's parts (see [`crate::contact`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Hunt-Crossley stiffness `k` in `F = k δ^n (1 + α δ̇)` (N/m^n).
    pub stiffness: f64,
    /// Hunt-Crossley exponent `n` (1 for a linear spring, 1.5 for Hertz).
    pub exponent: f64,
    /// Penetration at which the compliant layer bottoms out and a rigid stop acts (m).
    pub max_compression_m: f64,
    /// The same for the central body, whose board and battery give far less than bending
    /// propellers and arms (m; default `max_compression_m`, at most that).
    #[serde(default)]
    pub body_max_compression_m: Option<f64>,
    /// Central body.
    pub body: Material,
    /// Rotor disks or guards.
    pub rotor: Material,
}

/// What happens to an exposed rotor that touches something.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PropStrikeParams {
    /// Fraction of thrust a struck rotor still delivers (0..1).
    pub thrust_fraction: f64,
    /// How long the loss lasts after the last touch (s).
    pub duration_s: f64,
}

/// Propeller damage: a strike hard enough breaks a propeller for good.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamageParams {
    /// Whether strikes break propellers (off: a strike only costs `[prop_strike]` or the
    /// blade's spin, as without this table).
    pub enabled: bool,
    /// A rotor breaks where a touch of it (on an obstacle or the ground) begins at this normal
    /// speed or faster (m/s, at the contact point), whatever its earlier touches were.
    pub break_normal_speed_mps: f64,
    /// Fraction of its thrust a broken rotor still delivers, from the break on (0: blade gone;
    /// required in a vehicle file's table, 0 where a scenario switches damage on for a vehicle
    /// file without one).
    pub broken_thrust_fraction: f64,
}

impl Default for DamageParams {
    fn default() -> Self {
        Self {
            enabled: false,
            break_normal_speed_mps: f64::INFINITY,
            broken_thrust_fraction: 0.0,
        }
    }
}

/// Inertial measurement unit.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuParams {
    /// Output rate of the on-board IMU data (Hz).
    pub rate_hz: f64,
    /// Latency from measurement to delivery to the flight computer (s).
    #[serde(default)]
    pub latency_s: f64,
    /// Position of the IMU in the body frame (m).
    #[serde(default, deserialize_with = "crate::strict::array")]
    pub position_m: [f64; 3],
    /// Accelerometer white-noise density (m/s²/√Hz).
    pub accel_noise_density: f64,
    /// Gyro white-noise density (rad/s/√Hz).
    pub gyro_noise_density: f64,
    /// Accelerometer range (m/s²), symmetric.
    pub accel_range_mps2: f64,
    /// Gyro range (rad/s), symmetric.
    pub gyro_range_radps: f64,
    /// Cut-off of the on-board accelerometer low-pass filter (Hz); 0 disables it.
    #[serde(default)]
    pub accel_lpf_hz: f64,
    /// Cut-off of the on-board gyro low-pass filter (Hz); 0 disables it.
    #[serde(default)]
    pub gyro_lpf_hz: f64,
    /// Order of both on-board low-pass filters: 1, a one-pole filter; 2, the two-pole
    /// Butterworth filter of the Crazyflie firmware (`lpf2p`, the PX4 design: bilinear
    /// transform with the cut-off prewarped). Default 1.
    #[serde(default = "default_lpf_order")]
    pub lpf_order: u8,
    /// Accelerometer bias random walk (m/s² per √s, i.e. m/s³/√Hz).
    #[serde(default)]
    pub accel_bias_walk: f64,
    /// Gyro bias random walk (rad/s per √s).
    #[serde(default)]
    pub gyro_bias_walk: f64,
    /// Vibration on the filtered accelerometer, x and y: scale of a Student-t draw per output
    /// sample at hover thrust (m/s²), growing in proportion to total thrust.
    #[serde(default)]
    pub vibration_xy_mps2: f64,
    /// Vibration on z: standard deviation of a Gaussian draw per output sample at hover thrust
    /// (m/s²), growing in proportion to total thrust.
    #[serde(default)]
    pub vibration_z_mps2: f64,
    /// Degrees of freedom of the x/y vibration's Student-t distribution (heavier tails when
    /// smaller; must exceed 2).
    #[serde(default = "default_vibration_dof")]
    pub vibration_dof: f64,
    /// Bound on the x/y vibration of one sample at hover thrust (m/s², growing with thrust like
    /// the scale): the Student-t is truncated here, since the imbalance forces behind the
    /// vibration are finite (default: no bound).
    #[serde(default = "default_vibration_max")]
    pub vibration_max_mps2: f64,
}

fn default_vibration_max() -> f64 {
    f64::INFINITY
}

fn default_vibration_dof() -> f64 {
    4.0
}

fn default_lpf_order() -> u8 {
    1
}

/// Motion capture (or any external pose source).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MocapParams {
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Latency from measurement to delivery (s).
    pub latency_s: f64,
    /// Position noise, standard deviation per axis (m).
    pub position_noise_m: f64,
    /// Velocity noise, standard deviation per axis (m/s).
    pub velocity_noise_mps: f64,
    /// Attitude noise, standard deviation of each rotation-vector component (rad).
    pub attitude_noise_rad: f64,
    /// Probability that a sample is lost (0..1).
    #[serde(default)]
    pub dropout_probability: f64,
}

/// Gains of the closed internal controller of a velocity-command vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InternalControllerParams {
    /// Acceleration per m/s of velocity error, horizontal (1/s).
    pub vel_kp_xy: f64,
    /// Acceleration per m of integrated velocity error, horizontal (1/s²).
    #[serde(default)]
    pub vel_ki_xy: f64,
    /// Acceleration per m/s of velocity error, vertical (1/s).
    pub vel_kp_z: f64,
    /// Largest tilt (degrees).
    pub max_tilt_deg: f64,
    /// Attitude stiffness: angular acceleration per radian (1/s²).
    pub att_kp: f64,
    /// Attitude damping: angular acceleration per rad/s (1/s).
    pub att_kd: f64,
    /// Yaw-rate tracking: angular acceleration per rad/s of yaw-rate error (1/s).
    pub yaw_rate_kp: f64,
    /// Rate at which the internal controller runs (Hz).
    pub rate_hz: f64,
}

/// Slowest rate of a loop or sensor (Hz): slower than once a second, it takes no part in a
/// flight (and a tiny rate divides any physics rate by a whole number).
pub const MIN_RATE_HZ: f64 = 1.0;

/// The command interface the vehicle offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interface {
    /// Collective thrust and attitude targets to an on-board stack (Crazyflie).
    LowLevel,
    /// Velocity commands to a closed internal controller (Tello).
    Velocity,
}

/// The IMU data the vehicle sends to the ground computer over the radio (the paper's data path:
/// the filtered 1 kHz IMU, decimated, with the link's latency).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetryParams {
    /// Rate of the IMU samples sent to the ground (Hz); must divide the IMU rate.
    pub rate_hz: f64,
    /// Latency from the vehicle to the ground computer (s).
    pub latency_s: f64,
}

/// When a flight counts as crashed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrashParams {
    /// Hitting the ground faster than this is a crash (m/s).
    pub ground_speed_mps: f64,
    /// Lying on the ground tilted more than this is a crash (degrees).
    pub ground_tilt_deg: f64,
    /// Tilt past 90 degrees held this long is a crash (s).
    pub inverted_hold_s: f64,
}

/// All physical parameters of a vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// Vehicle name.
    pub name: String,
    /// Rigid body.
    pub body: BodyParams,
    /// Rotor layout.
    pub rotors: RotorParams,
    /// Motors.
    pub motor: MotorParams,
    /// Radio link.
    pub link: LinkParams,
    /// Drag.
    pub drag: DragParams,
    /// Contact model and materials.
    pub contact: ContactParams,
    /// Prop strike (exposed rotors).
    pub prop_strike: PropStrikeParams,
    /// Propeller damage (off by default).
    pub damage: DamageParams,
    /// IMU.
    pub imu: ImuParams,
    /// Motion capture.
    pub mocap: MocapParams,
    /// Command interface.
    pub interface: Interface,
    /// Internal controller, velocity-command vehicles only.
    pub internal_controller: Option<InternalControllerParams>,
    /// Crash criteria.
    pub crash: CrashParams,
    /// IMU telemetry to the ground computer.
    pub telemetry: TelemetryParams,
}

impl VehicleParams {
    /// Hover thrust per rotor (N).
    pub fn hover_thrust_per_rotor(&self) -> f64 {
        self.body.mass_kg * crate::GRAVITY / 4.0
    }

    /// Distance from the center of mass to the farthest propeller tip or guard edge (m): the ε of
    /// the paper's eq. (5).
    pub fn epsilon(&self) -> f64 {
        let outer = match self.rotors.protection {
            Protection::Exposed => self.rotors.radius_m,
            Protection::Guard => self.rotors.guard_radius_m + self.rotors.guard_tube_radius_m,
        };
        self.rotors
            .positions_m
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt() + outer)
            .fold(0.0, f64::max)
    }
}
