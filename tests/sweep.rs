//! Monte Carlo sweeps: reproducible across thread counts and shards, resumable after a kill.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn fcr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args)
        .output()
        .expect("fcr runs")
}

const SCENARIO: &str = "scenarios/sweep_cf_pole.toml";

/// The rows of a runs.csv, sorted by index (the file holds them in order of completion).
fn sorted_rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let mut rows: Vec<(u64, String)> = lines
        .map(|l| (l.split(',').next().unwrap().parse().unwrap(), l.to_string()))
        .collect();
    rows.sort();
    std::iter::once(header)
        .chain(rows.into_iter().map(|r| r.1))
        .collect()
}

fn sweep(dir: &Path, extra: &[&str]) {
    sweep_runs(dir, "24", extra);
}

/// A sweep of `runs` runs of [`SCENARIO`] into `dir` that must succeed.
fn sweep_runs(dir: &Path, runs: &str, extra: &[&str]) {
    let mut args = vec![
        "sweep",
        SCENARIO,
        "--runs",
        runs,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = fcr(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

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

#[test]
fn merged_shards_equal_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let (all, s1, s2, merged) = (
        tmp.path().join("all"),
        tmp.path().join("s1"),
        tmp.path().join("s2"),
        tmp.path().join("m"),
    );
    sweep(&all, &[]);
    sweep(&s1, &["--shard", "1/2"]);
    sweep(&s2, &["--shard", "2/2"]);
    assert_eq!(sorted_rows(&s1).len() + sorted_rows(&s2).len(), 26);
    let o = fcr(&[
        "merge",
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sorted_rows(&merged), sorted_rows(&all));
    assert_eq!(
        std::fs::read_to_string(merged.join("summary.json")).unwrap(),
        {
            // The unsharded directory's summary, from the same sorted rows.
            let o = fcr(&[
                "merge",
                all.to_str().unwrap(),
                "--out",
                tmp.path().join("all2").to_str().unwrap(),
            ]);
            assert!(o.status.success());
            std::fs::read_to_string(tmp.path().join("all2/summary.json")).unwrap()
        }
    );
    let merge = |dirs: &[&Path], out: &Path| {
        let mut a = vec!["merge".to_string()];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        a.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
        fcr(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // One shard alone merges, and says what is missing.
    let o = merge(&[&s1], &tmp.path().join("half"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("missing 2/2"), "{err}");
    // The output is not one of the inputs: that would replace its rows.
    let o = merge(&[&s1, &s2], &s2);
    assert!(!o.status.success());
    assert_eq!(sorted_rows(&s1).len() + sorted_rows(&s2).len(), 26);
    // Shards of different splits do not merge.
    let s3 = tmp.path().join("s3");
    sweep(&s3, &["--shard", "1/3"]);
    let o = merge(&[&s1, &s3], &tmp.path().join("mixed"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("different splits"),
        "{err}"
    );
}

/// `fcr sweep` of 60 runs into `dir`.
fn sweep_60(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        SCENARIO,
        "--runs",
        "60",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fcr(&args)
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
    for (bad, expect) in [
        (format!("{text}9,oops\n"), "found record with 2 fields"),
        (
            text.replacen(",true,", ",maybe,", 1)
                .replacen(",false,", ",maybe,", 1),
            "holds `maybe`",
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
        let o = fcr(&[
            "sweep",
            SCENARIO,
            "--runs",
            n,
            "--out",
            tmp.path().join("r").to_str().unwrap(),
        ]);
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
    let o = fcr(&[
        "sweep",
        edited.to_str().unwrap(),
        "--runs",
        "4",
        "--out",
        other.to_str().unwrap(),
    ]);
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
    let o = fcr(&[
        "sweep",
        SCENARIO,
        "--runs",
        "2",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(sorted_rows(&dir).len(), 9);
}

fn hostname() -> String {
    String::from_utf8(Command::new("hostname").output().unwrap().stdout)
        .unwrap()
        .trim()
        .to_string()
}

#[test]
fn damage_sweeps_carry_the_damage_columns_and_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let (all, s1, s2, merged) = (
        tmp.path().join("all"),
        tmp.path().join("s1"),
        tmp.path().join("s2"),
        tmp.path().join("merged"),
    );
    let run = |dir: &Path, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "scenarios/cf_motor_failure.toml",
            "--runs",
            "6",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = fcr(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&all, &[]);
    run(&s1, &["--shard", "1/2"]);
    run(&s2, &["--shard", "2/2"]);
    let rows = sorted_rows(&all);
    let header: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(
        &header[header.len() - fcr::sweep::output::DAMAGE_COLUMNS.len()..],
        &fcr::sweep::output::DAMAGE_COLUMNS[..],
        "{header:?}"
    );
    assert_eq!(
        header[2], "start.yaw_deg",
        "the parameter column is read as one"
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f.len(), header.len());
        assert_eq!(f[col("rotors_broken")], "1", "{r}");
        assert_eq!(f[col("fault_rotor")], "1", "{r}");
        assert_eq!(f[col("fault_correct")], "true", "{r}");
        assert!(f[col("landing_speed_mps")].parse::<f64>().unwrap() > 0.0);
        // A motor failure in hover: nothing else names a rotor.
        assert_eq!(f[col("false_faults_withdrawn")], "0", "{r}");
        // It fails in hover at 1 m; a quarter of the thrust gone, the airframe sinks at g/4
        // until the answer, which comes within tens of milliseconds, near level.
        let num = |c: &str| f[col(c)].parse::<f64>().unwrap();
        assert!((num("break_height_m") - 1.0).abs() < 0.01, "{r}");
        assert!(num("break_vz_mps").abs() < 0.01, "{r}");
        let latency = num("fault_latency_s");
        let sink = fcr_sim::GRAVITY / 4.0 * latency;
        assert!(
            (num("response_vz_mps") + sink).abs() < 0.3 * sink,
            "sank {} m/s, g/4 over {latency} s is {sink}: {r}",
            -num("response_vz_mps")
        );
        assert!((0.98..1.01).contains(&num("response_height_m")), "{r}");
        assert!(num("response_tilt_deg") < 10.0, "{r}");
        assert!(num("response_yaw_rate_radps").is_finite(), "{r}");
    }
    let (params, read) = fcr::sweep::read_runs(&all.join("runs.csv")).unwrap();
    assert_eq!(params, vec!["start.yaw_deg".to_string()]);
    assert_eq!(read.len(), 6);
    let o = fcr(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sorted_rows(&merged), rows);
    // A shard whose damage columns were cut off by hand (its fingerprint says the same sweep)
    // does not merge with one that has them.
    let p = s2.join("runs.csv");
    let cut = fcr::sweep::output::DAMAGE_COLUMNS.len();
    let text: String = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[..f.len() - cut].join(",") + "\n"
        })
        .collect();
    std::fs::write(&p, text).unwrap();
    let o = fcr(&[
        "merge",
        "--out",
        tmp.path().join("mixed").to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains("lacks the damage columns and the first directory's has them"),
        "{err}"
    );
    // A sweep without damage keeps the columns it had.
    let plain = tmp.path().join("plain");
    sweep(&plain, &[]);
    let h = sorted_rows(&plain)[0].clone();
    assert!(
        !h.contains("rotors_broken") && h.ends_with("response_angle_z"),
        "{h}"
    );
}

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
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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

#[test]
fn a_hand_edited_flag_in_runs_csv_is_refused_on_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    sweep(&a, &[]);
    let p = a.join("runs.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let h: Vec<&str> = lines[0].split(',').collect();
    let col = h.iter().position(|c| *c == "survived").unwrap();
    let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    f[col] = "maybe".into();
    lines[1] = f.join(",");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let o = fcr(&[
        "merge",
        a.to_str().unwrap(),
        "--out",
        tmp.path().join("m").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("`survived`") && err.contains("maybe"),
        "{err}"
    );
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
}

#[test]
fn a_merge_never_replaces_a_sweep_and_takes_only_rows_a_fingerprint_names() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n);
    let (s1, s2, whole) = (p("s1"), p("s2"), p("whole"));
    sweep_runs(&s1, "6", &["--shard", "1/2"]);
    sweep_runs(&s2, "6", &["--shard", "2/2"]);
    sweep_runs(&whole, "4", &[]);
    let merge = |dirs: &[&Path], out: &Path| {
        let mut a = vec!["merge".to_string()];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        a.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
        let o = fcr(&a.iter().map(String::as_str).collect::<Vec<_>>());
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // Into a sweep's own directory: refused, its rows kept.
    let before = sorted_rows(&whole);
    let (code, err) = merge(&[&s1, &s2], &whole);
    assert!(
        code == Some(2) && err.contains("a sweep's own rows"),
        "{err}"
    );
    assert_eq!(sorted_rows(&whole), before);
    // Into a new directory, then again as if more shards had finished: the earlier merge of
    // the same sweep is replaced.
    let m = p("m");
    for _ in 0..2 {
        let (code, err) = merge(&[&s1, &s2], &m);
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(sorted_rows(&m).len(), 7);
    }
    // The merge of another sweep (its scenario's speed range edited) is not replaced.
    let edited = p("edited.toml");
    let vehicle = std::fs::canonicalize("vehicles/crazyflie2.toml").unwrap();
    std::fs::write(
        &edited,
        std::fs::read_to_string(SCENARIO)
            .unwrap()
            .replace("max = 2.5", "max = 1.0")
            .replace(
                "\"../vehicles/crazyflie2.toml\"",
                &format!("{:?}", vehicle.display().to_string()),
            ),
    )
    .unwrap();
    let other = p("other");
    let o = fcr(&[
        "sweep",
        edited.to_str().unwrap(),
        "--runs",
        "2",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (code, err) = merge(&[&other], &m);
    assert!(
        code == Some(2) && err.contains("the merge of another sweep") && err.contains("max: 1.0"),
        "{err}"
    );
    assert_eq!(sorted_rows(&m).len(), 7);
    // A shard's last row cut short (its sweep still writing, or killed) is left out, with a
    // warning, not read as a row.
    let torn = p("torn");
    sweep_runs(&torn, "6", &["--shard", "2/2"]);
    let csv = torn.join("runs.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, &text[..text.len() - 4]).unwrap();
    let (code, err) = merge(&[&s1, &torn], &p("m_torn"));
    assert!(code == Some(0) && err.contains("cut short"), "{err}");
    assert_eq!(sorted_rows(&p("m_torn")).len(), 6);
    // A nonexistent input is named as one.
    let (code, err) = merge(&[&s1, &p("s9")], &p("m9"));
    assert!(code == Some(2) && err.contains("s9: not found"), "{err}");
    // A directory named twice, and rows no fingerprint names: refused.
    let (code, err) = merge(&[&s1, &s1], &p("twice"));
    assert!(
        code == Some(2) && err.contains("the same directory"),
        "{err}"
    );
    std::fs::remove_file(s2.join("fingerprint.json")).unwrap();
    let (code, err) = merge(&[&s1, &s2], &p("unknown"));
    assert!(
        code == Some(2) && err.contains("has no fingerprint.json"),
        "{err}"
    );
    assert!(
        !p("unknown").exists(),
        "a refused merge leaves no directory behind"
    );
    // A directory a live sweep writes (this test's process holds the lock): refused at once.
    std::fs::write(
        m.join(".lock"),
        format!("host {}\npid {}\n", hostname(), std::process::id()),
    )
    .unwrap();
    let (code, err) = merge(&[&s1], &m);
    assert!(
        code == Some(2) && err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    assert_eq!(sorted_rows(&m).len(), 7);
    // An --out that is a file.
    std::fs::write(p("a-file"), "x").unwrap();
    let (code, err) = merge(&[&s1], &p("a-file"));
    assert!(
        code == Some(2) && err.contains("--out") && err.contains("is a file"),
        "{err}"
    );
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
