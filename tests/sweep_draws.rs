//! Monte Carlo sweeps: what the varied values may be, and how a run whose drawn values are
//! refused is written and named.

mod common;

use std::path::Path;

use common::fcr;
use common::sweeps::{SCENARIO, sorted_rows, sweep_of};

#[test]
fn a_whole_number_is_varied_only_over_whole_values() {
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string("scenarios/cf_motor_failure.toml")
        .unwrap()
        .replace(
            "../vehicles/",
            &format!("{}/vehicles/", std::env::current_dir().unwrap().display()),
        )
        .replace("runs = 100", "runs = 4");
    let sweep = |vary: &str| {
        let p = tmp.path().join("mf.toml");
        std::fs::write(&p, format!("{base}{vary}\n")).unwrap();
        let out = tmp.path().join("o");
        let _ = std::fs::remove_dir_all(&out);
        (
            fcr(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]),
            out,
        )
    };
    // A continuous draw of the rotor number would be rounded behind the user's back.
    let (o, _) = sweep(r#""motor_failure.rotor" = { dist = "uniform", min = 1.0, max = 4.0 }"#);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("mf.toml:") && err.contains("motor_failure.rotor") && err.contains("choice"),
        "{err}"
    );
    // A choice of whole values: each run fails the rotor its row names.
    let (o, out) = sweep(r#""motor_failure.rotor" = { dist = "choice", values = [2, 3] }"#);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rd = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (varied, broken) = (col("motor_failure.rotor"), col("fault_rotor"));
    for r in rd.records() {
        let r = r.unwrap();
        let rotor: f64 = r[varied].parse().unwrap();
        assert!(rotor == 2.0 || rotor == 3.0, "{rotor}");
        assert_eq!(r[broken].parse::<f64>().unwrap(), rotor, "{r:?}");
    }
}

#[test]
fn a_run_refused_for_its_drawn_values_names_the_line_the_user_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    let vehicle = std::fs::canonicalize("vehicles/crazyflie2.toml").unwrap();
    let text = format!(
        "vehicle = {:?}\nduration_s = 1.0\n\n[start]\nposition_m = [0.0, 0.0, 1.0]\n\n[mission]\ngoal_m = [3.0, 0.0, 1.0]\ncruise_speed_mps = 1.0\n\n[monte_carlo]\nruns = 8\nbase_seed = 7\n\n[monte_carlo.vary]\n\"start.position_m[2]\" = {{ dist = \"uniform\", min = -1.0, max = -0.5 }}\n",
        vehicle.display().to_string()
    );
    let p = tmp.path().join("mc.toml");
    std::fs::write(&p, text).unwrap();
    let out = tmp.path().join("o");
    let o = fcr(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    // Every row written, and the sweep an input error that counts them.
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("error: 8 of 8 runs could not fly"),
        "{stderr}"
    );
    let mut rd = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let h = rd.headers().unwrap().clone();
    let e = h.iter().position(|c| c == "error").unwrap();
    let mut n = 0;
    for r in rd.records() {
        let err = r.unwrap()[e].to_string();
        assert!(
            err.contains("mc.toml:5:") && err.contains("below the ground"),
            "{err}"
        );
        n += 1;
    }
    assert_eq!(n, 8);
}

/// A run's scenario: the varied values in it and nothing else changed, whatever the sweeps
/// read before it on the same thread (the files' tables are kept per thread and text).
#[test]
fn a_run_holds_its_varied_values_and_the_files_otherwise() {
    use fcr::sweep::{sample_params, scenario_with, scenario_with_overrides};
    let pole = fcr::load_scenario(Path::new(SCENARIO)).unwrap();
    let wall = fcr::load_scenario(Path::new("scenarios/envelope_cf_wall.toml")).unwrap();
    for sc in [&pole, &wall, &pole] {
        let mc = sc.monte_carlo.as_ref().unwrap();
        let values = sample_params(mc, 7);
        let run = scenario_with(sc, &values).unwrap();
        let i = mc
            .vary
            .iter()
            .position(|(p, _)| p == "mission.cruise_speed_mps")
            .unwrap();
        assert_eq!(run.mission.cruise_speed, values[i]);
        assert_ne!(run.mission.cruise_speed, sc.mission.cruise_speed);
        // The obstacles are the file's (their varied placements aside): a pole stays a pole.
        assert_eq!(run.obstacles.len(), sc.obstacles.len());
        for (a, b) in run.obstacles.iter().zip(&sc.obstacles) {
            assert_eq!(
                std::mem::discriminant(&a.kind),
                std::mem::discriminant(&b.kind)
            );
            assert_eq!(a.material, b.material);
        }
        assert_eq!(run.vehicle.params, sc.vehicle.params);
        assert_eq!(run.monte_carlo, sc.monte_carlo);
        assert_eq!(run.duration_s, sc.duration_s);
    }
    // A vehicle field: the vehicle file read again with it; the stack keeps the file's model.
    let heavy = scenario_with_overrides(
        &pole,
        &[("vehicle.body.mass_kg", toml::Value::Float(0.030))],
    )
    .unwrap();
    assert_eq!(heavy.vehicle.params.body.mass_kg, 0.030);
    assert_eq!(
        heavy.nominal_airframe.as_ref().unwrap().mass,
        pole.vehicle.params.body.mass_kg
    );
    // A value set in the Monte Carlo table is checked again.
    let e = scenario_with_overrides(&pole, &[("monte_carlo.runs", toml::Value::Integer(0))])
        .unwrap_err()
        .to_string();
    assert!(e.contains("monte_carlo.runs"), "{e}");
    // An element of an array an override set is the override's, not the file's line.
    let nan = toml::Value::Array([0.0, f64::NAN, 1.0].map(toml::Value::Float).to_vec());
    let e = scenario_with_overrides(&pole, &[("start.position_m", nan)]).unwrap_err();
    assert!(
        e.location.is_none()
            && e.to_string()
                .contains("field `start.position_m[1]`: (set by an override)"),
        "{e}"
    );
}

