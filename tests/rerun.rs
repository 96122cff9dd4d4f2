//! Rerun output checked with the real `rerun` CLI (rerun-sdk 0.36.3 from PyPI): saved files
//! verify and hold the expected entities; streaming to a real `rerun --serve-grpc` gives the
//! same; a dead gRPC sink costs a warning, not the run.
//!
//! Without the CLI on PATH these tests say so and skip; under CI (`CI=true`) they fail instead.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{fcr, free_port, rerun_cli, start_server, verify};

/// Entity paths of the recording (not the blueprint) in a file, from `rerun rrd stats`.
fn entities(cli: &str, file: &Path) -> BTreeSet<String> {
    let o = Command::new(cli)
        .args(["rrd", "stats"])
        .arg(file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let section = text
        .split("Num chunks per entity")
        .nth(1)
        .expect("stats list entities");
    section
        .lines()
        .skip(2)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split(':').next())
        .map(|p| p.trim().to_string())
        .filter(|p| p.starts_with("/world") || p.starts_with("/plots") || p == "/events")
        .collect()
}

const EXPECTED: &[&str] = &[
    "/world",
    "/world/ground",
    "/world/obstacles/pole",
    "/world/mission/goal",
    "/world/vehicle",
    "/world/vehicle/body",
    "/world/vehicle/rotor0",
    "/world/vehicle/rotor3",
    "/world/vehicle/thrust",
    "/world/trajectory",
    "/world/setpoint",
    "/world/contacts/0",
    "/world/contacts/0/normal",
    "/plots/position/actual",
    "/plots/position/setpoint",
    "/plots/attitude/actual",
    "/plots/attitude/target",
    "/plots/rotors/command",
    "/plots/rotors/delivered",
    "/plots/contact/force",
    "/plots/contact/recovery_phase",
    "/plots/imu/accel",
    "/plots/imu/gyro",
    "/plots/imu/thrust_command",
    "/plots/detector/statistic",
    "/plots/detector/threshold",
    "/world/poc/0",
    "/world/poc/0/repulsive_field",
    "/events",
];

