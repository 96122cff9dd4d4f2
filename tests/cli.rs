//! The `fcr` binary: output contracts, determinism, and clear errors for bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fcr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args)
        .output()
        .expect("fcr runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn json_has_the_contract_fields_and_is_byte_identical_for_a_seed() {
    let a = fcr(&["run", "scenarios/cf_pole_headon.toml", "--json"]);
    assert!(a.status.success(), "{}", stderr(&a));
    let b = fcr(&["run", "scenarios/cf_pole_headon.toml", "--json"]);
    assert_eq!(
        a.stdout, b.stdout,
        "same scenario and seed must give identical JSON"
    );
    let text = stdout(&a);
    assert_eq!(text.trim().lines().count(), 1, "exactly one JSON object");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "scenario",
        "seed",
        "survived",
        "reached_goal",
        "flight_time_s",
        "crash_reason",
        "collisions",
    ] {
        assert!(v.get(key).is_some(), "missing `{key}`");
    }
    assert_eq!(v["scenario"], "cf_pole_headon");
    assert_eq!(v["seed"], 1);
    let c = &v["collisions"][0];
    for key in ["t", "obstacle", "part", "speed", "point"] {
        assert!(c.get(key).is_some(), "collision missing `{key}`");
    }
    // Another seed gives another run.
    let c = fcr(&[
        "run",
        "scenarios/cf_pole_headon.toml",
        "--json",
        "--seed",
        "7",
    ]);
    assert!(c.status.success());
    let v7: serde_json::Value = serde_json::from_str(&stdout(&c)).unwrap();
    assert_eq!(v7["seed"], 7);
    assert_ne!(a.stdout, c.stdout);
}

#[test]
fn every_bundled_scenario_checks() {
    for entry in std::fs::read_dir("scenarios").unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let o = fcr(&["check", path.to_str().unwrap()]);
            assert!(o.status.success(), "{}: {}", path.display(), stderr(&o));
        }
    }
}

#[test]
fn readable_summary_by_default() {
    let o = fcr(&["run", "scenarios/cf_hover.toml"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(
        text.contains("cf_hover") && text.contains("survived"),
        "{text}"
    );
}

/// A scratch directory with a copy of a vehicle file and a scenario that uses it.
struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("vehicles")).unwrap();
        std::fs::copy(
            "vehicles/crazyflie2.toml",
            dir.path().join("vehicles/cf.toml"),
        )
        .unwrap();
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn edit_vehicle(&self, from: &str, to: &str) {
        let p = self.path("vehicles/cf.toml");
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(from), "vehicle file has no `{from}`");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    }
}

const SCENARIO: &str = r#"vehicle = "vehicles/cf.toml"
duration_s = 2.0

[start]
position_m = [0.0, 0.0, 1.0]

[mission]
goal_m = [2.0, 0.0, 1.0]
cruise_speed_mps = 1.0

[[obstacles]]
type = "pole"
base_m = [1.0, 0.0]
radius_m = 0.03
height_m = 2.0
"#;

/// Run `fcr check` and `fcr run` on `path`; both must exit 2 with every `needle` in the message.
fn assert_input_error(path: &Path, needles: &[&str]) {
    for cmd in ["check", "run"] {
        let o = fcr(&[cmd, path.to_str().unwrap()]);
        let err = stderr(&o);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{cmd}: expected exit 2, got {:?}: {err}",
            o.status
        );
        assert!(
            o.stdout.is_empty(),
            "{cmd}: nothing on stdout for bad input"
        );
        for n in needles {
            assert!(err.contains(n), "{cmd}: message lacks `{n}`:\n{err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn the_scratch_scenario_is_valid() {
    let s = Scratch::new();
    let p = s.write("ok.toml", SCENARIO);
    let o = fcr(&["check", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn missing_vehicle_file() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace("vehicles/cf.toml", "vehicles/nope.toml"),
    );
    assert_input_error(
        &p,
        &["bad.toml:1:11", "field `vehicle`", "nope.toml", "not found"],
    );
}

#[test]
fn unknown_field() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace(
            "cruise_speed_mps = 1.0",
            "cruise_speed_mps = 1.0\ncruise_sped = 2.0",
        ),
    );
    assert_input_error(
        &p,
        &[
            "bad.toml:10:1",
            "field `mission.cruise_sped`",
            "unknown field",
        ],
    );
}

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
fn pole_of_zero_radius() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace("radius_m = 0.03", "radius_m = 0.0"),
    );
    assert_input_error(
        &p,
        &["bad.toml:14:12", "field `obstacles[0].radius_m`", "> 0"],
    );
}

