//! `fcr detect`: replaying flight logs through the detectors, simulated and real.

use std::io::Write as _;
use std::path::Path;
use std::process::Command;

use fcr::config::load_vehicle;
use fcr::flight_log::{LogCollector, read};
use fcr::replay::replay;
use fcr::{load_scenario, run};

fn fcr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(args)
        .output()
        .expect("fcr runs")
}

#[test]
fn default_crazyflie_detector_finds_both_real_impacts_without_false_positives() {
    let dir = Path::new("../shared/flight-logs");
    if !dir.is_dir() {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED: the real flight logs are not at {}",
            dir.display()
        );
        return;
    }
    let v = load_vehicle(Path::new("vehicles/crazyflie2.toml")).unwrap();
    for (file, t_impact, _) in fcr::calibration_report::REAL_FLIGHTS {
        let rows = read(&dir.join(file)).unwrap();
        let r = replay(&rows, &v, &v.detector.default, Some(&[t_impact])).unwrap();
        let t = r.truth.unwrap();
        let latency = t.latencies_s[0]
            .unwrap_or_else(|| panic!("{file}: impact at {t_impact} s missed: {:?}", r.detections));
        assert!(latency <= 0.05, "{file}: latency {latency} s");
        // No false positive in steady flight (2 s after take-off, until 50 ms before the impact).
        let takeoff = rows
            .iter()
            .find(|r| r.pose.is_some_and(|p| p.pos[2] > 0.3))
            .unwrap()
            .t;
        let steady_fp: Vec<_> = r
            .detections
            .iter()
            .filter(|d| d.armed && d.t > takeoff + 2.0 && d.t < t_impact - 0.05)
            .collect();
        assert!(
            steady_fp.is_empty(),
            "{file}: false positives in steady flight {steady_fp:?}"
        );
    }
}

#[test]
fn simulated_pole_impacts_are_detected_on_the_100_hz_path() {
    let sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
    // The log is flown under one of the two compared below.
    assert!(["paper", "consistency"].contains(&sc.detector.as_str()));
    for seed in [1, 2, 3] {
        let mut log = LogCollector::default();
        let out = run(&sc, seed, &mut log);
        let t_hit = out.collisions[0].t;
        for name in ["paper", "consistency"] {
            let r = replay(&log.rows, &sc.vehicle, name, Some(&[t_hit])).unwrap();
            let latency = r.truth.unwrap().latencies_s[0]
                .unwrap_or_else(|| panic!("seed {seed} {name}: missed"));
            // 100 Hz sampling, 3 ms radio latency, the 30 Hz filter: well under the paper's 26 ms.
            assert!(latency <= 0.03, "seed {seed} {name}: latency {latency}");
            // The log stamps what the ground received when it received it: replayed, it gives
            // the run's own detections at the same times.
            let mut flown = sc.clone();
            flown.detector = name.into();
            let live = run(&flown, seed, &mut fcr::NoObserver);
            let replayed: Vec<f64> = r.detections.iter().map(|d| d.t).collect();
            let ran: Vec<f64> = live.detections.iter().map(|d| d.t).collect();
            // After the first detection the recovery flies on what the live detector saw, so
            // only the detector the log was flown under sees the same flight to its end.
            if name == sc.detector {
                assert_eq!(replayed, ran, "seed {seed} {name}");
            } else {
                assert_eq!(replayed[..1], ran[..1], "seed {seed} {name}");
            }
            // The point of collision lies ahead of the vehicle, on the pole's side.
            let d = r.detections.iter().find(|d| d.t >= t_hit).unwrap();
            let poc = d.poc.unwrap();
            let pole = [2.0, 0.0];
            let dist = (poc[0] - pole[0]).hypot(poc[1] - pole[1]);
            assert!(
                dist < 0.15,
                "seed {seed} {name}: POC {poc:?} is {dist} m from the pole axis"
            );
        }
    }
}

#[test]
fn steady_simulated_flight_gives_no_detection() {
    let sc = load_scenario(Path::new("scenarios/cf_calibration_flight.toml")).unwrap();
    let mut log = LogCollector::default();
    run(&sc, sc.seed, &mut log);
    let r = replay(&log.rows, &sc.vehicle, "consistency", Some(&[])).unwrap();
    assert!(r.detections.iter().all(|d| !d.armed), "{:?}", r.detections);
    assert!(r.armed_minutes > 0.4);
}

