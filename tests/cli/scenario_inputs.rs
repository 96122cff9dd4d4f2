//! Scenario files the `fcr` binary refuses, each with an error naming the file, the line, the
//! field and what was expected.

use super::*;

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
        // A key the distribution does not take, and a number where a table belongs.
        (
            r#""mission.cruise_speed_mps" = { dist = "uniform", min = 0.5, max = 1.0, values = [1.0] }"#,
            "the uniform distribution has no `values`",
        ),
        (
            r#""mission.cruise_speed_mps" = 5.0"#,
            "expected a distribution table",
        ),
    ] {
        let p = s.write("mc.toml", &mc(vary));
        assert_input_error(&p, &["mc.toml:", "monte_carlo.vary", expect]);
    }
    // A refused entry is located at its own line, not at the table's header.
    let text = mc(r#""mission.cruise_speed_mps" = { dist = "uniform", min = 2.0, max = 1.0 }"#);
    let line = 1 + text
        .lines()
        .position(|l| l.starts_with("\"mission.cruise_speed_mps\""))
        .unwrap();
    let p = s.write("mc.toml", &text);
    assert_input_error(&p, &[&format!("mc.toml:{line}:1:"), "max 1 is below min 2"]);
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
    // Each component below the bound, the wind itself not.
    let p = s.write(
        "gale.toml",
        &format!("{SCENARIO}\n[wind]\nvelocity_mps = [99.0, 99.0, 0.0]\n"),
    );
    assert_input_error(
        &p,
        &[
            "gale.toml:",
            "field `wind.velocity_mps`",
            "below 100 m/s, got 140.0 m/s",
        ],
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

/// The scenario file at `path` with the top-level `keys` added, parsed.
fn parse_with(path: &Path, keys: &str) -> Result<fcr::Scenario, fcr::error::InputError> {
    let text = std::fs::read_to_string(path).unwrap().replacen(
        "[start]",
        &format!("{keys}\n\n[start]"),
        1,
    );
    fcr::config::parse_scenario(path, &text)
}

#[test]
fn a_fault_oracle_without_a_fault_response_is_refused() {
    let path = Path::new("scenarios/tello_wall_0.toml");
    let e = parse_with(path, "fault_oracle = true")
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
    let path = Path::new("scenarios/cf_motor_failure.toml");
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
        let e = parse_with(path, keys).unwrap_err().to_string();
        assert!(
            e.contains("cf_motor_failure.toml")
                && e.contains("fault_oracle_delay_s")
                && e.contains(expected),
            "{keys}: {e}"
        );
    }
    let sc = parse_with(path, "fault_oracle = true\nfault_oracle_delay_s = 0.05").unwrap();
    assert_eq!(sc.fault_oracle_delay_s, 0.05);
}

#[test]
fn a_missing_table_and_a_seed_beyond_64_bits_are_named() {
    let s = Scratch::new();
    // The scenario without its [start] table: named, not the file's first key.
    let start = SCENARIO.find("[start]").unwrap();
    let end = start + SCENARIO[start..].find("\n\n").unwrap();
    let p = s.write(
        "nostart.toml",
        &format!("{}{}", &SCENARIO[..start], &SCENARIO[end..]),
    );
    assert_input_error(
        &p,
        &[
            "nostart.toml:1:1",
            "field `start`",
            "is required and missing",
        ],
    );
    // A base seed TOML cannot hold: at its value, with the range.
    let p = s.write(
        "seed.toml",
        &format!("{SCENARIO}\n[monte_carlo]\nruns = 4\nbase_seed = 9223372036854775808\n"),
    );
    assert_input_error(
        &p,
        &[
            "field `monte_carlo.base_seed`",
            "expected an integer of at most 9223372036854775807",
        ],
    );
}
