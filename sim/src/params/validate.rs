//! The valid range of every vehicle parameter.

use super::{Interface, ParamError, Protection, VehicleParams};

/// Speed of sound in air at 20 °C (m/s).
const SPEED_OF_SOUND_MPS: f64 = 343.0;

/// Density of sea-level air (ISA, kg/m³).
const SEA_LEVEL_AIR_KGPM3: f64 = 1.225;

fn positive(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            format!("expected a finite number > 0, got {v}"),
        ))
    }
}

/// The lowest IMU low-pass cut-off accepted (Hz), other than 0 (no filter).
const MIN_LPF_HZ: f64 = 0.1;
/// The longest motor time constant accepted (s).
const MAX_MOTOR_TAU_S: f64 = 10.0;

fn non_negative(field: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            format!("expected a finite number >= 0, got {v}"),
        ))
    }
}

/// A motor's reaction torque per newton of thrust: between an ideal rotor's and the
/// propeller's radius.
fn yaw_moment(m: &super::MotorParams, r: &super::RotorParams) -> Result<(), ParamError> {
    positive("motor.yaw_moment_per_thrust_m", m.yaw_moment_per_thrust_m)?;
    // A propeller's drag torque is its drag force at an arm within its radius, and its drag
    // is below its thrust: torque per thrust below the radius (real ones: 0.006-0.034 m).
    if m.yaw_moment_per_thrust_m > r.radius_m {
        return Err(ParamError::new(
            "motor.yaw_moment_per_thrust_m",
            format!(
                "expected at most the propeller radius rotors.radius_m = {} m (a drag torque at the blade tip with drag equal to thrust), got {}",
                r.radius_m, m.yaw_moment_per_thrust_m
            ),
        ));
    }
    // Nor can it be far below: a rotor that pushes air down at its induced speed v_i takes
    // at least T v_i of power, Q ω >= T v_i (ideal momentum theory; real propellers need
    // more), and with T = k_f ω² and v_i = sqrt(T / (2 ρ π R²)) that is a torque per thrust
    // of at least sqrt(k_f / (2 ρ π R²)), whatever the thrust (sea-level air, the densest:
    // the least bound; the Crazyflie's 2.3e-3 m against its 0.006). Without a thrust
    // coefficient, at least a millionth of the radius: below it the mixer's yaw row is
    // degenerate.
    let kf = r.thrust_coefficient_n_per_radps2;
    let (least, why) = if kf > 0.0 {
        (
            (kf / (2.0 * SEA_LEVEL_AIR_KGPM3 * std::f64::consts::PI * r.radius_m.powi(2))).sqrt(),
            "an ideal rotor's torque per thrust, sqrt(k_f / (2 rho pi R^2)), for rotors.thrust_coefficient_n_per_radps2 and rotors.radius_m",
        )
    } else {
        (1e-6 * r.radius_m, "a millionth of rotors.radius_m")
    };
    if m.yaw_moment_per_thrust_m < least {
        return Err(ParamError::new(
            "motor.yaw_moment_per_thrust_m",
            format!(
                "expected at least {least:.3e} m ({why}), got {}",
                m.yaw_moment_per_thrust_m
            ),
        ));
    }
    Ok(())
}

fn unit_interval(field: &str, v: f64, include_zero: bool) -> Result<(), ParamError> {
    let ok = v.is_finite() && v <= 1.0 && if include_zero { v >= 0.0 } else { v > 0.0 };
    if ok {
        Ok(())
    } else {
        let lo = if include_zero { "[0" } else { "(0" };
        Err(ParamError::new(
            field,
            format!("expected a number in {lo}, 1], got {v}"),
        ))
    }
}

impl VehicleParams {
    /// Four thrusts must be able to give every wrench the flight computer asks for: collective
    /// thrust, roll, pitch and yaw torque (the mixer inverts that map). Rotors on one line, or
    /// spins that cannot cancel in yaw, cannot.
    fn check_rotor_layout(&self) -> Result<(), ParamError> {
        let r = &self.rotors;
        let arm = r
            .positions_m
            .iter()
            .map(|p| p[0].hypot(p[1]))
            .fold(0.0, f64::max);
        let m = nalgebra::Matrix4::from_fn(|row, i| {
            let p = r.positions_m[i];
            [1.0, p[1] / arm, -p[0] / arm, -r.spin[i].sign()][row]
        });
        // Rows scaled to order one (the arms by the longest, the yaw row by k_m), so that the
        // determinant compares with 1.
        if m.determinant().abs() > 1e-6 {
            return Ok(());
        }
        let planar = m.fixed_rows::<3>(0).into_owned();
        let spans_roll_pitch = planar.singular_values().min() > 1e-3;
        if spans_roll_pitch {
            Err(ParamError::new(
                "rotors.spin",
                format!(
                    "the spins [{}] cannot give a yaw torque without roll or pitch: expected two diagonal pairs of opposite spin",
                    r.spin
                        .map(|s| if s.sign() > 0.0 { "\"ccw\"" } else { "\"cw\"" })
                        .join(", ")
                ),
            ))
        } else {
            Err(ParamError::new(
                "rotors.positions_m",
                "the rotors cannot give both a roll and a pitch torque (they lie on one line): expected rotors around the center of mass",
            ))
        }
    }

