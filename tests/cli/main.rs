//! The `fcr` binary: output contracts, determinism, and clear errors for bad input.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod scenario_inputs;
mod vehicle_inputs;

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
    assert!(
        !text.contains("fault ") && !text.contains("landing "),
        "{text}"
    );
    // A lost rotor: the summary says which, when it was named and how it landed, as the JSON
    // does.
    let o = fcr(&["run", "scenarios/cf_motor_failure.toml"]);
    let text = stdout(&o);
    let json: serde_json::Value =
        serde_json::from_slice(&fcr(&["run", "scenarios/cf_motor_failure.toml", "--json"]).stdout)
            .unwrap();
    let f = &json["fault"];
    let named = format!(
        "fault      rotor {} named at {:.3} s ({:.0} ms after its break",
        f["rotor"],
        f["t_s"].as_f64().unwrap(),
        1e3 * f["latency_s"].as_f64().unwrap()
    );
    let landed = format!(
        "landing    first ground touch after the break at {:.2} m/s",
        json["landing_speed_mps"].as_f64().unwrap()
    );
    assert!(
        text.contains("rotor      1 broken at 1.000 s (failure)")
            && text.contains(&named)
            && text.contains(&landed),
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
        (
            vec!["--rerun", "no/such/dir/r.rrd"],
            "--rerun: no/such/dir/r.rrd: its directory no/such/dir does not exist",
        ),
    ] {
        let mut all = vec!["run", "scenarios/cf_hover.toml"];
        all.extend(&args);
        let o = fcr(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    // The same before a sweep or a reconstruction flies anything; a file where a
    // reconstruction's directory should be.
    let s = Scratch::new();
    let log = s.write(
        "log.csv",
        "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,9.8\n",
    );
    let dir_rrd = log.with_file_name("d.rrd");
    std::fs::create_dir(&dir_rrd).unwrap();
    let out = log.with_file_name("out");
    let (log, dir_rrd, out) = (
        log.to_str().unwrap(),
        dir_rrd.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    for (args, expect) in [
        (
            vec![
                "sweep",
                "scenarios/sweep_cf_pole.toml",
                "--runs",
                "1",
                "--out",
                out,
                "--rerun",
                dir_rrd,
            ],
            "d.rrd: is a directory",
        ),
        (
            vec![
                "reconstruct",
                log,
                "--vehicle",
                "vehicles/crazyflie2.toml",
                "--impact",
                "0.0",
                "--radius",
                "0.03",
                "--out",
                log,
            ],
            "is a file; expected a directory for the reconstruction",
        ),
    ] {
        let o = fcr(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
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
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["survived"], true, "{out}");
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
fn an_overflowing_drag_ends_the_run_as_diverged_instead_of_freezing_the_vehicle() {
    let s = Scratch::new();
    s.edit_vehicle(
        "quadratic_n_per_mps2 = [0.0, 0.0, 0.0]",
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

/// An output that cannot be written (a full disk) is an error, exit 1, with a message: not a
/// panic (101). Files are written before anything is printed.
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        let _ = writeln!(std::io::stderr(), "SKIPPED: no /dev/full on this machine");
        return;
    };
    let o = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(["check", "scenarios/cf_hover.toml"])
        .stdout(full)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}: {err}", o.status);
    assert!(
        err.contains("error: failed printing to stdout") && !err.contains("panicked"),
        "{err}"
    );
}

/// Flags out of their range are input errors, named: a run index no sweep holds, a bench of no
/// steps, flight logs named where there are none.
#[test]
fn flags_out_of_range_are_input_errors() {
    for (args, expect) in [
        (
            vec![
                "run",
                "scenarios/sweep_cf_pole.toml",
                "--sweep-run",
                "100000000",
            ],
            "expected an index from 0 to 99999999",
        ),
        (
            vec!["bench", "scenarios/cf_hover.toml", "--steps", "0"],
            "0 is not in 1000..=100000000",
        ),
        (
            vec!["sweep", "scenarios/sweep_cf_pole.toml", "--jobs", "1025"],
            "1025 is not in 0..=1024",
        ),
        (
            vec![
                "reproduce",
                "--quick",
                "--logs",
                "no/such/logs",
                "--no-readme",
            ],
            "--logs no/such/logs: not found",
        ),
        (
            vec!["calibrate", "--logs", "no/such/logs", "--out", "/dev/null"],
            "--logs no/such/logs: not found",
        ),
        (
            vec![
                "reproduce",
                "--quick",
                "--scenarios",
                "no/such/dir",
                "--no-readme",
            ],
            "--scenarios no/such/dir: not a directory",
        ),
        (
            vec!["calibrate", "--out", "scenarios"],
            "--out scenarios: expected the path of a Markdown file",
        ),
        (
            vec!["calibrate", "--logs", "scenarios", "--out", "/dev/null"],
            "--logs scenarios: holds none of the real flight logs; expected cf_real_02.csv, cf_real_09.csv",
        ),
    ] {
        let o = fcr(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}
