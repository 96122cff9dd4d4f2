//! Monte Carlo sweeps: reproducible across thread counts and shards, resumable after a kill.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::fcr;
use common::sweeps::{SCENARIO, hostname, sorted_rows, sweep, sweep_of, sweep_runs};

#[test]
fn one_and_two_jobs_give_identical_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    sweep(&a, &["--jobs", "1"]);
    sweep(&b, &["--jobs", "2"]);
    // More jobs than runs (the most a sweep takes): one worker per run, the same rows
    // (thousands of idle workers once took seconds each to start).
    let c = tmp.path().join("c");
    sweep(&c, &["--jobs", "1024"]);
    let ra = sorted_rows(&a);
    assert_eq!(ra.len(), 25);
    assert_eq!(ra, sorted_rows(&b));
    assert_eq!(ra, sorted_rows(&c));
    for f in [
        "summary.json",
        "factors.md",
        "factors.csv",
        "latency.svg",
        "survival_mission_cruise_speed_mps.svg",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["runs"], 24);
    let rate = s["survival"]["rate"].as_f64().unwrap();
    assert!(
        s["survival"]["ci_low"].as_f64().unwrap() <= rate
            && rate <= s["survival"]["ci_high"].as_f64().unwrap()
    );
}

#[test]
fn a_sweep_run_flies_again_exactly_with_sweep_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    sweep(&dir, &[]);
    let rows = sorted_rows(&dir);
    let header: Vec<&str> = rows[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for row in rows[1..].iter().step_by(4) {
        let f: Vec<&str> = row.split(',').collect();
        let o = fcr(&["run", SCENARIO, "--sweep-run", f[0], "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(out["seed"].to_string(), f[col("seed")], "run {}", f[0]);
        assert_eq!(
            out["survived"].to_string(),
            f[col("survived")],
            "run {}",
            f[0]
        );
        let t: f64 = f[col("flight_time_s")].parse().unwrap();
        assert_eq!(out["flight_time_s"].as_f64().unwrap(), t, "run {}", f[0]);
    }
    // Not a sweep, or together with --seed: input errors.
    let o = fcr(&["run", "scenarios/cf_hover.toml", "--sweep-run", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no [monte_carlo] table"));
    let o = fcr(&["run", SCENARIO, "--sweep-run", "0", "--seed", "3"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `fcr sweep` of 60 runs into `dir`.
fn sweep_60(dir: &Path, extra: &[&str]) -> std::process::Output {
    sweep_of(SCENARIO, "60", dir, extra)
}

fn kill_midway(dir: &Path, signal: &str) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args([
            "sweep",
            SCENARIO,
            "--runs",
            "60",
            "--jobs",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until some rows are written, then kill.
    let csv = dir.join("runs.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < 8 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the sweep wrote nothing"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    child.wait().unwrap();
}

#[test]
fn a_killed_sweep_resumes_without_duplicates_or_gaps() {
    let tmp = tempfile::tempdir().unwrap();
    let (killed, whole) = (tmp.path().join("k"), tmp.path().join("w"));
    kill_midway(&killed, "-KILL");
    let partial = sorted_rows(&killed).len() - 1;
    assert!(partial < 60, "the sweep finished before it was killed");
    let o = sweep_60(&killed, &[]);
    assert!(!o.status.success(), "an existing directory needs --resume");
    let o = sweep_60(&killed, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = sweep_60(&whole, &[]);
    assert!(o.status.success());
    assert_eq!(sorted_rows(&killed), sorted_rows(&whole));
}

#[test]
fn sigint_keeps_every_finished_row() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("i");
    kill_midway(&dir, "-INT");
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    assert!(text.ends_with('\n'), "rows are written whole");
    // Ctrl-C stops cleanly: the runs in flight finish and the reports are written.
    assert!(
        dir.join("summary.json").is_file(),
        "no summary after Ctrl-C"
    );
    let rows = sorted_rows(&dir);
    assert!(rows.len() >= 8, "header and at least seven rows");
    // Every kept row equals the same run of an uninterrupted sweep.
    let whole = tmp.path().join("w");
    let o = sweep_60(&whole, &[]);
    assert!(o.status.success());
    let all = sorted_rows(&whole);
    for r in &rows[1..] {
        assert!(
            all.contains(r),
            "row {r} differs from the uninterrupted sweep"
        );
    }
}

/// `--resume` of a 6-run sweep in `dir`, refused as an input error: its stderr.
fn resume_refused(dir: &Path) -> String {
    let o = fcr(&[
        "sweep",
        SCENARIO,
        "--runs",
        "6",
        "--resume",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    err
}

#[test]
fn a_resume_refuses_rows_it_did_not_write_and_a_merge_names_its_gaps() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    sweep_runs(&a, "4", &[]);
    // A row of another shape, then a flag cell no run writes: both refused before any run.
    let csv = a.join("runs.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    // The first row with column `col` set to `v` (the cells hold no quoted commas).
    let with_cell = |col: &str, v: &str| {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let i = lines[0].split(',').position(|c| c == col).unwrap();
        let mut cells: Vec<&str> = lines[1].split(',').collect();
        cells[i] = v;
        lines[1] = cells.join(",");
        lines.join("\n") + "\n"
    };
    for (bad, expect) in [
        (format!("{text}9,oops\n"), "found record with 2 fields"),
        (
            text.replacen(",true,", ",maybe,", 1)
                .replacen(",false,", ",maybe,", 1),
            "holds `maybe`",
        ),
        (
            with_cell("flight_time_s", "-1.3e300"),
            "column `flight_time_s` holds `-1.3e300`: expected a number of zero or more",
        ),
        (
            with_cell("mission.cruise_speed_mps", "inf"),
            "column `mission.cruise_speed_mps` holds `inf`: expected a finite number",
        ),
    ] {
        std::fs::write(&csv, &bad).unwrap();
        let err = resume_refused(&a);
        assert!(
            err.contains(expect) && err.contains("mend or remove"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_to_string(&csv).unwrap(),
            bad,
            "rows untouched"
        );
    }
    // Rows with no fingerprint: nothing says what wrote them.
    std::fs::write(&csv, &text).unwrap();
    std::fs::remove_file(a.join("fingerprint.json")).unwrap();
    let err = resume_refused(&a);
    assert!(err.contains("has runs but no fingerprint.json"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        text,
        "rows untouched"
    );
    assert!(!a.join("fingerprint.json").exists());
    // Shards of sweeps of 4 and 6 runs: index 4 belongs to neither's rows.
    let (s1, s2) = (tmp.path().join("s1"), tmp.path().join("s2"));
    for (dir, runs, shard) in [(&s1, "4", "1/2"), (&s2, "6", "2/2")] {
        sweep_runs(dir, runs, &["--shard", shard]);
    }
    let m = tmp.path().join("m");
    let o = fcr(&[
        "merge",
        "--out",
        m.to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("leave 1 of the indices 0-5 out (the first: 4)"),
        "{err}"
    );
}

#[test]
fn unknown_paths_and_bad_shards_are_input_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(SCENARIO)
        .unwrap()
        .replace("\"start.yaw_deg\"", "\"start.yaw_degs\"");
    let text = text.replace(
        "../vehicles/",
        &format!("{}/vehicles/", std::env::current_dir().unwrap().display()),
    );
    let p = tmp.path().join("bad.toml");
    std::fs::write(&p, text).unwrap();
    let o = fcr(&[
        "sweep",
        p.to_str().unwrap(),
        "--out",
        tmp.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("start.yaw_degs") && err.contains("monte_carlo.vary"),
        "{err}"
    );
    for n in ["0", "200000000"] {
        let o = sweep_of(SCENARIO, n, &tmp.path().join("r"), &[]);
        assert_eq!(o.status.code(), Some(2), "--runs {n}");
    }
    let o = fcr(&[
        "sweep",
        SCENARIO,
        "--shard",
        "3/2",
        "--out",
        tmp.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_sweep_directory_refuses_another_sweep_and_a_second_writer() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sw");
    let d = dir.to_str().unwrap();
    let o = fcr(&["sweep", SCENARIO, "--runs", "4", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("fingerprint.json").is_file() && !dir.join(".lock").exists());
    // The scenario edited (cruise speed range 0.5-2.5 -> 0.5-1.0), then resumed: refused,
    // naming what changed, and the rows stay as they were.
    let edited = tmp.path().join("edited.toml");
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let vehicle = std::fs::canonicalize("vehicles/crazyflie2.toml").unwrap();
    std::fs::write(
        &edited,
        text.replace("max = 2.5", "max = 1.0").replace(
            "\"../vehicles/crazyflie2.toml\"",
            &format!("{:?}", vehicle.display().to_string()),
        ),
    )
    .unwrap();
    assert_ne!(std::fs::read_to_string(&edited).unwrap(), text);
    let before = sorted_rows(&dir);
    let o = fcr(&[
        "sweep",
        edited.to_str().unwrap(),
        "--runs",
        "8",
        "--out",
        d,
        "--resume",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "bad input: {err}");
    assert!(
        err.contains("holds another sweep") && err.contains("varied") && err.contains("max: 1.0"),
        "{err}"
    );
    assert_eq!(sorted_rows(&dir), before);
    // The same sweep resumes.
    let o = fcr(&["sweep", SCENARIO, "--runs", "8", "--out", d, "--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sorted_rows(&dir).len(), 9);
    // Shards of different sweeps do not merge.
    let other = tmp.path().join("other");
    let o = sweep_of(edited.to_str().unwrap(), "4", &other, &[]);
    assert!(o.status.success());
    let o = fcr(&[
        "merge",
        d,
        other.to_str().unwrap(),
        "--out",
        tmp.path().join("m").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("hold different sweeps"),
        "{err}"
    );
    // A directory locked by a live process (this test's) is refused at once, naming it.
    std::fs::write(
        dir.join(".lock"),
        format!("host {}\npid {}\n", hostname(), std::process::id()),
    )
    .unwrap();
    let o = fcr(&["sweep", SCENARIO, "--runs", "12", "--out", d, "--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    assert_eq!(sorted_rows(&dir).len(), 9);
    std::fs::remove_file(dir.join(".lock")).unwrap();
    // Resumed with fewer runs than the directory holds: refused (the rows beyond would be
    // summarized with the runs asked for), naming the last index and the runs to ask for.
    let o = fcr(&["sweep", SCENARIO, "--runs", "4", "--out", d, "--resume"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains("up to index 7, beyond --runs 4")
            && err.contains("--runs 8 or more"),
        "{err}"
    );
    assert_eq!(sorted_rows(&dir).len(), 9);
    // A sweep started again on a directory that holds one, without --resume, and an --out that
    // is a file: bad input too.
    let o = fcr(&["sweep", SCENARIO, "--runs", "8", "--out", d]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("--resume"),
        "{err}"
    );
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = sweep_of(SCENARIO, "2", &file, &[]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(sorted_rows(&dir).len(), 9);
}

#[test]
fn a_resume_refuses_a_row_twice_or_with_another_seed_naming_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    sweep_runs(&a, "4", &[]);
    let csv = a.join("runs.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // The second row again at the end; the third with its seed changed.
    let twice = format!("{text}{}\n", lines[2]);
    let mut cells: Vec<String> = lines[3].split(',').map(str::to_string).collect();
    cells[1] = "12345".into();
    let mut reseeded: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    reseeded[3] = cells.join(",");
    let reseeded = reseeded.join("\n") + "\n";
    // A refused resume leaves the file as it was, a last row cut short included.
    let torn = |t: &str| format!("{t}{}", &lines[1][..10]);
    for (bad, expect) in [
        (torn(&twice), ":6: run"),
        (twice, ":6: run"),
        (reseeded, ":4: run"),
    ] {
        std::fs::write(&csv, &bad).unwrap();
        let err = resume_refused(&a);
        assert!(
            err.contains(expect) && err.contains("mend or remove"),
            "{err}"
        );
        assert!(
            err.contains("appears a second time")
                || err.contains("holds seed `12345`, not this sweep's"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_to_string(&csv).unwrap(),
            bad,
            "rows untouched"
        );
    }
}

#[test]
fn a_sweep_into_a_directory_of_other_files_named_like_its_reports_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("factors.csv"), "my own table\n").unwrap();
    let o = sweep_of(SCENARIO, "2", &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("it holds factors.csv") && err.contains("no sweep's directory"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("factors.csv")).unwrap(),
        "my own table\n"
    );
    assert!(!out.join("runs.csv").exists());
    // Other files do not stand in the way.
    std::fs::remove_file(out.join("factors.csv")).unwrap();
    std::fs::write(out.join("notes.txt"), "x").unwrap();
    sweep_runs(&out, "2", &[]);
}
