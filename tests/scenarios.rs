//! End-to-end: the bundled scenarios fly and produce the outcomes they are meant to show.

use std::path::Path;

use fcr::{NoObserver, Observer, Outcome, TickView, load_scenario, run};

fn fly(name: &str) -> (fcr::Scenario, Outcome) {
    let sc = load_scenario(Path::new(&format!("scenarios/{name}.toml"))).unwrap();
    let out = run(&sc, sc.seed, &mut NoObserver);
    (sc, out)
}

/// When the vehicle first came within `radius` of `goal` (true state).
struct FirstNear {
    goal: nalgebra::Vector3<f64>,
    radius: f64,
    t: Option<f64>,
}

impl Observer for FirstNear {
    fn on_tick(&mut self, v: &TickView<'_>) {
        if self.t.is_none() && (v.state.pos_world - self.goal).norm() < self.radius {
            self.t = Some(v.state.t);
        }
    }
}

#[test]
fn obstacle_free_missions_reach_their_goal_with_both_vehicles() {
    for name in ["cf_waypoints", "tello_waypoints"] {
        let sc = load_scenario(Path::new(&format!("scenarios/{name}.toml"))).unwrap();
        let mut near = FirstNear {
            goal: sc.mission.goal,
            radius: 0.2,
            t: None,
        };
        let out = run(&sc, sc.seed, &mut near);
        assert!(out.survived, "{name}: {:?}", out.crash_reason);
        assert!(
            out.reached_goal,
            "{name}: goal not reached, ended at {:?}",
            out.final_position_m
        );
        assert!(out.collisions.is_empty(), "{name}: {:?}", out.collisions);
        // Through both waypoints at cruise speed: the path is 4.6 m long, and the vehicle is
        // within 20 cm of the goal after the path's time at cruise speed and well before 1.5
        // times it. (Settling within the goal's 10 cm takes a few seconds more on the
        // Crazyflie: its position integrator, which held the drag at cruise speed, unwinds at
        // ki = 0.2 per second.)
        let t = near
            .t
            .unwrap_or_else(|| panic!("{name}: never within 20 cm of the goal"));
        let min_time = (4.6 - 0.2) / sc.mission.cruise_speed;
        assert!(
            t > min_time && t < 1.5 * min_time,
            "{name}: within 20 cm of the goal after {t} s"
        );
        assert!(out.time_to_goal_s.unwrap() >= t, "{name}");
    }
}

#[test]
fn pole_and_wall_scenarios_record_the_collision_at_the_approach_speed() {
    for (name, obstacle) in [
        ("cf_pole_headon", "pole"),
        ("cf_pole_graze", "pole"),
        ("tello_wall_0", "wall"),
        ("tello_wall_30", "wall"),
        ("tello_wall_m30", "wall"),
    ] {
        let (sc, out) = fly(name);
        let c = out
            .collisions
            .first()
            .unwrap_or_else(|| panic!("{name}: no collision recorded"));
        assert_eq!(c.obstacle, obstacle, "{name}");
        let approach = sc.mission.cruise_speed;
        let rel = (c.speed - approach).abs() / approach;
        assert!(
            rel < 0.10,
            "{name}: impact at {} m/s, approach {approach} m/s",
            c.speed
        );
        // The first touch is a real one: the normal points from the obstacle at the vehicle,
        // which came from its start.
        let n = nalgebra::Vector3::from(c.normal);
        assert!((n.norm() - 1.0).abs() < 1e-3, "{name}: normal {n:?}");
        let towards_start = (sc.start.position - nalgebra::Vector3::from(c.point)).normalize();
        assert!(
            n.dot(&towards_start) > 0.5,
            "{name}: normal {n:?} does not face the approach {towards_start:?}"
        );
    }
}

#[test]
fn grazing_clips_one_side_and_head_on_hits_the_front() {
    let (_, graze) = fly("cf_pole_graze");
    let first = &graze.collisions[0];
    // The pole is at +y: the front-left rotor (rotor3) clips it.
    assert_eq!(first.part, "rotor3");
    assert!(
        graze
            .collisions
            .iter()
            .take_while(|c| c.t < first.t + 0.01)
            .all(|c| c.part != "rotor0")
    );
    let (_, head_on) = fly("cf_pole_headon");
    let parts: Vec<&str> = head_on
        .collisions
        .iter()
        .take(2)
        .map(|c| c.part.as_str())
        .collect();
    assert!(
        parts.contains(&"rotor0") && parts.contains(&"rotor3"),
        "{parts:?}"
    );
}

