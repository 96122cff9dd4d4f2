//! The real Rerun viewer's pictures of the results page, taken under Xvfb.

use std::path::Path;

use super::Options;

fn on_path(bin: &str) -> bool {
    std::process::Command::new("sh")
        .args(["-c", &format!("command -v {bin}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The real Rerun viewer's view of the head-on pole flight, without and with recovery, and of
/// the motor failure in hover, under Xvfb (`xvfb-run` and the `rerun` CLI on PATH; otherwise the committed pictures stay).
pub(super) fn screenshots(o: &Options) -> Vec<String> {
    if !(on_path("xvfb-run") && on_path("rerun")) {
        return vec![
            "not retaken: `xvfb-run` or `rerun` is not on PATH (the committed pictures stay)"
                .into(),
        ];
    }
    let fcr = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => return vec![format!("not retaken: {e}")],
    };
    let tmp = std::env::temp_dir().join(format!("fcr-shots-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&tmp);
    let mut notes = Vec::new();
    for (name, file, extra) in [
        (
            "rerun_cf_pole_headon",
            "cf_pole_headon.toml",
            &["--detector", "none"][..],
        ),
        (
            "rerun_cf_pole_headon_recovery",
            "cf_pole_headon.toml",
            &[][..],
        ),
        ("rerun_cf_motor_failure", "cf_motor_failure.toml", &[][..]),
    ] {
        eprintln!("screenshot: {name}");
        let rrd = tmp.join(format!("{name}.rrd"));
        let raw = tmp.join(format!("{name}.png"));
        let ok = std::process::Command::new(&fcr)
            .arg("run")
            .arg(o.scenarios.join(file))
            .args(extra)
            .arg("--rerun")
            .arg(&rrd)
            .stdout(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        notes.push(shoot(o, name, ok, &rrd, &raw));
    }
    // The envelope of a sweep in one summary recording (`--rerun-runs none`: the summary only).
    let name = "rerun_envelope_summary";
    eprintln!("screenshot: {name}");
    let rrd = tmp.join(format!("{name}.rrd"));
    let raw = tmp.join(format!("{name}.png"));
    let ok = std::process::Command::new(&fcr)
        .arg("sweep")
        .arg(o.scenarios.join("envelope_cf_pole.toml"))
        .args([
            "--runs",
            "600",
            "--detector-data",
            "onboard",
            "--rerun-runs",
            "none",
        ])
        .arg("--out")
        .arg(tmp.join("envelope_sweep"))
        .arg("--rerun")
        .arg(&rrd)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    notes.push(shoot(o, name, ok, &rrd, &raw));
    let _ = std::fs::remove_dir_all(&tmp);
    notes
}

/// Screenshot `rrd` in the real viewer under Xvfb into `out/<name>.png` (a 256-colour PNG
/// where ImageMagick is present); what became of it.
fn shoot(o: &Options, name: &str, ok: bool, rrd: &Path, raw: &Path) -> String {
    let out = o.out.join(format!("{name}.png"));
    // The viewer exits with an error after saving the picture: check the file.
    let _ = std::process::Command::new("timeout")
        .arg("180")
        .args(["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", "rerun"])
        .arg(rrd)
        .arg("--screenshot-to")
        .arg(raw)
        .args(["--window-size", "1600x1000"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status();
    if !(ok && raw.is_file()) {
        return format!("{name}.png: not retaken (the viewer saved no picture)");
    }
    let small = on_path("convert")
        && std::process::Command::new("convert")
            .arg(raw)
            .args(["-resize", "1600x1000", "-strip"])
            .arg(format!("PNG8:{}", out.display()))
            .status()
            .is_ok_and(|s| s.success());
    if !small && std::fs::copy(raw, &out).is_err() {
        return format!("{name}.png: cannot write {}", out.display());
    }
    format!("{name}.png: retaken")
}