/// The text of [`SCENARIO`] with its vehicle path made absolute, to write elsewhere.
fn sweep_text() -> String {
    std::fs::read_to_string(SCENARIO).unwrap().replace(
        "vehicle = \"../",
        &format!(
            "vehicle = \"{}/",
            std::env::current_dir().unwrap().display()
        ),
    )
}

#[test]
fn check_reads_the_runs_draws_and_names_a_value_refused_within_a_range() {
    // A physics rate drawn from 1000 to 2000 Hz: both ends divide by every loop rate of the
    // vehicle, almost no value between them does.
    let tmp = tempfile::tempdir().unwrap();
    let text = sweep_text()
        .replacen("seed = 1\n", "seed = 1\nphysics_hz = 1000.0\n", 1)
        .replace(
            "\"start.yaw_deg\" = { dist = \"uniform\", min = -45.0, max = 45.0 }",
            "\"physics_hz\" = { dist = \"uniform\", min = 1000.0, max = 2000.0 }",
        );
    assert!(
        text.contains("\"physics_hz\" = {") && text.contains("physics_hz = 1000.0"),
        "the scenario's lines moved"
    );
    let sc = tmp.path().join("rates.toml");
    std::fs::write(&sc, text).unwrap();
    let o = fcr(&["check", sc.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("[monte_carlo.vary] run 0 draws ")
            && err.contains("`physics_hz` = 1")
            && err.contains("does not divide the physics rate")
            && err.contains("of the first 1000 runs draw values the scenario refuses"),
        "{err}"
    );
    assert!(!err.contains("can draw"), "the ends fly: {err}");
    // The bundled sweep passes, and says how many runs' draws it read.
    let o = fcr(&["check", SCENARIO]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("the first 1000 runs' draws valid"),
        "{out}"
    );
}

#[test]
fn runs_whose_drawn_values_are_refused_are_written_and_make_the_sweep_an_input_error() {
    // A range that crosses the field's bound: the runs that draw a negative speed cannot fly.
    let tmp = tempfile::tempdir().unwrap();
    let text = sweep_text().replace("min = 0.5, max = 2.5", "min = -2.5, max = 2.5");
    assert!(
        text.contains("min = -2.5"),
        "the scenario's speed range moved"
    );
    let sc = tmp.path().join("crossing.toml");
    std::fs::write(&sc, text).unwrap();
    // `fcr check` says so before anything flies: the range's end is refused.
    let o = fcr(&["check", sc.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains(
                "[monte_carlo.vary] can draw `mission.cruise_speed_mps` = -2.5 (its min)"
            ),
        "{err}"
    );
    assert!(fcr(&["check", SCENARIO]).status.success());
    let out = tmp.path().join("out");
    let o = sweep_of(sc.to_str().unwrap(), "8", &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let rows = sorted_rows(&out);
    assert_eq!(rows.len(), 9, "every run written");
    let refused = rows[1..]
        .iter()
        .filter(|r| r.contains("mission.cruise_speed_mps"))
        .count();
    assert!(refused > 0 && refused < 8, "{refused} of 8 refused");
    assert!(
        err.contains(&format!("error: {refused} of 8 runs could not fly"))
            && err.contains("field `mission.cruise_speed_mps`"),
        "{err}"
    );
    // The message keeps its punctuation (a comma would split the CSV cell).
    assert!(!rows.iter().any(|r| r.contains("  got")), "{rows:?}");
    assert!(out.join("summary.json").is_file());
}
