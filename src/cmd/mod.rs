//! The commands of `fcr`, one module each, and what they share: exit codes, input errors,
//! the `--detector` flags, Ctrl-C.

use std::process::ExitCode;

pub mod bench;
pub mod calibrate;
pub mod check;
pub mod detect;
pub mod merge;
pub mod reconstruct;
pub mod reproduce;
pub mod run;
pub mod sweep;

/// Exit code for bad input.
pub const EXIT_INPUT: u8 = 2;
/// Exit code when a run cannot be carried out (an output cannot be opened).
pub const EXIT_RUN: u8 = 1;

/// `--detector` and `--detector-data` on a loaded scenario; a bad value is an input error.
fn apply_detector(
    sc: &mut fcr::Scenario,
    detector: &Option<String>,
    data: &Option<String>,
) -> Result<(), ExitCode> {
    fcr::config::override_detector(sc, detector.as_deref(), data.as_deref()).map_err(|msg| {
        eprintln!("error: {msg}");
        ExitCode::from(EXIT_INPUT)
    })
}

/// Where the real flight logs are looked for when `--logs` is not given.
const DEFAULT_LOGS: &str = "../shared/flight-logs";

/// The real flight logs' directory: `--logs` must name one; without it, [`DEFAULT_LOGS`]
/// (which may be absent: the reports then leave the real flights out).
fn logs_dir(logs: Option<std::path::PathBuf>) -> Result<std::path::PathBuf, ExitCode> {
    match logs {
        Some(l) if !l.is_dir() => {
            eprintln!(
                "error: --logs {}: {}; expected the directory of the real flight logs",
                l.display(),
                if l.exists() {
                    "is not a directory"
                } else {
                    "not found"
                }
            );
            Err(ExitCode::from(EXIT_INPUT))
        }
        Some(l) => Ok(l),
        None => Ok(DEFAULT_LOGS.into()),
    }
}

/// An input error (exit 2) where `--rerun` names an `.rrd` file that cannot be written: a
/// directory, in a directory that does not exist, or one of the command's `inputs`.
fn unwritable_rerun(
    rerun: Option<&fcr::viz::RerunSink>,
    inputs: &[&std::path::Path],
) -> Option<ExitCode> {
    let Some(fcr::viz::RerunSink::File(p)) = rerun else {
        return None;
    };
    let why = fcr::files::unwritable(p, inputs)?;
    eprintln!("error: --rerun: {why}; expected the path of an .rrd file to write");
    Some(ExitCode::from(EXIT_INPUT))
}

fn input_error(e: fcr::InputError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(EXIT_INPUT)
}

/// Write a sweep directory's reports and print its summary. Runs that could not fly (a
/// drawn value their scenario refuses) make it an input error, once everything is written.
fn report_dir(out: &std::path::Path) -> ExitCode {
    match fcr::sweep::finish_dir(out) {
        Ok(s) if s.errors > 0 => {
            fcr::print::print_summary_line(&s);
            let first = fcr::sweep::read_runs(&out.join("runs.csv"))
                .ok()
                .and_then(|(_, rows)| {
                    rows.into_iter()
                        .find(|r| r.get("error").is_some_and(|e| !e.is_empty()))
                        .map(|r| format!("run {}: {}", &r["index"], &r["error"]))
                });
            eprintln!(
                "error: {} of {} runs could not fly; the `error` column of {} says why{}",
                s.errors,
                s.runs,
                out.join("runs.csv").display(),
                first.map_or(String::new(), |f| format!(" (the first, {f})"))
            );
            ExitCode::from(EXIT_INPUT)
        }
        Ok(s) => {
            fcr::print::print_summary_line(&s);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_RUN)
        }
    }
}

/// What the first Ctrl-C stops: 1 the run (`fcr run`), 2 the sweep (`fcr sweep`, `fcr
/// reproduce`). A second Ctrl-C, half a second or more after the first, quits at once.
static CTRL_C_STOPS: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// When the first Ctrl-C came (ns of the monotonic clock).
static FIRST_CTRL_C_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How long after the first Ctrl-C a second one is the same (ns): `timeout -s INT` signals the
/// process and then its process group, so the process gets two at once, and a terminal's
/// process group can get one of each.
const SAME_CTRL_C_NS: u64 = 500_000_000;

/// The monotonic clock (ns), as a signal handler may read it.
fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime is async-signal-safe and writes only `ts`.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64).saturating_mul(1_000_000_000) + ts.tv_nsec as u64
}

fn on_ctrl_c(stops: u8) {
    extern "C" fn on_sigint(_: libc::c_int) {
        use std::sync::atomic::Ordering::SeqCst;
        let flag = match CTRL_C_STOPS.load(SeqCst) {
            1 => &fcr::closed_loop::INTERRUPT,
            _ => &fcr::sweep::STOP,
        };
        let now = monotonic_ns();
        if !flag.swap(true, SeqCst) {
            FIRST_CTRL_C_NS.store(now, SeqCst);
        } else if now.saturating_sub(FIRST_CTRL_C_NS.load(SeqCst)) >= SAME_CTRL_C_NS {
            // SAFETY: _exit is async-signal-safe.
            unsafe { libc::_exit(130) };
        }
    }
    CTRL_C_STOPS.store(stops, std::sync::atomic::Ordering::SeqCst);
    // SAFETY: the handler only touches atomics and calls _exit, all async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t);
    }
}

/// First Ctrl-C: end the run at the next step and write everything.
fn end_run_on_ctrl_c() {
    on_ctrl_c(1);
}

/// First Ctrl-C: start no new run; the runs in flight finish and are written, and so are the
/// reports. A second Ctrl-C ends the process at once (every finished row is already on disk).
fn stop_sweep_on_ctrl_c() {
    on_ctrl_c(2);
}