#[test]
fn crazyflie_recovers_from_a_head_on_pole_hit_and_reaches_the_goal() {
    let mut sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
    let out = run(&sc, sc.seed, &mut NoObserver);
    assert!(out.survived, "{:?}", out.crash_reason);
    assert!(out.reached_goal, "ended at {:?}", out.final_position_m);
    let first = &out.collisions[0];
    // Both front propellers touch at the first impact; nothing touches the pole again.
    assert!(
        out.collisions.iter().all(|c| c.t - first.t < 0.05),
        "repeat collision: {:?}",
        out.collisions
    );
    // Without recovery the mission flies on into the pole and hits it again (the rate loop
    // rides out both blows at this seed; over seeds 1-8 see the README's scenario table).
    sc.detector = "none".into();
    let none = run(&sc, sc.seed, &mut NoObserver);
    assert!(
        !none.survived || none.repeat_collisions > 0,
        "no recovery should crash or hit the pole again: {none:?}"
    );
}

#[test]
fn a_propeller_strike_spins_the_crazyflie_and_it_recovers() {
    let sc = load_scenario(Path::new("scenarios/cf_pole_propeller.toml")).unwrap();
    let out = run(&sc, sc.seed, &mut NoObserver);
    assert!(out.survived, "{:?}", out.crash_reason);
    assert!(out.reached_goal, "ended at {:?}", out.final_position_m);
    let first = &out.collisions[0];
    // The front-right propeller takes the blow, and spins the airframe the way a blade pushed
    // back by the pole does (counter-clockwise for the clockwise M1, as in cf_real_09).
    assert_eq!(first.part, "rotor0");
    let t = out.table_i.expect("Table I factors of the collision");
    assert!(
        t.crash_angular_rate[2] > 5.0,
        "yaw rate {:?}",
        t.crash_angular_rate
    );
    // One crash: the spin may bring the neighbouring propeller onto the pole within 0.1 s;
    // nothing touches it after that.
    assert!(
        out.collisions.iter().all(|c| c.t - first.t < 0.1),
        "repeat collision: {:?}",
        out.collisions
    );
}

/// Distance of the vehicle to the wall's center plane, and the phase, at every tick.
#[derive(Default)]
struct WallTrack {
    normal: nalgebra::Vector2<f64>,
    center: nalgebra::Vector2<f64>,
    samples: Vec<(f64, f64, fcr_controllers::recovery::Phase)>,
}

impl fcr::Observer for WallTrack {
    fn on_tick(&mut self, v: &fcr::TickView<'_>) {
        let d = (v.state.pos_world.xy() - self.center)
            .dot(&self.normal)
            .abs();
        self.samples.push((v.state.t, d, v.phase));
    }
}

#[test]
fn tello_detects_the_wall_backs_away_and_reaches_the_goal_in_three_orientations() {
    use fcr_controllers::recovery::Phase;
    for name in ["tello_wall_0", "tello_wall_30", "tello_wall_m30"] {
        let sc = load_scenario(Path::new(&format!("scenarios/{name}.toml"))).unwrap();
        let (center, yaw) = match sc.obstacles[0].kind {
            fcr_sim::world::ObstacleKind::Wall { center, yaw, .. } => {
                (nalgebra::Vector2::new(center[0], center[1]), yaw)
            }
            ref other => panic!("{name}: {other:?}"),
        };
        for seed in 1..=5 {
            let mut track = WallTrack {
                normal: nalgebra::Vector2::new(-yaw.sin(), yaw.cos()),
                center,
                ..Default::default()
            };
            let out = run(&sc, seed, &mut track);
            assert!(out.survived, "{name} seed {seed}: {:?}", out.crash_reason);
            let det = out
                .detections
                .iter()
                .find(|d| d.latency_s.is_some())
                .unwrap_or_else(|| panic!("{name} seed {seed}: {:?}", out.detections));
            // Away from the wall: the retreat that follows the detection ends at least 0.5 m
            // farther from the wall than the vehicle was when it detected the collision.
            let at = |t: f64| track.samples.iter().find(|s| s.0 >= t).unwrap();
            let retreat_end = track
                .samples
                .iter()
                .skip_while(|s| s.0 < det.t || s.2 != Phase::Retreat)
                .find(|s| s.2 != Phase::Retreat)
                .unwrap();
            assert!(
                retreat_end.1 > at(det.t).1 + 0.5,
                "{name} seed {seed}: {} m from the wall at detection, {} m after the retreat",
                at(det.t).1,
                retreat_end.1
            );
            assert!(
                out.reached_goal,
                "{name} seed {seed}: goal not reached, {} at {:?}",
                out.final_phase, out.final_position_m
            );
        }
    }
}

#[test]
fn recovery_metrics_are_reported() {
    let (_, out) = fly("cf_pole_headon");
    assert_eq!(out.recovered, Some(true));
    let t = out.time_to_stable_s.unwrap();
    assert!(t > 0.0 && t < 3.0, "time to stable {t}");
    // Both front propellers stalled: it drops before it is level and climbing again (0.23 m
    // here; the real cf_real_09 dropped 0.8 m and recovered).
    let lost = out.altitude_lost_m.unwrap();
    assert!((0.0..0.9).contains(&lost), "altitude lost {lost}");
    assert_eq!(out.repeat_collisions, 0);
    let (_, quiet) = fly("cf_waypoints");
    assert_eq!(
        (
            quiet.recovered,
            quiet.time_to_stable_s,
            quiet.altitude_lost_m
        ),
        (None, None, None)
    );
}

