//! Interruptions: Ctrl-C during a run and during a sweep saved to Rerun, a Rerun server that
//! dies mid-stream, a full disk. Finished work is never lost and the error says what happened.

mod common;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{fcr, free_port, rerun_cli, scenario, signal_group, start_server, verify};

/// A hover of `seconds` simulated seconds (a long run to interrupt).
fn hover(dir: &Path, seconds: f64) -> PathBuf {
    scenario(
        dir,
        "hover",
        &format!(
            "duration_s = {seconds}\n[start]\nposition_m = [0.0, 0.0, 1.0]\n[mission]\ngoal_m = [0.0, 0.0, 1.0]\ncruise_speed_mps = 0.5\nstop_at_goal = false\n"
        ),
    )
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Wait until `path` holds more than `bytes` bytes.
fn wait_for_file(path: &Path, bytes: u64) {
    let t0 = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) <= bytes {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{} stays empty",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn ctrl_c_during_a_run_keeps_the_outcome_the_flight_log_and_the_recording() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = hover(tmp.path(), 2000.0);
    let (rrd, log) = (tmp.path().join("run.rrd"), tmp.path().join("run.csv"));
    let child = spawn(&[
        "run",
        sc.to_str().unwrap(),
        "--json",
        "--rerun",
        rrd.to_str().unwrap(),
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    wait_for_file(&rrd, 1_000_000);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let o = interrupted(child);
    assert!(String::from_utf8_lossy(&o.stderr).contains("interrupted at"));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON outcome");
    let t = v["interrupted_at_s"].as_f64().expect("interrupted_at_s");
    assert!(t > 1.0 && t < 2000.0, "interrupted at {t}");
    assert_eq!(v["flight_time_s"].as_f64(), Some(t));
    // The flight log holds the whole flight up to then (100 Hz), every row readable.
    let rows = fcr::flight_log::read(&log).unwrap();
    assert!(
        (rows.len() as f64 - 100.0 * t).abs() < 3.0,
        "{} rows for {t} s",
        rows.len()
    );
    // The recording is complete, footer included.
    if let Some(cli) = rerun_cli() {
        verify(&cli, &rrd, true);
    }
}

/// Send SIGINT to `child` `n` times in a row.
/// The output of `child`, which must have ended as Ctrl-C ends a command (exit 130).
fn interrupted(child: Child) -> std::process::Output {
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn interrupt(child: &Child, n: usize) {
    let pid = child.id().to_string();
    for _ in 0..n {
        Command::new("kill").args(["-INT", &pid]).status().unwrap();
    }
}

#[test]
fn two_ctrl_c_at_once_are_one_and_a_later_second_one_quits_at_once() {
    // `timeout -s INT` signals the process and then its process group: two at once. The run
    // still ends at the next step with its outcome.
    let tmp = tempfile::tempdir().unwrap();
    let sc = hover(tmp.path(), 2000.0);
    let log = tmp.path().join("run.csv");
    let child = spawn(&[
        "run",
        sc.to_str().unwrap(),
        "--json",
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    wait_for_file(&log, 100_000);
    interrupt(&child, 2);
    let o = interrupted(child);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON outcome");
    assert!(v["interrupted_at_s"].as_f64().is_some(), "{v}");
    // A second Ctrl-C later than that quits at once, in a sweep too, where the first one
    // lets the runs in flight finish (here long hovers).
    let body = std::fs::read_to_string(&sc).unwrap();
    let body = &body[body.find("duration_s").unwrap()..];
    let sc = scenario(
        tmp.path(),
        "hovers",
        &format!("{body}[monte_carlo]\nruns = 2\nbase_seed = 1\n"),
    );
    let out = tmp.path().join("sweep");
    let mut child = spawn(&[
        "sweep",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_millis(500));
    interrupt(&child, 1);
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the first Ctrl-C waits for the runs in flight"
    );
    let t0 = Instant::now();
    interrupt(&child, 1);
    interrupted(child);
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t0.elapsed()
    );
}

#[test]
fn ctrl_c_during_a_sweep_to_rerun_leaves_a_valid_file_and_every_finished_row() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, rrd) = (tmp.path().join("s"), tmp.path().join("s.rrd"));
    let child = spawn(&[
        "sweep",
        "scenarios/sweep_cf_pole.toml",
        "--runs",
        "400",
        "--out",
        out.to_str().unwrap(),
        "--rerun",
        rrd.to_str().unwrap(),
        "--rerun-runs",
        "all",
    ]);
    wait_for_file(&out.join("runs.csv"), 3_000);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rows = text.lines().count() - 1;
    assert!(rows > 0 && rows < 400, "{rows} rows");
    assert!(text.ends_with('\n'), "rows are written whole");
    assert!(
        out.join("summary.json").is_file(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    if let Some(cli) = rerun_cli() {
        verify(&cli, &rrd, true);
    }
}

#[test]
fn a_rerun_server_dying_mid_stream_costs_a_warning_not_the_run() {
    let Some(cli) = rerun_cli() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let sc = hover(tmp.path(), 600.0);
    let port = free_port();
    let server = start_server(&cli, port, None);
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let child = spawn(&["run", sc.to_str().unwrap(), "--json", "--rerun", &url]);
    std::thread::sleep(Duration::from_millis(1200));
    signal_group(&server.0, "-KILL");
    let o = child.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning") && err.contains(&url), "{err}");
    let plain = fcr(&["run", sc.to_str().unwrap(), "--json"]);
    assert_eq!(
        o.stdout, plain.stdout,
        "the outcome does not depend on the sink"
    );
}

#[test]
fn a_full_device_for_the_flight_log_is_an_error_and_the_outcome_still_prints() {
    let o = fcr(&[
        "run",
        "scenarios/cf_hover.toml",
        "--json",
        "--flight-log",
        "/dev/full",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("/dev/full") && err.contains("No space left"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["survived"], true);
}

/// A tmpfs of `kb` KiB at `dir`, unmounted on drop.
struct Tmpfs(PathBuf);
impl Tmpfs {
    fn mount(dir: &Path, kb: u32) -> Option<Self> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kb}k"), "tmpfs"])
            .arg(dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Self(dir.to_path_buf()))
    }
    fn resize(&self, kb: u32) {
        let ok = Command::new("mount")
            .args(["-o", &format!("remount,size={kb}k")])
            .arg(&self.0)
            .status()
            .unwrap();
        assert!(ok.success());
    }
}
impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// A tmpfs of `kb` KiB in `dir`, or `None` where none can be mounted (said so).
fn small_disk(dir: &Path, kb: u32) -> Option<Tmpfs> {
    let fs = Tmpfs::mount(&dir.join("small"), kb);
    if fs.is_none() {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED: cannot mount a small tmpfs here (needs root) to fill a disk"
        );
    }
    fs
}

fn sorted_lines(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v: Vec<String> = text.lines().skip(1).map(String::from).collect();
    v.sort_by_key(|l| l.split(',').next().unwrap().parse::<u64>().unwrap());
    v
}

#[test]
fn a_full_disk_stops_a_sweep_with_a_clear_error_and_resume_completes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(fs) = small_disk(tmp.path(), 48) else {
        return;
    };
    let out = fs.0.join("s");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "sweep".to_string(),
            "scenarios/sweep_cf_pole.toml".into(),
            "--runs".into(),
            "300".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let o = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args(&[]))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("No space left on device") && err.contains("--resume"),
        "{err}"
    );
    // Room again: resume finishes the sweep, identical to one that was never stopped.
    fs.resize(4096);
    let o = Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args(&["--resume"]))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let whole = tmp.path().join("whole");
    let o = fcr(&[
        "sweep",
        "scenarios/sweep_cf_pole.toml",
        "--runs",
        "300",
        "--out",
        whole.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert_eq!(
        sorted_lines(&out.join("runs.csv")),
        sorted_lines(&whole.join("runs.csv"))
    );
}

#[test]
fn a_recording_cut_short_by_a_full_disk_is_an_error_naming_its_file() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(fs) = small_disk(tmp.path(), 64) else {
        return;
    };
    let rrd = fs.0.join("x.rrd");
    let o = fcr(&[
        "run",
        "scenarios/cf_hover.toml",
        "--json",
        "--rerun",
        rrd.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error") && err.contains(rrd.to_str().unwrap()),
        "{err}"
    );
    // The outcome still prints, the same as without a recording.
    let plain = fcr(&["run", "scenarios/cf_hover.toml", "--json"]);
    assert_eq!(o.stdout, plain.stdout);
    // A sweep's recordings: the rows and the summary whole, the exit an error.
    std::fs::remove_file(&rrd).unwrap();
    let out = tmp.path().join("s");
    let o = fcr(&[
        "sweep",
        "scenarios/sweep_cf_pole.toml",
        "--runs",
        "6",
        "--out",
        out.to_str().unwrap(),
        "--rerun",
        fs.0.join("s.rrd").to_str().unwrap(),
        "--rerun-runs",
        "all",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("could not be written whole to") && err.contains("s.rrd"),
        "{err}"
    );
    assert_eq!(sorted_lines(&out.join("runs.csv")).len(), 6);
    assert!(out.join("summary.json").is_file());
}