#[test]
fn goal_inside_an_obstacle() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace("goal_m = [2.0, 0.0, 1.0]", "goal_m = [1.0, 0.01, 1.0]"),
    );
    assert_input_error(
        &p,
        &[
            "bad.toml:8:10",
            "field `mission.goal_m`",
            "inside obstacle `pole0`",
        ],
    );
}

#[test]
fn malformed_toml() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace("duration_s = 2.0", "duration_s = = 2.0"),
    );
    assert_input_error(&p, &["bad.toml:2:"]);
}

#[test]
fn wrong_type_and_rate_that_does_not_divide() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &SCENARIO.replace("duration_s = 2.0", "duration_s = \"long\""),
    );
    assert_input_error(&p, &["bad.toml:2:14", "field `duration_s`"]);
    let p = s.write(
        "bad2.toml",
        &SCENARIO.replace("duration_s = 2.0", "duration_s = 2.0\nphysics_hz = 1500.0"),
    );
    assert_input_error(
        &p,
        &[
            "cf.toml:",
            "field `imu.rate_hz`",
            "does not divide",
            "1500",
            "physics_hz in the scenario that every rate of the vehicle file divides: a multiple of 1000 Hz",
        ],
    );
}

#[test]
fn missing_scenario_file() {
    let o = fcr(&["run", "scenarios/does_not_exist.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does_not_exist.toml"));
}

#[test]
fn controllers_crate_has_no_physics_dependency() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args([
            "tree",
            "-p",
            "fcr-controllers",
            "--edges",
            "normal,build,dev",
            "--prefix",
            "none",
        ])
        .output()
        .expect("cargo tree runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let tree = stdout(&o);
    assert!(tree.contains("nalgebra"), "unexpected tree:\n{tree}");
    for banned in ["rapier", "parry"] {
        assert!(
            !tree.contains(banned),
            "fcr-controllers depends on {banned}:\n{tree}"
        );
    }
}