    /// Check every value against its valid range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.check_body()?;
        self.check_rotors()?;
        self.check_drag_and_contact()?;
        self.check_strikes_and_damage()?;
        self.check_sensors()?;
        self.check_interface()?;
        Ok(())
    }

    /// Body: mass, inertia and size.
    fn check_body(&self) -> Result<(), ParamError> {
        let b = &self.body;
        positive("body.mass_kg", b.mass_kg)?;
        for (i, &v) in b.inertia_kgm2.iter().enumerate() {
            positive(&format!("body.inertia_kgm2[{i}]"), v)?;
        }
        for (i, &v) in b.half_extents_m.iter().enumerate() {
            positive(&format!("body.half_extents_m[{i}]"), v)?;
        }
        for (i, &v) in b.inertia_products_kgm2.iter().enumerate() {
            if !v.is_finite() {
                return Err(ParamError::new(
                    format!("body.inertia_products_kgm2[{i}]"),
                    format!("expected a finite number, got {v}"),
                ));
            }
        }
        let [ixx, iyy, izz] = b.inertia_kgm2;
        if ixx + iyy < izz || ixx + izz < iyy || iyy + izz < ixx {
            return Err(ParamError::new(
                "body.inertia_kgm2",
                "the moments must satisfy the triangle inequality (Ixx + Iyy >= Izz, ...)",
            ));
        }
        let inertia = nalgebra::Matrix3::new(
            ixx,
            -b.inertia_products_kgm2[0],
            -b.inertia_products_kgm2[1],
            -b.inertia_products_kgm2[0],
            iyy,
            -b.inertia_products_kgm2[2],
            -b.inertia_products_kgm2[1],
            -b.inertia_products_kgm2[2],
            izz,
        );
        if inertia.symmetric_eigenvalues().min() <= 0.0 {
            return Err(ParamError::new(
                "body.inertia_products_kgm2",
                "the inertia tensor must be positive definite",
            ));
        }
        Ok(())
    }

    /// Rotors and motors, and a layout that can give every wrench.
    fn check_rotors(&self) -> Result<(), ParamError> {
        let b = &self.body;
        let r = &self.rotors;
        positive("rotors.radius_m", r.radius_m)?;
        positive("rotors.disk_thickness_m", r.disk_thickness_m)?;
        for (i, p) in r.positions_m.iter().enumerate() {
            if p.iter().any(|x| !x.is_finite()) || (p[0] * p[0] + p[1] * p[1]).sqrt() < 1e-3 {
                return Err(ParamError::new(
                    format!("rotors.positions_m[{i}]"),
                    "expected a finite position at least 1 mm from the z axis",
                ));
            }
        }
        non_negative("rotors.guard_height_m", r.guard_height_m)?;
        non_negative(
            "rotors.thrust_coefficient_n_per_radps2",
            r.thrust_coefficient_n_per_radps2,
        )?;
        non_negative("rotors.prop_inertia_kgm2", r.prop_inertia_kgm2)?;
        if r.prop_inertia_kgm2 > 0.0 && r.thrust_coefficient_n_per_radps2 <= 0.0 {
            return Err(ParamError::new(
                "rotors.thrust_coefficient_n_per_radps2",
                "expected a thrust coefficient > 0 with rotors.prop_inertia_kgm2 > 0 (the blade speed comes from the thrust)",
            ));
        }
        if r.protection == Protection::Guard {
            positive("rotors.guard_radius_m", r.guard_radius_m)?;
            positive("rotors.guard_tube_radius_m", r.guard_tube_radius_m)?;
            if r.guard_radius_m < r.radius_m {
                return Err(ParamError::new(
                    "rotors.guard_radius_m",
                    format!(
                        "the guard ({} m) must enclose the propeller ({} m)",
                        r.guard_radius_m, r.radius_m
                    ),
                ));
            }
        }
        let m = &self.motor;
        non_negative("motor.thrust_min_n", m.thrust_min_n)?;
        positive("motor.thrust_max_n", m.thrust_max_n)?;
        if m.thrust_max_n <= m.thrust_min_n {
            return Err(ParamError::new(
                "motor.thrust_max_n",
                "expected more than motor.thrust_min_n",
            ));
        }
        if 4.0 * m.thrust_max_n <= b.mass_kg * crate::GRAVITY {
            return Err(ParamError::new(
                "motor.thrust_max_n",
                format!(
                    "four rotors at {} N cannot lift {} kg (need > {:.4} N each)",
                    m.thrust_max_n,
                    b.mass_kg,
                    b.mass_kg * crate::GRAVITY / 4.0
                ),
            ));
        }
        // A motor's time constant is tens of milliseconds; one beyond 10 s never spins up
        // within a flight, and one near f64's range turns the lag's arithmetic into NaN.
        if !(m.tau_s.is_finite() && (0.0..=MAX_MOTOR_TAU_S).contains(&m.tau_s)) {
            return Err(ParamError::new(
                "motor.tau_s",
                format!("expected 0 <= tau <= {MAX_MOTOR_TAU_S} s, got {}", m.tau_s),
            ));
        }
        if !(m.thrust_scale.is_finite() && (0.5..=1.5).contains(&m.thrust_scale)) {
            return Err(ParamError::new(
                "motor.thrust_scale",
                format!("expected 0.5 <= scale <= 1.5, got {}", m.thrust_scale),
            ));
        }
        yaw_moment(m, r)?;
        let kf = r.thrust_coefficient_n_per_radps2;
        // The blade speed follows from T = k_f ω²: at full thrust the tips stay subsonic.
        if kf > 0.0 {
            let tip = (m.thrust_max_n / kf).sqrt() * r.radius_m;
            if tip >= SPEED_OF_SOUND_MPS {
                return Err(ParamError::new(
                    "rotors.thrust_coefficient_n_per_radps2",
                    format!(
                        "at motor.thrust_max_n = {} N the blade tips would move at {tip:.0} m/s, beyond the speed of sound ({SPEED_OF_SOUND_MPS} m/s): expected k_f > {:.3e}",
                        m.thrust_max_n,
                        m.thrust_max_n * (r.radius_m / SPEED_OF_SOUND_MPS).powi(2)
                    ),
                ));
            }
        }
        // The propeller spins on the airframe: its inertia about the axis is a small part of
        // the airframe's about z (the Crazyflie's: 1.1e-7 of 2.9e-5 kg m²).
        if r.prop_inertia_kgm2 > b.inertia_kgm2[2] {
            return Err(ParamError::new(
                "rotors.prop_inertia_kgm2",
                format!(
                    "expected at most the airframe's yaw inertia body.inertia_kgm2[2] = {} kg m², got {}",
                    b.inertia_kgm2[2], r.prop_inertia_kgm2
                ),
            ));
        }
        self.check_rotor_layout()?;
        Ok(())
    }

    /// Link delay, drag and contact.
    fn check_drag_and_contact(&self) -> Result<(), ParamError> {
        non_negative("link.command_delay_s", self.link.command_delay_s)?;
        for i in 0..3 {
            non_negative(
                &format!("drag.linear_n_per_mps[{i}]"),
                self.drag.linear_n_per_mps[i],
            )?;
            non_negative(
                &format!("drag.quadratic_n_per_mps2[{i}]"),
                self.drag.quadratic_n_per_mps2[i],
            )?;
            non_negative(
                &format!("drag.rotor_kg_per_rad[{i}]"),
                self.drag.rotor_kg_per_rad[i],
            )?;
        }
        if self.drag.rotor_kg_per_rad != [0.0; 3]
            && self.rotors.thrust_coefficient_n_per_radps2 <= 0.0
        {
            return Err(ParamError::new(
                "drag.rotor_kg_per_rad",
                format!(
                    "rotor drag needs the rotors' speed: expected rotors.thrust_coefficient_n_per_radps2 > 0 (T = k_f w^2), got {}",
                    self.rotors.thrust_coefficient_n_per_radps2
                ),
            ));
        }
        let c = &self.contact;
        positive("contact.stiffness", c.stiffness)?;
        if !(c.exponent.is_finite() && (1.0..=2.0).contains(&c.exponent)) {
            return Err(ParamError::new(
                "contact.exponent",
                format!("expected 1 <= n <= 2, got {}", c.exponent),
            ));
        }
        positive("contact.max_compression_m", c.max_compression_m)?;
        if let Some(b) = c.body_max_compression_m
            && !(b > 0.0 && b <= c.max_compression_m)
        {
            return Err(ParamError::new(
                "contact.body_max_compression_m",
                format!(
                    "expected 0 < depth <= contact.max_compression_m = {}, got {b}",
                    c.max_compression_m
                ),
            ));
        }
        for (name, mat) in [("body", c.body), ("rotor", c.rotor)] {
            unit_interval(
                &format!("contact.{name}.restitution"),
                mat.restitution,
                false,
            )?;
            non_negative(&format!("contact.{name}.friction"), mat.friction)?;
        }
        Ok(())
    }

    /// What a propeller strike costs.
    fn check_strikes_and_damage(&self) -> Result<(), ParamError> {
        unit_interval(
            "prop_strike.thrust_fraction",
            self.prop_strike.thrust_fraction,
            true,
        )?;
        non_negative("prop_strike.duration_s", self.prop_strike.duration_s)?;
        if self.damage.enabled && self.damage.break_normal_speed_mps == f64::INFINITY {
            return Err(ParamError::new(
                "damage.break_normal_speed_mps",
                "damage is enabled but no breaking speed is given: set break_normal_speed_mps (m/s at the contact point, > 0) in the vehicle file's [damage] or the scenario's [damage]",
            ));
        }
        if self.damage.enabled {
            positive(
                "damage.break_normal_speed_mps",
                self.damage.break_normal_speed_mps,
            )?;
        }
        // Checked with damage off too: a sweep or a scenario may turn it on.
        let v = self.damage.break_normal_speed_mps;
        if v.is_nan() || v <= 0.0 {
            return Err(ParamError::new(
                "damage.break_normal_speed_mps",
                format!("expected a speed > 0 (m/s), got {v}"),
            ));
        }
        unit_interval(
            "damage.broken_thrust_fraction",
            self.damage.broken_thrust_fraction,
            true,
        )?;
        Ok(())
    }

    /// IMU and motion capture.
    fn check_sensors(&self) -> Result<(), ParamError> {
        let imu = &self.imu;
        positive("imu.rate_hz", imu.rate_hz)?;
        non_negative("imu.latency_s", imu.latency_s)?;
        // On the airframe: no multirotor of this tool's reaches a metre from its center.
        for (i, &x) in imu.position_m.iter().enumerate() {
            if !(x.is_finite() && x.abs() <= 1.0) {
                return Err(ParamError::new(
                    format!("imu.position_m[{i}]"),
                    format!(
                        "expected a finite offset from the center of mass within ±1 m, got {x}"
                    ),
                ));
            }
        }
        non_negative("imu.accel_noise_density", imu.accel_noise_density)?;
        non_negative("imu.gyro_noise_density", imu.gyro_noise_density)?;
        positive("imu.accel_range_mps2", imu.accel_range_mps2)?;
        positive("imu.gyro_range_radps", imu.gyro_range_radps)?;
        // 0 passes the samples through; a cut-off below 0.1 Hz would hold a reading for
        // seconds (no flight controller filters its IMU so), and one far below that underflows
        // the two-pole design's coefficients into NaN.
        for (field, fc) in [
            ("imu.accel_lpf_hz", imu.accel_lpf_hz),
            ("imu.gyro_lpf_hz", imu.gyro_lpf_hz),
        ] {
            if !(fc.is_finite() && (fc == 0.0 || fc >= MIN_LPF_HZ)) {
                return Err(ParamError::new(
                    field,
                    format!("expected 0 (no filter) or a cut-off >= {MIN_LPF_HZ} Hz, got {fc}"),
                ));
            }
        }
        if !matches!(imu.lpf_order, 1 | 2) {
            return Err(ParamError::new(
                "imu.lpf_order",
                format!(
                    "expected 1 (one-pole) or 2 (two-pole Butterworth), got {}",
                    imu.lpf_order
                ),
            ));
        }
        if imu.lpf_order == 2 {
            // The bilinear design needs its cut-off below the Nyquist frequency of the IMU's
            // sample rate (the filters run at the physics rate, a multiple of it).
            for (field, fc) in [
                ("imu.accel_lpf_hz", imu.accel_lpf_hz),
                ("imu.gyro_lpf_hz", imu.gyro_lpf_hz),
            ] {
                if fc >= 0.5 * imu.rate_hz {
                    return Err(ParamError::new(
                        field,
                        format!(
                            "expected a two-pole cut-off below half imu.rate_hz ({} Hz), got {fc}",
                            0.5 * imu.rate_hz
                        ),
                    ));
                }
            }
        }
        non_negative("imu.accel_bias_walk", imu.accel_bias_walk)?;
        non_negative("imu.gyro_bias_walk", imu.gyro_bias_walk)?;
        non_negative("imu.vibration_xy_mps2", imu.vibration_xy_mps2)?;
        non_negative("imu.vibration_z_mps2", imu.vibration_z_mps2)?;
        if !(imu.vibration_max_mps2 > 0.0 && imu.vibration_max_mps2 >= imu.vibration_xy_mps2) {
            return Err(ParamError::new(
                "imu.vibration_max_mps2",
                format!(
                    "expected a number >= imu.vibration_xy_mps2 = {} and > 0, got {}",
                    imu.vibration_xy_mps2, imu.vibration_max_mps2
                ),
            ));
        }
        if !(imu.vibration_dof.is_finite() && imu.vibration_dof > 2.0) {
            return Err(ParamError::new(
                "imu.vibration_dof",
                format!("expected a number > 2, got {}", imu.vibration_dof),
            ));
        }
        let mc = &self.mocap;
        positive("mocap.rate_hz", mc.rate_hz)?;
        non_negative("mocap.latency_s", mc.latency_s)?;
        non_negative("mocap.position_noise_m", mc.position_noise_m)?;
        non_negative("mocap.velocity_noise_mps", mc.velocity_noise_mps)?;
        non_negative("mocap.attitude_noise_rad", mc.attitude_noise_rad)?;
        unit_interval("mocap.dropout_probability", mc.dropout_probability, true)?;
        if mc.dropout_probability >= 1.0 {
            return Err(ParamError::new(
                "mocap.dropout_probability",
                "expected a number in [0, 1)",
            ));
        }
        Ok(())
    }

    /// The interface, telemetry and crash thresholds.
    fn check_interface(&self) -> Result<(), ParamError> {
        match (self.interface, &self.internal_controller) {
            (Interface::Velocity, None) => {
                return Err(ParamError::new(
                    "internal_controller",
                    "a velocity-command vehicle needs an [internal_controller] table",
                ));
            }
            (Interface::Velocity, Some(ic)) => {
                positive("internal_controller.vel_kp_xy", ic.vel_kp_xy)?;
                non_negative("internal_controller.vel_ki_xy", ic.vel_ki_xy)?;
                positive("internal_controller.vel_kp_z", ic.vel_kp_z)?;
                positive("internal_controller.att_kp", ic.att_kp)?;
                non_negative("internal_controller.att_kd", ic.att_kd)?;
                positive("internal_controller.yaw_rate_kp", ic.yaw_rate_kp)?;
                positive("internal_controller.rate_hz", ic.rate_hz)?;
                if !(ic.max_tilt_deg > 0.0 && ic.max_tilt_deg < 90.0) {
                    return Err(ParamError::new(
                        "internal_controller.max_tilt_deg",
                        "expected 0 < tilt < 90",
                    ));
                }
            }
            _ => {}
        }
        positive("telemetry.rate_hz", self.telemetry.rate_hz)?;
        if self.telemetry.rate_hz < super::MIN_RATE_HZ {
            return Err(ParamError::new(
                "telemetry.rate_hz",
                format!(
                    "expected a rate of at least {} Hz, got {:?}",
                    super::MIN_RATE_HZ,
                    self.telemetry.rate_hz
                ),
            ));
        }
        non_negative("telemetry.latency_s", self.telemetry.latency_s)?;
        let ratio = self.imu.rate_hz / self.telemetry.rate_hz;
        if self.telemetry.rate_hz > self.imu.rate_hz || (ratio - ratio.round()).abs() > 1e-9 {
            return Err(ParamError::new(
                "telemetry.rate_hz",
                format!(
                    "{} Hz must divide the IMU rate of {} Hz",
                    self.telemetry.rate_hz, self.imu.rate_hz
                ),
            ));
        }
        positive("crash.ground_speed_mps", self.crash.ground_speed_mps)?;
        positive("crash.ground_tilt_deg", self.crash.ground_tilt_deg)?;
        positive("crash.inverted_hold_s", self.crash.inverted_hold_s)?;
        Ok(())
    }
}
