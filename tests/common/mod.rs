//! Helpers shared by the integration tests that drive `fcr` and the real `rerun` CLI.
#![allow(dead_code)]

pub mod physics;
pub mod sweeps;

use std::io::Write as _;
use std::net::{TcpListener, TcpStream};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn fcr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args)
        .output()
        .expect("fcr runs")
}

/// The `rerun` CLI, or None (with a message) when it is missing; under CI a missing CLI fails.
pub fn rerun_cli() -> Option<String> {
    let bin = std::env::var("RERUN_BIN").unwrap_or_else(|_| "rerun".into());
    match Command::new(&bin).arg("--version").output() {
        Ok(o) if o.status.success() => Some(bin),
        _ => {
            let msg = "the `rerun` CLI is not on PATH: install it with \
                       `python3 -m pip install --no-deps rerun-sdk==0.36.3` (or set RERUN_BIN)";
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("{msg}");
            }
            let _ = writeln!(std::io::stderr(), "SKIPPED: {msg}");
            None
        }
    }
}

/// `rerun rrd verify` passes on `file` (`footers`: also check the footer).
pub fn verify(cli: &str, file: &Path, footers: bool) {
    let mut cmd = Command::new(cli);
    cmd.args(["rrd", "verify"]);
    if !footers {
        cmd.args(["--check-footers", "false"]);
    }
    let o = cmd.arg(file).output().unwrap();
    assert!(
        o.status.success(),
        "rerun rrd verify {} failed:\n{}{}",
        file.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A free loopback port.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A `rerun --serve-grpc` process group, killed on drop.
pub struct Server(pub Child);
impl Drop for Server {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let group = format!("-{}", self.0.id());
            let _ = Command::new("kill")
                .args(["-KILL", "--", &group])
                .stderr(Stdio::null())
                .status();
        }
        let _ = self.0.wait();
    }
}

/// Start `rerun --serve-grpc` on `port` (saving to `save` if given) in its own process group
/// (`rerun` from pip wraps the real binary, and signals must reach both); waits until it
/// listens.
pub fn start_server(cli: &str, port: u16, save: Option<&Path>) -> Server {
    let mut cmd = Command::new(cli);
    cmd.args([
        "--serve-grpc",
        "--bind",
        "127.0.0.1",
        "--port",
        &port.to_string(),
    ]);
    if let Some(p) = save {
        cmd.arg("--save").arg(p);
    }
    // The tests stop it with SIGINT, so that it finishes its file; a shell that starts the
    // tests in the background (`cargo test &`) hands its children SIGINT ignored.
    // SAFETY: between fork and exec only `signal`, which is async-signal-safe, is called.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("rerun --serve-grpc starts");
    let server = Server(child);
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "rerun server did not listen on {port}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    server
}

/// Send `signal` (e.g. "-INT", "-KILL") to the process group of `child`.
pub fn signal_group(child: &Child, signal: &str) {
    let group = format!("-{}", child.id());
    let _ = Command::new("kill")
        .args([signal, "--", &group])
        .stderr(Stdio::null())
        .status();
}

/// Write a Crazyflie scenario with `body` (start, mission, obstacles) into `dir`.
pub fn scenario(dir: &Path, name: &str, body: &str) -> PathBuf {
    let vehicle = std::fs::canonicalize("vehicles/crazyflie2.toml").unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "description = \"{name}\"\nvehicle = {:?}\nseed = 1\n{body}",
            vehicle.display().to_string()
        ),
    )
    .unwrap();
    path
}