#[test]
fn cli_replays_a_log_as_json_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("h.csv");
    let o = fcr(&[
        "run",
        "scenarios/cf_pole_headon.toml",
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = fcr(&[
        "detect",
        log.to_str().unwrap(),
        "--vehicle",
        "vehicles/crazyflie2.toml",
        "--json",
        "--truth",
        "2.0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = &v["detections"][0];
    for key in ["t", "test", "residual", "poc"] {
        assert!(d.get(key).is_some(), "detection lacks {key}: {v}");
    }
    assert!(v["truth"]["false_positives_per_min"].is_number());
    // An unknown detector and a broken log are input errors.
    let o = fcr(&[
        "detect",
        log.to_str().unwrap(),
        "--vehicle",
        "vehicles/crazyflie2.toml",
        "--detector",
        "magic",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,9.8\n0.01,0,x,9.8,0,0,0,9.8\n",
    )
    .unwrap();
    let o = fcr(&[
        "detect",
        bad.to_str().unwrap(),
        "--vehicle",
        "vehicles/crazyflie2.toml",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.csv:3:3") && err.contains("field `ay`"),
        "{err}"
    );
    let detect = |log: &std::path::Path, extra: &[&str]| {
        let mut a = vec![
            "detect",
            log.to_str().unwrap(),
            "--vehicle",
            "vehicles/crazyflie2.toml",
        ];
        a.extend_from_slice(extra);
        fcr(&a)
    };
    // A column named twice: which one holds the samples is not for the reader to guess.
    let dup = dir.path().join("dup.csv");
    std::fs::write(
        &dup,
        "t,ax,ay,az,gx,gy,gz,thrust_acc,ax\n0.0,0,0,9.8,0,0,0,9.8,1\n",
    )
    .unwrap();
    let o = detect(&dup, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains("dup.csv:1:9")
            && err.contains("names `ax` twice (columns 2 and 9)"),
        "{err}"
    );
    // A low-level vehicle's log without its thrust commands is read, with a warning that says
    // what the detector then cannot test.
    let nan = dir.path().join("nan.csv");
    std::fs::write(
        &nan,
        "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,nan\n0.01,0,0,9.8,0,0,0,9.8\n",
    )
    .unwrap();
    let o = detect(&nan, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && err.contains("1 of 2 samples have no thrust_acc"),
        "{err}"
    );
    // `none` is no detector to replay with, and an impact time must be a time.
    let o = detect(&log, &["--detector", "none"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("needs a detector"),
        "{err}"
    );
    let o = detect(&log, &["--truth", "nan"]);
    assert_eq!(o.status.code(), Some(2));
    // Times that are not seconds (a nanosecond stamp) are refused at their line.
    let ns = dir.path().join("ns.csv");
    std::fs::write(
        &ns,
        "t,ax,ay,az,gx,gy,gz,thrust_acc\n1.7e18,0,0,9.8,0,0,0,9.8\n1.70000000001e18,0,0,9.8,0,0,0,9.8\n",
    )
    .unwrap();
    let o = detect(&ns, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("ns.csv:3:1") && err.contains("seconds"),
        "{err}"
    );
    // A zero quaternion (a lost pose, as some exporters write it) is no pose: no NaN point of
    // collision from it.
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let cols: Vec<&str> = header.split(',').collect();
    let q: Vec<usize> = ["qw", "qx", "qy", "qz"]
        .iter()
        .map(|n| cols.iter().position(|c| c == n).unwrap())
        .collect();
    let zeroed: String = std::iter::once(header.to_string())
        .chain(lines.map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            for &i in &q {
                f[i] = "0".into();
            }
            f.join(",")
        }))
        .map(|l| l + "\n")
        .collect();
    let zq = dir.path().join("zq.csv");
    std::fs::write(&zq, zeroed).unwrap();
    let o = detect(&zq, &["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let dets = v["detections"].as_array().unwrap();
    assert!(
        !dets.is_empty(),
        "the impact is still detected from the IMU: {v}"
    );
    for d in dets {
        assert!(
            d["poc"].is_null(),
            "a point of collision without an attitude: {d}"
        );
    }
    // With no pose at all, the whole log counts as armed: said, as it changes the false
    // positives.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("zq.csv: no mocap pose in any sample: the whole log counts as armed"),
        "{err}"
    );
    let o = detect(&log, &["--json"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("no mocap pose"));
    // A log stamped in milliseconds (the Crazyflie's own log timestamps are) still reads, with
    // a warning naming the field; the log in seconds gets none.
    assert!(!String::from_utf8_lossy(&o.stderr).contains("median time between samples"));
    let in_ms: String = std::iter::once(header.to_string())
        .chain(text.lines().skip(1).map(|l| {
            let (t, rest) = l.split_once(',').unwrap();
            format!("{},{rest}", t.parse::<f64>().unwrap() * 1000.0)
        }))
        .map(|l| l + "\n")
        .collect();
    let ms = dir.path().join("ms.csv");
    std::fs::write(&ms, in_ms).unwrap();
    let o = detect(&ms, &["--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success()
            && err.contains("ms.csv: field `t`: the median time between samples is 10")
            && err.contains("divide its times by 1000"),
        "{err}"
    );
    // A quaternion that is no rotation is refused at its line; a header with no samples, an
    // impact time outside the log and one named twice are input errors too.
    // The first sample with a pose, its qw made 5.
    let (k, posed) = text
        .lines()
        .enumerate()
        .skip(1)
        .find(|(_, l)| {
            l.split(',')
                .nth(q[0])
                .is_some_and(|c| c.parse::<f64>().is_ok_and(f64::is_finite))
        })
        .unwrap();
    let mut f: Vec<String> = posed.split(',').map(str::to_string).collect();
    f[q[0]] = "5".into();
    let scaled: String = text
        .lines()
        .enumerate()
        .map(|(j, l)| if j == k { f.join(",") } else { l.to_string() } + "\n")
        .collect();
    let sq = dir.path().join("sq.csv");
    std::fs::write(&sq, scaled).unwrap();
    let o = detect(&sq, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains(&format!("sq.csv:{}:{}", k + 1, q[0] + 1))
            && err.contains("expected a unit quaternion"),
        "{err}"
    );
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "t,ax,ay,az,gx,gy,gz,thrust_acc\n").unwrap();
    let o = detect(&empty, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("no samples"),
        "{err}"
    );
    for (truth, expect) in [
        ("1000", "outside the log"),
        ("2.0,2.0", "expected each impact once"),
        ("2.0,2.1", "less than the 0.3 s apart"),
    ] {
        let o = detect(&log, &["--truth", truth]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(2) && err.contains("--truth") && err.contains(expect),
            "{truth}: {err}"
        );
    }
}

#[test]
fn closed_loop_detection_is_scored_against_ground_truth() {
    let mut sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
    let epsilon = sc.vehicle.params.epsilon();
    for (name, max_latency) in [("paper", 0.04), ("consistency", 0.04)] {
        sc.detector = name.into();
        let out = run(&sc, sc.seed, &mut fcr::NoObserver);
        let first = out
            .detections
            .first()
            .unwrap_or_else(|| panic!("{name}: no detection"));
        let latency = first
            .latency_s
            .unwrap_or_else(|| panic!("{name}: first detection is a false positive"));
        assert!(latency <= max_latency, "{name}: latency {latency} s");
        let err = out.poc_error_m.unwrap();
        assert!(
            err <= 2.0 * epsilon,
            "{name}: POC error {err} m > 2 eps = {} m",
            2.0 * epsilon
        );
        // Head-on: the estimated direction of the contact is the true one within 30 degrees.
        let dir = first.poc_direction_error_deg.unwrap();
        assert!(dir < 30.0, "{name}: direction error {dir} deg");
        // The paper's eq. (2) at Δ = 20 m/s² also fires on the largest vibration spikes (as on
        // the real flights); the consistency detector must not.
        if name == "consistency" {
            assert_eq!(out.false_positives, 0, "{name}: {:?}", out.detections);
        }
    }
    sc.detector = "none".into();
    let out = run(&sc, sc.seed, &mut fcr::NoObserver);
    assert!(out.detections.is_empty() && out.poc_error_m.is_none());
}

#[test]
fn the_consistency_detector_on_the_1khz_imu_detects_within_10_ms_and_the_vehicle_recovers() {
    let sc = load_scenario(Path::new("scenarios/cf_pole_headon_1khz.toml")).unwrap();
    assert!(sc.detector_onboard && sc.detector == "consistency");
    for seed in [1, 2, 3] {
        let out = run(&sc, seed, &mut fcr::NoObserver);
        let latency = out.detections[0].latency_s.expect("detects the impact");
        assert!(latency <= 0.010, "seed {seed}: latency {latency} s");
        assert_eq!(out.false_positives, 0);
        assert!(
            out.survived && out.reached_goal,
            "seed {seed}: {:?}",
            out.final_position_m
        );
    }
}
