//! Extreme but valid flights complete; numerical faults stop a run with a reason and a time and
//! never stop a sweep; results are deterministic.

mod common;

use std::path::Path;

use common::{fcr, scenario};
use fcr::{NoObserver, Outcome, load_scenario, run};

fn fly(path: &Path) -> Outcome {
    let sc = load_scenario(path).unwrap_or_else(|e| panic!("{e}"));
    run(&sc, sc.seed, &mut NoObserver)
}

/// A crash must come with its reason and time; a run that ends early must say why.
fn assert_accounted(name: &str, o: &Outcome) {
    assert!(o.flight_time_s > 0.0, "{name}");
    assert_eq!(o.crash_reason.is_some(), o.crash_time_s.is_some(), "{name}");
    if !o.survived {
        assert!(o.crash_time_s.unwrap() <= o.flight_time_s + 1e-9, "{name}");
    }
    // Valid flights crash physically, if at all: never a numerical divergence.
    let reason = o.crash_reason.as_deref().unwrap_or("");
    assert!(!reason.starts_with("diverged"), "{name}: {reason}");
}

#[test]
fn extreme_but_valid_flights_complete() {
    let tmp = tempfile::tempdir().unwrap();
    let pole = "[[obstacles]]\ntype = \"pole\"\nname = \"pole\"\nbase_m = [2.0, 0.0]\nradius_m = 0.03\nheight_m = 2.0\n";
    // 10 m/s into a pole.
    let p = scenario(
        tmp.path(),
        "fast_pole",
        &format!(
            "duration_s = 3.0\n[start]\nposition_m = [1.85, 0.0, 1.0]\nvelocity_mps = [10.0, 0.0, 0.0]\n[mission]\ngoal_m = [4.0, 0.0, 1.0]\ncruise_speed_mps = 10.0\nmax_accel_mps2 = 10.0\n{pole}"
        ),
    );
    let o = fly(&p);
    assert_accounted("fast_pole", &o);
    assert!(
        (o.collisions[0].speed - 10.0).abs() < 1.5,
        "{:?}",
        o.collisions.first()
    );
    // Upside down at 2 m.
    let p = scenario(
        tmp.path(),
        "upside_down",
        "duration_s = 4.0\n[start]\nposition_m = [0.0, 0.0, 2.0]\nroll_deg = 180.0\n[mission]\ngoal_m = [0.0, 0.0, 1.0]\ncruise_speed_mps = 0.5\n",
    );
    let o = fly(&p);
    assert_accounted("upside_down", &o);
    // The stack turns it over before the ground: inverted thrust would have driven it down
    // the 2 m within about half a second; it ends the 4 s still flying, above 1 m.
    assert!(
        o.survived && o.final_position_m[2] > 1.0 && o.ground_contacts == 0,
        "started upside down: {:?} at {:?}",
        o.crash_reason,
        o.final_position_m
    );
    // A 1 mm wall at 10 m/s: hit, not passed.
    let p = scenario(tmp.path(), "foil", &foil_body(10.0));
    let o = fly(&p);
    assert_accounted("foil", &o);
    assert!(!o.collisions.is_empty());
    assert!(
        o.final_position_m[0] < 3.0,
        "went through: {:?}",
        o.final_position_m
    );
    // A forest of 150 poles crossed at 2 m/s.
    let mut forest = String::from(
        "duration_s = 8.0\n[start]\nposition_m = [-1.0, 0.05, 1.0]\n[mission]\ngoal_m = [16.0, 0.05, 1.0]\ncruise_speed_mps = 2.0\n",
    );
    for i in 0..150 {
        let (x, y) = ((i % 15) as f64 + 0.5, (i / 15) as f64 * 0.6 - 2.7);
        forest.push_str(&format!(
            "[[obstacles]]\ntype = \"pole\"\nname = \"p{i}\"\nbase_m = [{x}, {y}]\nradius_m = 0.02\nheight_m = 3.0\n"
        ));
    }
    let p = scenario(tmp.path(), "forest", &forest);
    let o = fly(&p);
    assert_accounted("forest", &o);
    // Every contact is with a pole of the forest, and the flight ends past the rows it
    // reached or with a physical crash among them.
    assert!(
        o.collisions.iter().all(|c| c.obstacle.starts_with('p')),
        "{:?}",
        o.collisions
    );
    assert!(
        o.final_position_m[0] > 1.0 || !o.survived,
        "stuck at the forest's edge: {:?}",
        o.final_position_m
    );
}

