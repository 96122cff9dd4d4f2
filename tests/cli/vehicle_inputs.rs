//! Vehicle files the `fcr` binary refuses, each with an error naming the file, the line, the
//! field and what was expected.

use super::*;

#[test]
fn negative_mass() {
    let s = Scratch::new();
    s.edit_vehicle("mass_kg = 0.027", "mass_kg = -0.027");
    let p = s.write("bad.toml", SCENARIO);
    assert_input_error(
        &p,
        &["cf.toml:11:11", "field `body.mass_kg`", "> 0", "-0.027"],
    );
}

#[test]
fn bad_fault_detector_fields_name_their_line() {
    for (from, to, expect) in [
        (
            "window_s = 0.01",
            "window_s = 0.001",
            "at least one rate-loop step",
        ),
        ("window_s = 0.01", "window_s = 1e9", "at most 1 s"),
        ("min_loss = 0.7", "min_loss = 0.0", "0 < min_loss <= 1"),
        (
            "max_angle_deg = 30.0",
            "max_angle_deg = 120.0",
            "0 < angle <= 90",
        ),
        ("persistence_s = 0.06", "persistence_s = -0.06", ">= 0"),
        ("respond_after_s = 0.15", "respond_after_s = nan", ">= 0"),
        (
            "descent_gain_per_s = 5.0",
            "descent_gain_per_s = 0.0",
            "gain > 0",
        ),
    ] {
        let s = Scratch::new();
        s.edit_vehicle(from, to);
        let field = format!(
            "field `controller.fault.{}`",
            from.split(' ').next().unwrap()
        );
        let p = s.write("ok.toml", SCENARIO);
        assert_input_error(&p, &["cf.toml:", &field, expect]);
    }
    // The quiet path's inline table.
    for (from, to, field, expect) in [
        (
            "persistence_s = 0.01,",
            "persistence_s = 0.1,",
            "quiet.persistence_s",
            "at most persistence_s (0.06 s)",
        ),
        (
            "touch_window_s = 0.1,",
            "touch_window_s = 0.0,",
            "quiet.touch_window_s",
            "at least one rate-loop step",
        ),
        (
            "contact_mps2 = 2.5 }",
            "contact_mps2 = -1.0 }",
            "quiet.contact_mps2",
            "a finite specific force > 0",
        ),
        (
            "horizon_s = 1.0,",
            "horizon_s = 0.1,",
            "quiet.horizon_s",
            "at least respond_after_s (0.15 s)",
        ),
        // The response's inline table.
        (
            "max_opposite_thrust_n = 0.05 }",
            "max_opposite_thrust_n = -0.05 }",
            "spin.max_opposite_thrust_n",
            "a finite thrust from 1e-6 to 1e6 N",
        ),
    ] {
        let s = Scratch::new();
        s.edit_vehicle(from, to);
        let p = s.write("ok.toml", SCENARIO);
        let field = format!("field `controller.fault.{field}`");
        assert_input_error(&p, &["cf.toml:", &field, expect]);
    }
}