#[test]
fn saved_file_verifies_and_holds_the_scene() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("headon.rrd");
    let o = fcr(&[
        "run",
        "scenarios/cf_pole_headon.toml",
        "--json",
        "--rerun",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    verify(&cli, &file, true);
    let got = entities(&cli, &file);
    for e in EXPECTED {
        assert!(got.contains(*e), "missing entity {e}; file has {got:?}");
    }
    // Logging never changes the outcome.
    let plain = fcr(&["run", "scenarios/cf_pole_headon.toml", "--json"]);
    assert_eq!(
        o.stdout, plain.stdout,
        "JSON with --rerun must equal the JSON without"
    );
}

#[test]
fn a_motor_failure_marks_the_broken_rotor_and_the_fault() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("failure.rrd");
    let o = fcr(&[
        "run",
        "scenarios/cf_motor_failure.toml",
        "--rerun",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    verify(&cli, &file, true);
    let got = entities(&cli, &file);
    for e in ["/world/damage/M1", "/world/fault/M1", "/events"] {
        assert!(got.contains(e), "missing entity {e}; file has {got:?}");
    }
    let print = Command::new(&cli)
        .args(["rrd", "print", "-vvv"])
        .arg(&file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&print.stdout);
    assert!(
        text.contains("ROTOR M1: motor failed") && text.contains("FAULT DETECTED: rotor M1"),
        "the events name the failure and the fault"
    );
    // And what a response could still reach from there: level and still at 1 m, two rotors'
    // thrust stops the fall.
    assert!(
        text.contains("REACH: within the reach of the two rotors that hold the weight"),
        "the events say what was within reach"
    );
}

#[test]
fn a_ten_second_run_stays_under_ten_megabytes() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hover.rrd");
    let o = fcr(&[
        "run",
        "scenarios/cf_hover.toml",
        "--rerun",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let size = std::fs::metadata(&file).unwrap().len();
    assert!(size > 100_000, "suspiciously small recording: {size} bytes");
    assert!(size < 10_000_000, "10 s recording is {size} bytes");
}

#[test]
fn streaming_to_a_real_grpc_server_gives_the_same_entities() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let live = dir.path().join("live.rrd");
    let port = free_port();
    // In its own process group: `rerun` from pip is a wrapper around the real binary, and the
    // interrupt must reach both.
    let mut server = start_server(&cli, port, Some(&live));
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let o = fcr(&["run", "scenarios/cf_pole_headon.toml", "--rerun", &url]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("warning"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The server writes what it received on its own time: wait until the file stops growing,
    // then stop the server politely so that it finishes the file.
    let t0 = Instant::now();
    let mut last = (0, Instant::now());
    loop {
        let size = std::fs::metadata(&live).map_or(0, |m| m.len());
        if size != last.0 {
            last = (size, Instant::now());
        } else if size > 0 && last.1.elapsed() > Duration::from_millis(700) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the server wrote no file"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let group = format!("-{}", server.0.id());
    Command::new("kill")
        .args(["-INT", "--", &group])
        .status()
        .unwrap();
    let t0 = Instant::now();
    while server.0.try_wait().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "rerun server did not stop"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // The server writes what it receives as a stream and ends it without the footer (manifest)
    // that a file sink writes, so the footer check does not apply; every chunk is verified.
    verify(&cli, &live, false);
    let saved = dir.path().join("saved.rrd");
    assert!(
        fcr(&[
            "run",
            "scenarios/cf_pole_headon.toml",
            "--rerun",
            saved.to_str().unwrap()
        ])
        .status
        .success()
    );
    assert_eq!(entities(&cli, &live), entities(&cli, &saved));
}

#[test]
fn a_dead_grpc_sink_warns_and_the_run_completes() {
    let port = free_port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let t0 = Instant::now();
    let o = fcr(&[
        "run",
        "scenarios/cf_pole_headon.toml",
        "--json",
        "--rerun",
        &url,
    ]);
    let took = t0.elapsed();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning") && err.contains(&url), "{err}");
    assert!(took < Duration::from_secs(20), "took {took:?}");
    let plain = fcr(&["run", "scenarios/cf_pole_headon.toml", "--json"]);
    assert_eq!(o.stdout, plain.stdout);
}

#[test]
fn bad_sinks_fail_cleanly() {
    let o = fcr(&["run", "scenarios/cf_hover.toml", "--rerun", "out.txt"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains(".rrd"));
    // `spawn` without a viewer on PATH says how to install one.
    let o = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(["run", "scenarios/cf_hover.toml", "--rerun", "spawn"])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("pip install rerun-sdk"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // A file in a directory that does not exist: an input error, before anything flies.
    let o = fcr(&[
        "run",
        "scenarios/cf_hover.toml",
        "--rerun",
        "/nonexistent/dir/x.rrd",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/dir/x.rrd"));
}

#[test]
fn a_sweep_sends_selected_runs_and_a_summary_to_one_file() {
    let Some(cli) = rerun_cli() else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sweep.rrd");
    let o = fcr(&[
        "sweep",
        "scenarios/sweep_cf_pole.toml",
        "--runs",
        "8",
        "--out",
        dir.path().join("out").to_str().unwrap(),
        "--rerun",
        file.to_str().unwrap(),
        "--rerun-runs",
        "every:4",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    verify(&cli, &file, true);
    let print = Command::new(&cli)
        .args(["rrd", "print"])
        .arg(&file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&print.stdout);
    for id in [
        "sweep_cf_pole-run0-",
        "sweep_cf_pole-run4-",
        "sweep_cf_pole-summary",
    ] {
        assert!(text.contains(id), "no recording {id}");
    }
    assert!(
        !text.contains("sweep_cf_pole-run1-"),
        "run 1 was not selected"
    );
    // The summary draws every run's path by outcome and outcome against impact speed.
    for entity in [
        "/world/runs/",
        "/world/contacts/",
        "/envelope/outcome/",
        "/envelope/run_index",
    ] {
        assert!(text.contains(entity), "no {entity} in the summary");
    }
}