#[test]
fn goal_behind_a_pole_is_reached_or_the_vehicle_lands_safely() {
    let sc = load_scenario(Path::new("scenarios/cf_goal_behind_pole.toml")).unwrap();
    for seed in 1..=6 {
        let out = run(&sc, seed, &mut NoObserver);
        assert!(out.survived, "seed {seed}: {:?}", out.crash_reason);
        assert!(
            out.reached_goal || out.final_phase == "landed",
            "seed {seed}: neither at the goal nor landed but {} at {:?}",
            out.final_phase,
            out.final_position_m
        );
        // The potential field keeps it off the pole: at most a gentle touch while it flies
        // round (slow pushes are not yet detected).
        for c in out
            .collisions
            .iter()
            .filter(|c| c.t > out.collisions[0].t + 0.1)
        {
            assert!(
                c.speed < 0.3,
                "seed {seed}: hit the pole again at {} m/s",
                c.speed
            );
        }
    }
}

#[test]
fn gusts_push_the_vehicle_and_stay_reproducible() {
    let text = |gust: f64| {
        format!(
            "vehicle = \"vehicles/crazyflie2.toml\"\nduration_s = 5.0\n[start]\nposition_m = [0.0, 0.0, 1.0]\n\
             [mission]\ngoal_m = [0.0, 0.0, 1.0]\ncruise_speed_mps = 0.5\nstop_at_goal = false\n\
             [wind]\nvelocity_mps = [0.0, 0.0, 0.0]\ngust_std_mps = {gust}\n"
        )
    };
    let path = Path::new("gust.toml");
    let calm = fcr::config::parse_scenario(path, &text(0.0)).unwrap();
    let gusty = fcr::config::parse_scenario(path, &text(1.0)).unwrap();
    let a = run(&gusty, 3, &mut NoObserver);
    let b = run(&gusty, 3, &mut NoObserver);
    assert_eq!(a, b, "same seed, same gusts");
    let c = run(&calm, 3, &mut NoObserver);
    let dist = |o: &Outcome| {
        nalgebra::Vector3::from(o.final_position_m)
            .metric_distance(&nalgebra::Vector3::new(0.0, 0.0, 1.0))
    };
    assert!(
        dist(&a) > 5.0 * dist(&c).max(0.005),
        "gusts {} m vs calm {} m",
        dist(&a),
        dist(&c)
    );
}

#[test]
fn gentle_head_on_touches_are_survived_with_one_propeller_or_two() {
    // 0.3 m/s into the pole, between the two front propellers (heading 0) and on one
    // (heading 45 deg): seeds 1-5 each detect it, survive and reach the goal.
    for yaw_deg in [0.0f64, 45.0] {
        let mut sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
        sc.mission.cruise_speed = 0.3;
        sc.duration_s = 30.0;
        sc.start.yaw = yaw_deg.to_radians();
        sc.mission.yaw = sc.start.yaw;
        for seed in 1..=5 {
            let out = run(&sc, seed, &mut NoObserver);
            let c = out.collisions.first().expect("touches the pole");
            assert!((c.speed - 0.3).abs() < 0.05, "impact at {} m/s", c.speed);
            assert!(
                out.detections.first().and_then(|d| d.latency_s).is_some(),
                "yaw {yaw_deg}, seed {seed}: not detected"
            );
            assert!(
                out.survived && out.reached_goal,
                "yaw {yaw_deg}, seed {seed}: {:?} at {:?}",
                out.crash_reason,
                out.final_position_m
            );
        }
    }
}

#[test]
fn no_bundled_flight_stays_on_an_obstacle_half_a_second_unnoticed() {
    // Every single-run scenario with seeds 1-3, and runs of the envelope sweeps at all speeds:
    // no obstacle contact lasts 0.5 s without a detection in that time.
    let mut flown = 0;
    for entry in std::fs::read_dir("scenarios").unwrap() {
        let path = entry.unwrap().path();
        let sc = load_scenario(&path).unwrap();
        let name = sc.name.clone();
        if name.starts_with("envelope_") {
            for i in 0..30 {
                let r = fcr::sweep::run_one(&sc, i);
                let out = r.outcome.unwrap();
                assert_eq!(
                    out.long_contacts_undetected, 0,
                    "{name} run {i}: {:?}",
                    out.collisions
                );
                flown += 1;
            }
        } else if sc.monte_carlo.is_none() && sc.detector != "none" {
            for seed in 1..=3 {
                let out = run(&sc, seed, &mut NoObserver);
                assert_eq!(
                    out.long_contacts_undetected, 0,
                    "{name} seed {seed}: {:?}",
                    out.collisions
                );
                flown += 1;
            }
        }
    }
    assert!(flown > 100, "{flown} flights");
}