#[test]
fn vehicles_that_cannot_fly_or_never_sample_are_input_errors() {
    for (from, to, field, expect) in [
        // Four rotors of one spin cannot turn the airframe in yaw without rolling it.
        (
            r#"spin = ["cw", "ccw", "cw", "ccw"]"#,
            r#"spin = ["cw", "cw", "cw", "cw"]"#,
            "rotors.spin",
            "two diagonal pairs of opposite spin",
        ),
        // Rotors on one line cannot give a pitch torque.
        (
            "positions_m = [[0.0325, -0.0325, 0.012], [-0.0325, -0.0325, 0.012], [-0.0325, 0.0325, 0.012], [0.0325, 0.0325, 0.012]]",
            "positions_m = [[0.03, 0.0, 0.012], [0.06, 0.0, 0.012], [-0.03, 0.0, 0.012], [-0.06, 0.0, 0.012]]",
            "rotors.positions_m",
            "one line",
        ),
        // A layer the physics step cannot resolve: its runs would diverge.
        (
            "stiffness = 60.0",
            "stiffness = 1e300",
            "contact.stiffness",
            "expected a layer the physics step resolves: at most 2692.4201 N/m at physics_hz = 1000 Hz",
        ),
        (
            "inertia_products_kgm2 = [0.0, 0.0, 0.0]",
            "inertia_products_kgm2 = [nan, 0.0, 0.0]",
            "body.inertia_products_kgm2[0]",
            "finite",
        ),
        (
            "persistence_s = 0.001",
            "persistence_s = nan",
            "detector.consistency.persistence_s",
            ">= 0",
        ),
        (
            "yaw_accel_radps2 = 120.0",
            "yaw_accel_radps2 = -120.0",
            "detector.consistency.yaw_accel_radps2",
            "> 0",
        ),
        // Damage is off in the file, but a scenario or a sweep may turn it on.
        (
            "break_normal_speed_mps = 1.5",
            "break_normal_speed_mps = nan",
            "damage.break_normal_speed_mps",
            "expected a speed > 0",
        ),
        // Beyond what a propeller can be: supersonic tips, a drag torque beyond the tip,
        // a propeller heavier in yaw than the airframe.
        (
            "thrust_coefficient_n_per_radps2 = 2.2e-8",
            "thrust_coefficient_n_per_radps2 = 1e-300",
            "rotors.thrust_coefficient_n_per_radps2",
            "beyond the speed of sound",
        ),
        (
            "yaw_moment_per_thrust_m = 0.006",
            "yaw_moment_per_thrust_m = 1e300",
            "motor.yaw_moment_per_thrust_m",
            "at most the propeller radius",
        ),
        (
            "prop_inertia_kgm2 = 1.1e-7",
            "prop_inertia_kgm2 = 1e300",
            "rotors.prop_inertia_kgm2",
            "at most the airframe's yaw inertia",
        ),
        // The on-board filters: one pole or the firmware's two, under the IMU's Nyquist rate.
        (
            "lpf_order = 2",
            "lpf_order = 3",
            "imu.lpf_order",
            "expected 1 (one-pole) or 2 (two-pole Butterworth), got 3",
        ),
        (
            "gyro_lpf_hz = 80.0",
            "gyro_lpf_hz = 500.0",
            "imu.gyro_lpf_hz",
            "below half imu.rate_hz (500 Hz), got 500",
        ),
        // A cut-off so low that the two-pole design's coefficients underflow into NaN.
        (
            "accel_lpf_hz = 30.0",
            "accel_lpf_hz = 1e-300",
            "imu.accel_lpf_hz",
            "expected 0 (no filter) or a cut-off >= 0.1 Hz, got 1e-300",
        ),
        // Motors that never spin up, and limits whose Bryson weights overflow the LQR.
        (
            "tau_s = 0.072",
            "tau_s = 1e200",
            "motor.tau_s",
            "expected 0 <= tau <= 10 s",
        ),
        (
            "max_thrust_difference_n = 0.1",
            "max_thrust_difference_n = 1e-200",
            "controller.fault.spin.max_thrust_difference_n",
            "from 1e-6 to 1e6",
        ),
        (
            "rotor_kg_per_rad = [9.1785e-7, 9.1785e-7, 10.311e-7]",
            "rotor_kg_per_rad = [9.1785e-7, -9.1785e-7, 10.311e-7]",
            "drag.rotor_kg_per_rad[1]",
            ">= 0",
        ),
        // A tiny rate divides any physics rate by a whole number, and never samples.
        (
            "offboard_hz = 100.0",
            "offboard_hz = 1e-300",
            "controller.rates.offboard_hz",
            "at least 1 Hz, got 1e-300",
        ),
    ] {
        let s = Scratch::new();
        s.edit_vehicle(from, to);
        let p = s.write("ok.toml", SCENARIO);
        assert_input_error(&p, &["cf.toml:", &format!("field `{field}`"), expect]);
    }
    // Rotor drag needs the rotors' speed (a vehicle without propeller spin may leave k_f out).
    let s = Scratch::new();
    s.edit_vehicle("prop_inertia_kgm2 = 1.1e-7", "prop_inertia_kgm2 = 0.0");
    s.edit_vehicle(
        "thrust_coefficient_n_per_radps2 = 2.2e-8",
        "thrust_coefficient_n_per_radps2 = 0.0",
    );
    let p = s.write("ok.toml", SCENARIO);
    assert_input_error(
        &p,
        &[
            "cf.toml:",
            "field `drag.rotor_kg_per_rad`",
            "expected rotors.thrust_coefficient_n_per_radps2 > 0",
        ],
    );
}

#[test]
fn a_velocity_command_vehicle_refuses_a_fault_detector() {
    let path = std::path::Path::new("vehicles/tello.toml");
    let text = std::fs::read_to_string(path).unwrap()
        + "\n[controller.fault]\nwindow_s = 0.01\nmin_loss = 0.7\nmax_angle_deg = 30.0\npersistence_s = 0.06\nrespond_after_s = 0.15\nrespond = true\ndescent_mps = 0.3\ndescent_gain_per_s = 5.0\n";
    let e = fcr::config::parse_vehicle(path, text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("controller.fault") && e.contains("velocity-command"),
        "{e}"
    );
}

#[test]
fn a_mocap_latency_beyond_the_estimators_history_is_refused() {
    let path = std::path::Path::new("vehicles/crazyflie2.toml");
    // The file without a latency of its own (if it sets one), then with the one under test.
    let text: String = std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("mocap_latency_s"))
        .map(|l| format!("{l}\n"))
        .collect();
    let gain = "mocap_attitude_gain = 0.05";
    assert!(text.contains(gain));
    let with = |latency: &str| text.replace(gain, &format!("{gain}\nmocap_latency_s = {latency}"));
    assert!(fcr::config::parse_vehicle(path, with("0.018")).is_ok());
    for bad in ["0.5", "-0.01"] {
        let e = fcr::config::parse_vehicle(path, with(bad))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("crazyflie2.toml")
                && e.contains("controller.estimator.mocap_latency_s")
                && e.contains("[0, 0.1] s"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn an_imu_off_the_airframe_or_at_nan_names_its_component() {
    for (to, component, got) in [
        ("position_m = [0.0, nan, 0.0]", "imu.position_m[1]", "NaN"),
        ("position_m = [0.0, 0.0, 3.0]", "imu.position_m[2]", "3"),
    ] {
        let s = Scratch::new();
        s.edit_vehicle("position_m = [0.0, 0.0, 0.0]", to);
        let p = s.write("bad.toml", SCENARIO);
        assert_input_error(
            &p,
            &[
                "cf.toml:",
                &format!("field `{component}`"),
                "within ±1 m",
                got,
            ],
        );
    }
}
