//! `fcr reconstruct`: a simulated crash rebuilt from its own log, the real flights, bad input.

mod common;

use std::io::Write as _;
use std::path::Path;

use common::{fcr, scenario};

/// `fcr reconstruct LOG --vehicle <Crazyflie> --impact T --radius R --out OUT` and `extra`.
fn reconstruct(log: &Path, t: &str, r: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "reconstruct",
        log.to_str().unwrap(),
        "--vehicle",
        "vehicles/crazyflie2.toml",
        "--impact",
        t,
        "--radius",
        r,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fcr(&args)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Fly a Crazyflie at 1 m/s along +x with `yaw_deg` into a pole at (2, `pole_y`); reconstruct
/// the crash from its flight log; the pole and the approach speed must come back.
fn reconstructs_its_own_crash(yaw_deg: f64, pole_y: f64) {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        "own",
        &format!(
            "duration_s = 3.0\nrecovery = false\n\
             [start]\nposition_m = [0.0, 0.0, 1.0]\nyaw_deg = {yaw_deg}\n\
             [mission]\ngoal_m = [3.0, 0.0, 1.0]\ncruise_speed_mps = 1.0\nmax_accel_mps2 = 2.0\nstop_at_goal = false\n\
             [[obstacles]]\ntype = \"pole\"\nbase_m = [2.0, {pole_y}]\nradius_m = 0.03\nheight_m = 2.0\n"
        ),
    );
    let log = dir.path().join("own.csv");
    let o = fcr(&[
        "run",
        sc.to_str().unwrap(),
        "--json",
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = &run["collisions"][0];
    let (t, speed) = (c["t"].as_f64().unwrap(), c["speed"].as_f64().unwrap());
    let out = dir.path().join("rc");
    let o = reconstruct(&log, &t.to_string(), "0.03", &out, &[]);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "scenario.toml",
        "run.json",
        "flight.csv",
        "compare.json",
        "compare.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let r = json(&out.join("compare.json"));
    let base = &r["pole"]["base_m"];
    let (bx, by) = (base[0].as_f64().unwrap(), base[1].as_f64().unwrap());
    let err = (bx - 2.0).hypot(by - pole_y);
    assert!(
        err <= 0.01,
        "yaw {yaw_deg}, pole y {pole_y}: pole at ({bx}, {by}), {err} m off"
    );
    let v = r["approach"]["speed_mps"].as_f64().unwrap();
    assert!(
        (v / speed - 1.0).abs() <= 0.05,
        "approach {v} m/s against {speed} m/s at the touch"
    );
    // The rebuilt flight touches the same pole with the same part.
    assert_eq!(r["simulated_touch"]["part"], c["part"], "{r}");
}

#[test]
fn a_simulated_crash_is_rebuilt_from_its_own_log() {
    // Head-on into the front-right propeller (heading 45 deg: M1 leads).
    reconstructs_its_own_crash(45.0, 0.0);
    // The pole on the line of the front-left hub: its yaw response must pick that rotor.
    reconstructs_its_own_crash(0.0, 0.0325);
}

#[test]
fn the_given_real_crashes_are_rebuilt_and_compared() {
    let logs = Path::new("../shared/flight-logs");
    if !logs.is_dir() {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED: the real flight logs are not at {}",
            logs.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (file, t, _) in fcr::calibration_report::REAL_FLIGHTS {
        let out = dir.path().join(file);
        let rrd = dir.path().join(format!("{file}.rrd"));
        let o = reconstruct(
            &logs.join(file),
            &t.to_string(),
            "0.03",
            &out,
            &["--rerun", rrd.to_str().unwrap()],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = json(&out.join("compare.json"));
        let c = &r["comparison"];
        // Both crashes are measured by the same arithmetic: a real blow in both.
        for who in ["real", "simulated"] {
            let a = c[who]["peak_accel_xy_mps2"].as_f64().unwrap();
            assert!(a > 15.0, "{file}: {who} peak |a_xy| {a}");
        }
        // The rebuilt vehicle spins the way the real one did.
        assert!(
            c["correlation"]["gyro_z"].as_f64().unwrap() > 0.5,
            "{file}: {c}"
        );
        if let Some(cli) = common::rerun_cli() {
            common::verify(&cli, &rrd, true);
        }
    }
}

#[test]
fn bad_input_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    // A log without mocap columns.
    let bare = dir.path().join("bare.csv");
    let mut text = String::from("t,ax,ay,az,gx,gy,gz,thrust_acc\n");
    for i in 0..100 {
        text += &format!("{},0,0,9.81,0,0,0,9.81\n", 0.01 * i as f64);
    }
    std::fs::write(&bare, text).unwrap();
    let out = dir.path().join("out");
    let o = reconstruct(&bare, "0.5", "0.03", &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bare.csv") && err.contains("mocap"), "{err}");

    // A log with mocap: the impact time outside it, and radii <= 0.
    let sc = scenario(
        dir.path(),
        "hover",
        "duration_s = 1.0\n[start]\nposition_m = [0.0, 0.0, 1.0]\n\
         [mission]\ngoal_m = [0.5, 0.0, 1.0]\ncruise_speed_mps = 0.5\n",
    );
    let log = dir.path().join("hover.csv");
    let o = fcr(&[
        "run",
        sc.to_str().unwrap(),
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    for (t, r, what) in [
        ("7.5", "0.03", "--impact"),
        ("-1", "0.03", "--impact"),
        ("0.8", "0", "--radius"),
        ("0.8", "-0.02", "--radius"),
        ("0.8", "1e9", "--radius"),
    ] {
        let o = reconstruct(&log, t, r, &out, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{t} {r}: {err}");
        assert!(err.contains(what) && err.contains("hover.csv"), "{err}");
    }
    assert!(
        !out.join("compare.json").exists(),
        "nothing written for bad input"
    );
    // --out the log's own directory, the log named as an output: refused, the log kept.
    let own = dir.path().join("own");
    std::fs::create_dir(&own).unwrap();
    std::fs::copy(&log, own.join("flight.csv")).unwrap();
    let o = reconstruct(&own.join("flight.csv"), "0.8", "0.03", &own, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("it would write flight.csv over the input"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(own.join("flight.csv")).unwrap(),
        std::fs::read_to_string(&log).unwrap()
    );
    // `fcr run --flight-log` naming the scenario itself: refused, the scenario kept.
    let before = std::fs::read_to_string(&sc).unwrap();
    let o = fcr(&[
        "run",
        sc.to_str().unwrap(),
        "--flight-log",
        sc.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--flight-log") && err.contains("is the input"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&sc).unwrap(), before);
    // Mocap 5 km out: the approach it gives is beyond what a scenario may hold, and the error
    // names the log and the field, not the scenario it would have written (which is not).
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let x = header.split(',').position(|c| c == "x").unwrap();
    let far: String = std::iter::once(header.to_string())
        .chain(lines.map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if let Ok(v) = f[x].parse::<f64>() {
                f[x] = (v + 5000.0).to_string();
            }
            f.join(",")
        }))
        .map(|l| l + "\n")
        .collect();
    let far_log = dir.path().join("far.csv");
    std::fs::write(&far_log, far).unwrap();
    let far_out = dir.path().join("far");
    let o = reconstruct(&far_log, "0.6", "0.03", &far_out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("far.csv")
            && err.contains("start.position_m")
            && !err.contains("far/scenario.toml"),
        "{err}"
    );
    assert!(
        !far_out.exists(),
        "nothing written, not the directory either"
    );
}