/// Straight at a 1 mm wall at x = 3 from x = 2.5 with `speed` m/s.
fn foil_body(speed: f64) -> String {
    foil_body_from(2.5, speed)
}

/// Straight at a 1 mm wall at x = 3 from `x0` with `speed` m/s.
fn foil_body_from(x0: f64, speed: f64) -> String {
    format!(
        "duration_s = 2.0\n[start]\nposition_m = [{x0}, 0.0, 1.0]\nvelocity_mps = [{speed}, 0.0, 0.0]\n[mission]\ngoal_m = [6.0, 0.0, 1.0]\ncruise_speed_mps = 2.0\n[[obstacles]]\ntype = \"wall\"\nname = \"foil\"\ncenter_m = [3.0, 0.0, 1.0]\nsize_m = [0.001, 2.0, 2.0]\n"
    )
}

#[test]
fn tunnelling_through_an_obstacle_stops_the_run_with_its_reason_and_time() {
    let tmp = tempfile::tempdir().unwrap();
    // At 70 m/s a 1 kHz step moves 70 mm, less than the airframe's 111 mm from the rear
    // propeller's edge to the front one's: some pose of the vehicle overlaps the foil unless
    // the poses fall just so. From x = 2.517 they fall at 2.517 + 0.07 k (drag and the
    // controller take less than 1 mm off in the 7 steps): after 6 steps the centre is at
    // 2.937, the front propellers' edges 55.5 mm ahead still 6.5 mm short of the foil's face
    // at 2.9995, and after the 7th it is 6.5 mm past the foil. The centre of mass goes
    // through the foil with no part ever touching it, which is what the check must catch. (A
    // pose that overlaps the foil is met by the contact model with a depth no compliant layer
    // has: the run then ends as diverged, on its speed or rate, one of the tests below.)
    let o = fly(&scenario(
        tmp.path(),
        "bullet",
        &foil_body_from(2.517, 70.0),
    ));
    assert!(!o.survived);
    let reason = o.crash_reason.as_deref().unwrap();
    assert!(reason.contains("tunnelled into `foil`"), "{reason}");
    // From 0.5 m away: within a few steps of reaching the wall.
    let t = o.crash_time_s.unwrap();
    assert!(t < 0.5 / 70.0 + 0.01, "stopped at {t} s");
    assert!((o.flight_time_s - t).abs() < 1e-9, "the run stops there");
}

#[test]
fn diverging_runs_are_marked_and_never_stop_a_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let mut body = foil_body(1.0);
    body.push_str("[monte_carlo]\nruns = 12\nbase_seed = 5\n[monte_carlo.vary]\n\"start.velocity_mps[0]\" = { dist = \"uniform\", min = 1.0, max = 99.0 }\n");
    let p = scenario(tmp.path(), "foil_sweep", &body);
    let out = tmp.path().join("out");
    let o = fcr(&["sweep", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(text.lines().count(), 13, "every run has its row");
    let tunnelled = text.lines().filter(|l| l.contains("tunnelled")).count();
    assert!(
        tunnelled > 0 && tunnelled < 12,
        "{tunnelled} of 12 tunnelled:\n{text}"
    );
}

#[test]
fn runs_are_deterministic_whatever_watches_them() {
    let sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
    let a = serde_json::to_string(&run(&sc, 3, &mut NoObserver)).unwrap();
    let b = serde_json::to_string(&run(&sc, 3, &mut NoObserver)).unwrap();
    assert_eq!(a, b, "the same seed twice in one process");
    // Recording to Rerun and writing a flight log change nothing.
    let tmp = tempfile::tempdir().unwrap();
    let (rrd, log) = (tmp.path().join("r.rrd"), tmp.path().join("l.csv"));
    let o = fcr(&[
        "run",
        "scenarios/cf_pole_headon.toml",
        "--seed",
        "3",
        "--json",
        "--rerun",
        rrd.to_str().unwrap(),
        "--flight-log",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), a);
    // A different seed is a different flight.
    let c = serde_json::to_string(&run(&sc, 4, &mut NoObserver)).unwrap();
    assert_ne!(a, c);
}
