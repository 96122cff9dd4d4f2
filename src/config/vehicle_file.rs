//! Vehicle files (`vehicles/*.toml`): physical parameters for `fcr-sim` and the flight stack's
//! gains for `fcr-controllers`.

use std::path::{Path, PathBuf};

use fcr_controllers::StackConfig;
use fcr_controllers::config::AirframeModel;
use fcr_controllers::detector::DetectorConfig;
use fcr_controllers::recovery::RecoveryConfig;
use fcr_sim::params::*;
use nalgebra::Vector3;
use serde::Deserialize;

use crate::error::InputError;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleToml {
    name: String,
    #[serde(default)]
    description: String,
    interface: Interface,
    body: BodyParams,
    rotors: RotorParams,
    motor: MotorParams,
    link: LinkParams,
    drag: DragParams,
    contact: ContactParams,
    prop_strike: PropStrikeParams,
    #[serde(default)]
    damage: Option<DamageParams>,
    imu: ImuParams,
    mocap: MocapParams,
    internal_controller: Option<InternalControllerParams>,
    crash: CrashParams,
    telemetry: TelemetryParams,
    controller: StackConfig,
    detector: DetectorConfig,
    recovery: RecoveryConfig,
}

/// A loaded and validated vehicle file.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Where it came from.
    pub path: PathBuf,
    /// Its text (for locating fields in later errors), shared by the scenario's copies: every
    /// flight of a sweep or a vector environment holds its scenario.
    pub text: std::sync::Arc<str>,
    /// One line about the vehicle.
    pub description: String,
    /// Physical parameters.
    pub params: VehicleParams,
    /// Flight stack configuration.
    pub stack: StackConfig,
    /// Collision detectors.
    pub detector: DetectorConfig,
    /// Recovery supervisor.
    pub recovery: RecoveryConfig,
}

/// Load and validate a vehicle file.
pub fn load_vehicle(path: &Path) -> Result<Vehicle, InputError> {
    let text = super::read(path, "vehicle")?;
    parse_vehicle(path, text)
}

/// Parse and validate vehicle TOML `text` that came from `path`.
pub fn parse_vehicle(path: &Path, text: String) -> Result<Vehicle, InputError> {
    let t: VehicleToml = super::from_toml(path, &text)?;
    let params = VehicleParams {
        name: t.name,
        body: t.body,
        rotors: t.rotors,
        motor: t.motor,
        link: t.link,
        drag: t.drag,
        contact: t.contact,
        prop_strike: t.prop_strike,
        damage: t.damage.unwrap_or_default(),
        imu: t.imu,
        mocap: t.mocap,
        interface: t.interface,
        internal_controller: t.internal_controller,
        crash: t.crash,
        telemetry: t.telemetry,
    };
    params
        .validate()
        .map_err(|e| InputError::field(path, &text, &e.field, e.message))?;
    let v = Vehicle {
        path: path.to_path_buf(),
        description: t.description,
        params,
        stack: t.controller,
        detector: t.detector,
        recovery: t.recovery,
        text: text.into(),
    };
    v.validate_stack()?;
    Ok(v)
}

impl Vehicle {
    /// An error about one of this file's fields.
    pub fn error(&self, field: &str, message: impl Into<String>) -> InputError {
        InputError::field(&self.path, &self.text, field, message)
    }

    fn validate_stack(&self) -> Result<(), InputError> {
        let s = &self.stack;
        self.non_negative("detector.refractory_s", self.detector.refractory_s)?;
        // Each detector checks its own table.
        fcr_controllers::detector::validate(&self.detector)
            .map_err(|(field, msg)| self.error(&field, msg))?;
        self.validate_recovery()?;
        self.positive("controller.rates.offboard_hz", s.rates.offboard_hz)?;
        self.positive("controller.rates.attitude_hz", s.rates.attitude_hz)?;
        self.positive("controller.rates.rate_hz", s.rates.rate_hz)?;
        match self.params.interface {
            Interface::LowLevel => self.validate_low_level_stack(),
            Interface::Velocity => {
                if s.fault.is_some() {
                    return Err(self.error(
                        "controller.fault",
                        "rotor fault detection runs in the on-board rate loop of a low-level vehicle; a velocity-command vehicle has none (remove [controller.fault])",
                    ));
                }
                let Some(v) = &s.velocity else {
                    return Err(self.error(
                        "controller",
                        "a velocity-command vehicle needs a [controller.velocity] table",
                    ));
                };
                self.positive("controller.velocity.kp", v.kp)?;
                self.positive("controller.velocity.kp_yaw", v.kp_yaw)
            }
        }
    }