#[test]
fn bad_detector_flags_are_input_errors() {
    for args in [
        [
            "run",
            "scenarios/cf_hover.toml",
            "--detector-data",
            "sideways",
        ],
        ["run", "scenarios/cf_hover.toml", "--detector", "psychic"],
        [
            "sweep",
            "scenarios/sweep_cf_pole.toml",
            "--detector-data",
            "x",
        ],
    ] {
        let o = fcr(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = stderr(&o);
        assert!(err.contains("--detector"), "{args:?}: {err}");
        assert!(err.contains("expected"), "{args:?}: {err}");
    }
}

#[test]
fn output_paths_that_cannot_be_written_are_input_errors() {
    for (args, expect) in [
        (
            vec!["--flight-log", "scenarios"],
            "scenarios: is a directory; expected the path of a CSV file",
        ),
        (
            vec!["--flight-log", "no/such/dir/f.csv"],
            "its directory no/such/dir does not exist",
        ),
        (
            vec!["--rerun", "rerun+http://:9876/proxy"],
            "expected a host in rerun+http://HOST:PORT/proxy",
        ),
        (
            vec!["--rerun", "rerun+http://127.0.0.1:0/proxy"],
            "expected a port 1-65535",
        ),
    ] {
        let mut all = vec!["run", "scenarios/cf_hover.toml"];
        all.extend(&args);
        let o = fcr(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
fn bad_motor_failure_and_damage_fields_name_their_line() {
    let s = Scratch::new();
    let p = s.write(
        "bad.toml",
        &format!("{SCENARIO}\n[motor_failure]\nrotor = 5\nat_s = 1.0\n"),
    );
    assert_input_error(
        &p,
        &["bad.toml:18:9", "field `motor_failure.rotor`", "1-4", "5"],
    );
    let p = s.write(
        "bad.toml",
        &format!("{SCENARIO}\n[motor_failure]\nrotor = 2\nat_s = -1.0\n"),
    );
    assert_input_error(&p, &["bad.toml:19:8", "field `motor_failure.at_s`", ">= 0"]);
    let p = s.write(
        "bad.toml",
        &format!("{SCENARIO}\n[motor_failure]\nrotor = 2\nat_s = 3.0\n"),
    );
    assert_input_error(
        &p,
        &["bad.toml:19:8", "field `motor_failure.at_s`", "run's end"],
    );
    let p = s.write(
        "bad.toml",
        &format!("{SCENARIO}\n[damage]\nenabled = true\nbroken_thrust_fraction = 1.5\n"),
    );
    assert_input_error(
        &p,
        &[
            "bad.toml:19:26",
            "field `damage.broken_thrust_fraction`",
            "[0, 1]",
            "1.5",
        ],
    );
    s.edit_vehicle(
        "break_normal_speed_mps = 1.5",
        "break_normal_speed_mps = 0.0",
    );
    s.edit_vehicle("enabled = false", "enabled = true");
    let p = s.write("bad.toml", SCENARIO);
    assert_input_error(
        &p,
        &["cf.toml:", "field `damage.break_normal_speed_mps`", "> 0"],
    );
    // Damage switched on for a vehicle file without a [damage] table: no breaking speed.
    let tello = std::fs::canonicalize("vehicles/tello.toml").unwrap();
    let text = SCENARIO.replacen(
        "vehicle = \"vehicles/cf.toml\"",
        &format!("vehicle = {:?}", tello.display().to_string()),
        1,
    );
    let p = s.write("tello.toml", &format!("{text}\n[damage]\nenabled = true\n"));
    assert_input_error(
        &p,
        &[
            "tello.toml",
            "field `damage.break_normal_speed_mps`",
            "no breaking speed is given",
        ],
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
            "a finite thrust > 0 (N)",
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
}

#[test]
fn arrays_longer_than_their_field_are_input_errors() {
    // TOML readers fill a fixed-length array from the first elements and drop the rest; a
    // fourth coordinate must be refused, not ignored.
    let s = Scratch::new();
    let p = s.write(
        "long.toml",
        &SCENARIO.replace(
            "position_m = [0.0, 0.0, 1.0]",
            "position_m = [0.0, 0.0, 1.0, 2.0]",
        ),
    );
    assert_input_error(
        &p,
        &[
            "long.toml:5:",
            "field `start.position_m`",
            "invalid length 4, expected an array of 3 values",
        ],
    );
    let s = Scratch::new();
    s.edit_vehicle(
        r#"spin = ["cw", "ccw", "cw", "ccw"]"#,
        r#"spin = ["cw", "ccw", "cw", "ccw", "cw"]"#,
    );
    let p = s.write("ok.toml", SCENARIO);
    assert_input_error(
        &p,
        &[
            "cf.toml:",
            "field `rotors.spin`",
            "invalid length 5, expected an array of 4",
        ],
    );
}

#[test]
fn a_start_in_the_ground_and_a_run_shorter_than_a_step_are_input_errors() {
    let s = Scratch::new();
    let p = s.write(
        "low.toml",
        &SCENARIO.replace(
            "position_m = [0.0, 0.0, 1.0]",
            "position_m = [0.0, 0.0, 0.0]",
        ),
    );
    assert_input_error(
        &p,
        &[
            "low.toml:5:",
            "field `start.position_m`",
            "into the ground",
            "expected z >=",
        ],
    );
    // Resting on the ground is a start: the Crazyflie reaches 10 mm below its center.
    let p = s.write(
        "rest.toml",
        &SCENARIO.replace(
            "position_m = [0.0, 0.0, 1.0]",
            "position_m = [0.0, 0.0, 0.011]",
        ),
    );
    let o = fcr(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let p = s.write(
        "buried.toml",
        &format!(
            "{SCENARIO}\n[[obstacles]]\ntype = \"wall\"\ncenter_m = [3.0, 0.0, -2.0]\nsize_m = [0.1, 2.0, 2.0]\n"
        ),
    );
    assert_input_error(
        &p,
        &["field `obstacles[1].center_m`", "at or below the ground"],
    );
    let p = s.write(
        "short.toml",
        &SCENARIO.replace("duration_s = 2.0", "duration_s = 1e-9"),
    );
    assert_input_error(
        &p,
        &[
            "short.toml:2:",
            "field `duration_s`",
            "at least one physics step",
        ],
    );
}

#[test]
fn a_motor_without_lag_survives_a_propeller_strike() {
    // tau_s = 0 (a motor that follows its command at once) is valid: a struck propeller is
    // back to speed within the step, not an infinite torque.
    let s = Scratch::new();
    s.edit_vehicle("tau_s = 0.072", "tau_s = 0.0");
    let p = s.write("ok.toml", SCENARIO);
    let o = fcr(&["run", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("\"part\":\"rotor"),
        "a propeller must strike the pole: {out}"
    );
    assert!(!out.contains("diverged"), "{out}");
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
    let text = std::fs::read_to_string(path).unwrap();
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
fn bench_reports_every_figure_as_a_positive_number() {
    let o = fcr(&["bench", "--steps", "3000", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "rapier_step_us",
        "full_step_us",
        "ratio",
        "lockstep_rapier_step_us",
        "lockstep_full_step_us",
        "lockstep_ratio",
        "headless_run_ms",
        "rrd_run_ms",
    ] {
        let v = r[k].as_f64().unwrap_or(f64::NAN);
        assert!(v.is_finite() && v > 0.0, "{k}: {v}");
    }
}

#[test]
fn hostile_numbers_in_sweep_tables_and_missions_are_input_errors() {
    let s = Scratch::new();
    let mc = |vary: &str| {
        format!(
            "{SCENARIO}\n[monte_carlo]\nruns = 4\nbase_seed = 1\n\n[monte_carlo.vary]\n{vary}\n"
        )
    };
    for (vary, expect) in [
        (
            r#""mission.cruise_speed_mps" = { dist = "normal", mean = 1.0, std = 0.1, min = nan }"#,
            "bounds must be numbers",
        ),
        (
            r#""mission.cruise_speed_mps" = { dist = "uniform", min = -1e308, max = 1e308 }"#,
            "too wide",
        ),
        (
            r#""seed" = { dist = "choice", values = [1, 2] }"#,
            "cannot be varied",
        ),
        (
            r#""monte_carlo.base_seed" = { dist = "choice", values = [1, 2] }"#,
            "cannot be varied",
        ),
    ] {
        let p = s.write("mc.toml", &mc(vary));
        assert_input_error(&p, &["mc.toml:", "monte_carlo.vary", expect]);
    }
    let p = s.write(
        "yaw.toml",
        &SCENARIO.replace(
            "cruise_speed_mps = 1.0",
            "cruise_speed_mps = 1.0\nyaw_deg = nan",
        ),
    );
    assert_input_error(&p, &["yaw.toml:", "mission.yaw_deg", "finite"]);
    // Far from the origin rapier's f32 positions are too coarse to fly: refused.
    let p = s.write(
        "far.toml",
        &SCENARIO.replace(
            "position_m = [0.0, 0.0, 1.0]",
            "position_m = [2000.0, 0.0, 1.0]",
        ),
    );
    assert_input_error(&p, &["far.toml:", "start.position_m[0]", "1000 m"]);
    let p = s.write(
        "fast.toml",
        &SCENARIO.replace(
            "position_m = [0.0, 0.0, 1.0]",
            "position_m = [0.0, 0.0, 1.0]\nvelocity_mps = [9000.0, 0.0, 0.0]",
        ),
    );
    assert_input_error(&p, &["fast.toml:", "start.velocity_mps", "diverged"]);
    let p = s.write(
        "gust.toml",
        &format!("{SCENARIO}\n[wind]\nvelocity_mps = [0.0, 0.0, 0.0]\ngust_std_mps = 1e100\n"),
    );
    assert_input_error(&p, &["gust.toml:", "wind.gust_std_mps", "100 m/s"]);
}

#[test]
fn an_overflowing_drag_ends_the_run_as_diverged_instead_of_freezing_the_vehicle() {
    let s = Scratch::new();
    s.edit_vehicle(
        "quadratic_n_per_mps2 = [5.0e-3, 5.0e-3, 1.0e-2]",
        "quadratic_n_per_mps2 = [1e300, 1e300, 1e300]",
    );
    let p = s.write(
        "drag.toml",
        &format!("{SCENARIO}\n[wind]\nvelocity_mps = [5.0, 0.0, 0.0]\n"),
    );
    let o = fcr(&["run", p.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(out["survived"], false, "{out}");
    assert!(
        out["crash_reason"]
            .as_str()
            .is_some_and(|r| r.contains("non-finite force")),
        "{out}"
    );
}

#[test]
fn bench_refuses_a_scenario_shorter_than_one_step_at_once() {
    let s = Scratch::new();
    let p = s.write(
        "short.toml",
        &SCENARIO.replace("duration_s = 2.0", "duration_s = 0.0004"),
    );
    let o = fcr(&["bench", p.to_str().unwrap(), "--steps", "1000", "--json"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("at least one physics step"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_name_clashing_with_a_default_name_points_at_the_written_one() {
    let s = Scratch::new();
    let text = SCENARIO.replace("type = \"pole\"\n", "type = \"pole\"\nname = \"pole1\"\n")
        + "\n[[obstacles]]\ntype = \"pole\"\nbase_m = [1.0, 1.0]\nradius_m = 0.03\nheight_m = 2.0\n";
    let p = s.write("dup.toml", &text);
    assert_input_error(
        &p,
        &[
            "dup.toml:13:",
            "obstacles[0].name",
            "default name of obstacles[1]",
        ],
    );
}

/// A reader that goes away (`fcr run ... | true`) ends the run quietly with the status a shell
/// gives a pipe's writer, not a panic; a socket that goes away is the Rerun client's to report
/// (SIGPIPE stays ignored: tests/interruptions.rs).
#[test]
fn a_closed_stdout_ends_the_run_quietly_with_status_141() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(["run", "scenarios/cf_hover.toml", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(141), "{}: {err}", o.status);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_closed_stderr_ends_an_input_error_quietly_with_status_141() {
    // The error goes to stderr; with its reader gone, the print fails (EPIPE) and the process
    // ends as a pipe's writer does, not with a panic (101).
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "duration_s = \"long\"\n").unwrap();
    // A pipe whose reader is gone before the process starts.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(["run", bad.to_str().unwrap()])
        .stderr(writer)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", o.status);
}

#[test]
fn a_fault_oracle_without_a_fault_response_is_refused() {
    let path = std::path::Path::new("scenarios/tello_wall_0.toml");
    let text = std::fs::read_to_string(path).unwrap().replacen(
        "[start]",
        "fault_oracle = true\n\n[start]",
        1,
    );
    let e = fcr::config::parse_scenario(path, &text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tello_wall_0.toml")
            && e.contains("fault_oracle")
            && e.contains("respond = true"),
        "{e}"
    );
}

#[test]
fn a_fault_oracle_delay_needs_the_oracle_and_a_delay_within_the_run() {
    let path = std::path::Path::new("scenarios/cf_motor_failure.toml");
    let base = std::fs::read_to_string(path).unwrap();
    for (keys, expected) in [
        (
            "fault_oracle_delay_s = 0.05",
            "without `fault_oracle = true`",
        ),
        (
            "fault_oracle = true\nfault_oracle_delay_s = -0.01",
            "got -0.01",
        ),
        (
            "fault_oracle = true\nfault_oracle_delay_s = 6.0",
            "under the run's 6 s",
        ),
    ] {
        let text = base.replacen("[start]", &format!("{keys}\n\n[start]"), 1);
        let e = fcr::config::parse_scenario(path, &text)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cf_motor_failure.toml")
                && e.contains("fault_oracle_delay_s")
                && e.contains(expected),
            "{keys}: {e}"
        );
    }
    let text = base.replacen(
        "[start]",
        "fault_oracle = true\nfault_oracle_delay_s = 0.05\n\n[start]",
        1,
    );
    let sc = fcr::config::parse_scenario(path, &text).unwrap();
    assert_eq!(sc.fault_oracle_delay_s, 0.05);
}