    /// `Ok` where `v` is a finite number > 0, else an error naming `field`.
    fn positive(&self, field: &str, v: f64) -> Result<(), InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.error(field, format!("expected a finite number > 0, got {v}")))
        }
    }

    /// `Ok` where `v` is a finite number >= 0, else an error naming `field`.
    fn non_negative(&self, field: &str, v: f64) -> Result<(), InputError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.error(field, format!("expected a finite number >= 0, got {v}")))
        }
    }

    /// The `[recovery]` table: its gains, times and distances, and ρ0 beyond ε.
    fn validate_recovery(&self) -> Result<(), InputError> {
        let r = &self.recovery;
        for (field, v) in [
            ("recovery.stable_tilt_rad", r.stable_tilt_rad),
            ("recovery.stable_rate_radps", r.stable_rate_radps),
            ("recovery.stable_vz_mps", r.stable_vz_mps),
            ("recovery.stabilize_timeout_s", r.stabilize_timeout_s),
            ("recovery.retreat_speed_mps", r.retreat_speed_mps),
            ("recovery.xi", r.xi),
            ("recovery.eta", r.eta),
            ("recovery.rho0_m", r.rho0_m),
            ("recovery.max_speed_mps", r.max_speed_mps),
            ("recovery.stuck_window_s", r.stuck_window_s),
            ("recovery.replan_timeout_s", r.replan_timeout_s),
            ("recovery.land_speed_mps", r.land_speed_mps),
        ] {
            self.positive(field, v)?;
        }
        for (field, v) in [
            ("recovery.stable_hold_s", r.stable_hold_s),
            ("recovery.backoff_m", r.backoff_m),
            ("recovery.retreat_s", r.retreat_s),
            ("recovery.tangential_gain", r.tangential_gain),
            ("recovery.join_m", r.join_m),
            ("recovery.stuck_progress_m", r.stuck_progress_m),
        ] {
            self.non_negative(field, v)?;
        }
        if r.rho0_m <= self.params.epsilon() {
            return Err(self.error(
                "recovery.rho0_m",
                format!(
                    "ρ0 must exceed ε = {:.3} m (eq. 9-10)",
                    self.params.epsilon()
                ),
            ));
        }
        Ok(())
    }

    /// A low-level vehicle's tables: position, attitude, body-rate and estimator present and
    /// valid, and the optional attitude schedule and fault detector.
    fn validate_low_level_stack(&self) -> Result<(), InputError> {
        let s = &self.stack;
        for (name, present) in [
            ("position", s.position.is_some()),
            ("attitude", s.attitude.is_some()),
            ("body_rate", s.body_rate.is_some()),
            ("estimator", s.estimator.is_some()),
        ] {
            if !present {
                return Err(self.error(
                    "controller",
                    format!("a low-level vehicle needs a [controller.{name}] table"),
                ));
            }
        }
        let p = s.position.unwrap();
        let r = s.body_rate.unwrap();
        for (table, g) in [
            ("controller.position.xy", &p.xy),
            ("controller.position.z", &p.z),
            ("controller.body_rate.roll", &r.roll),
            ("controller.body_rate.pitch", &r.pitch),
            ("controller.body_rate.yaw", &r.yaw),
        ] {
            g.validate()
                .map_err(|(field, msg)| self.error(&format!("{table}.{field}"), msg))?;
        }
        let a = s.attitude.unwrap();
        for (field, v) in [
            ("controller.attitude.kp_rp", a.kp_rp),
            ("controller.attitude.kp_yaw", a.kp_yaw),
            ("controller.attitude.max_rate_rp", a.max_rate_rp),
            ("controller.attitude.max_rate_yaw", a.max_rate_yaw),
        ] {
            self.positive(field, v)?;
        }
        self.positive("controller.position.max_error_m", p.max_error_m)?;
        if !(p.max_tilt_deg > 0.0 && p.max_tilt_deg < 90.0) {
            return Err(self.error(
                "controller.position.max_tilt_deg",
                "expected 0 < tilt < 90 degrees",
            ));
        }
        if let Some(sched) = &s.attitude_schedule {
            sched.validate().map_err(|(field, msg)| {
                self.error(&format!("controller.attitude_schedule.{field}"), msg)
            })?;
        }
        if let Some(f) = &s.fault {
            f.validate(s.rates.rate_hz)
                .map_err(|(field, msg)| self.error(&format!("controller.fault.{field}"), msg))?;
        }
        let e = s.estimator.unwrap();
        if !(0.0..=1.0).contains(&e.mocap_attitude_gain) {
            return Err(self.error(
                "controller.estimator.mocap_attitude_gain",
                "expected a number in [0, 1]",
            ));
        }
        if !(0.0..=fcr_controllers::estimator::MAX_LATENCY_S).contains(&e.mocap_latency_s) {
            return Err(self.error(
                "controller.estimator.mocap_latency_s",
                format!(
                    "expected a latency in [0, {}] s",
                    fcr_controllers::estimator::MAX_LATENCY_S
                ),
            ));
        }
        Ok(())
    }

    /// Rates (with their field paths) that must divide the physics rate.
    pub fn rates(&self) -> Vec<(&'static str, f64)> {
        let mut r = vec![
            ("controller.rates.offboard_hz", self.stack.rates.offboard_hz),
            ("controller.rates.attitude_hz", self.stack.rates.attitude_hz),
            ("controller.rates.rate_hz", self.stack.rates.rate_hz),
            ("imu.rate_hz", self.params.imu.rate_hz),
            ("mocap.rate_hz", self.params.mocap.rate_hz),
        ];
        if let Some(ic) = &self.params.internal_controller {
            r.push(("internal_controller.rate_hz", ic.rate_hz));
        }
        r
    }

    /// The nominal airframe the stack is designed for.
    pub fn airframe(&self) -> AirframeModel {
        let p = &self.params;
        AirframeModel {
            mass: p.body.mass_kg,
            inertia_diag: Vector3::from(p.body.inertia_kgm2),
            rotor_pos_body: p.rotors.positions_m.map(Vector3::from),
            rotor_spin: p.rotors.spin.map(Spin::sign),
            yaw_moment_per_thrust: p.motor.yaw_moment_per_thrust_m,
            thrust_min: p.motor.thrust_min_n,
            thrust_max: p.motor.thrust_max_n,
            motor_tau: p.motor.tau_s,
            rotor_momentum_per_sqrt_thrust: p.rotors.momentum_per_sqrt_thrust().unwrap_or(0.0),
            rotor_radius: p.rotors.radius_m,
        }
    }
}
