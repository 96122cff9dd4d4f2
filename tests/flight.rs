//! A flight stepped from outside: the same flight as `run`, an outside detector scored like a
//! built-in one, and an outside command in place of the mission.

use std::path::Path;

use fcr::closed_loop::Observers;
use fcr::{ExternalCommand, Flight, NoObserver, Observer, TickView, load_scenario, run};
use fcr_controllers::detector::{Detection, Detector, Test};
use fcr_controllers::messages::{AttitudeTarget, ImuSample};
use nalgebra::{UnitQuaternion, Vector3};

fn scenario(name: &str) -> fcr::Scenario {
    load_scenario(Path::new(&format!("scenarios/{name}.toml"))).unwrap()
}

#[test]
fn stepping_a_flight_to_its_end_is_the_run() {
    for (name, seed) in [
        ("cf_pole_headon", 1),
        ("tello_wall_0", 2),
        ("cf_pole_graze", 3),
    ] {
        let sc = scenario(name);
        let mut f = Flight::new(&sc, seed);
        let mut n = 0;
        while !f.finished() {
            f.step();
            n += 1;
        }
        let stepped = serde_json::to_string(&f.outcome()).unwrap();
        let ran = serde_json::to_string(&run(&sc, seed, &mut NoObserver)).unwrap();
        assert_eq!(stepped, ran, "{name}");
        assert_eq!(n, f.ticks());
        // Stepping a finished flight changes nothing.
        f.step();
        assert_eq!(serde_json::to_string(&f.outcome()).unwrap(), ran);
    }
}

/// Counts the ticks it is shown.
struct Ticks(u64);

impl Observer for Ticks {
    fn on_tick(&mut self, view: &TickView<'_>) {
        self.0 += 1;
        assert_eq!(view.tick, self.0, "every tick, in order");
    }
}

#[test]
fn an_observer_sees_every_tick_alone_or_beside_one_that_does_not_look() {
    let sc = scenario("cf_pole_headon");
    let quiet = serde_json::to_string(&run(&sc, 4, &mut NoObserver)).unwrap();
    let mut alone = Ticks(0);
    let seen = serde_json::to_string(&run(&sc, 4, &mut alone)).unwrap();
    let (mut none, mut counted) = (NoObserver, Ticks(0));
    let mut both = Observers(vec![&mut none, &mut counted]);
    assert!(both.observes_ticks() && !NoObserver.observes_ticks());
    let beside = serde_json::to_string(&run(&sc, 4, &mut both)).unwrap();
    assert_eq!(quiet, seen);
    assert_eq!(quiet, beside);
    let ticks = sc.duration_s / sc.dt();
    assert!(
        alone.0 > 0 && alone.0 as f64 <= ticks + 1.0,
        "{} ticks",
        alone.0
    );
    assert_eq!(alone.0, counted.0);
}

/// |a_xy| past a threshold on the telemetry: the paper's eq. (2) written outside the crate.
struct Spike(f64);

impl Detector for Spike {
    fn name(&self) -> &str {
        "spike"
    }
    fn on_imu(&mut self, s: &ImuSample) -> Option<Detection> {
        let a = s.accel_body.xy().norm();
        (a > self.0).then(|| Detection::of(s, Test::Named("spike"), a, self.0))
    }
}

#[test]
fn an_outside_detector_is_scored_and_drives_the_recovery() {
    let sc = scenario("cf_pole_headon");
    let mut f = Flight::with_detector(&sc, 1, Some(Box::new(Spike(20.0))));
    while !f.finished() {
        f.step();
    }
    let out = f.outcome();
    assert_eq!(out.detector, "spike");
    let first = out
        .detections
        .first()
        .expect("the head-on impact is detected");
    assert_eq!(first.test, "spike");
    assert_eq!(first.cause, "obstacle");
    assert!(first.latency_s.unwrap() < 0.05, "{first:?}");
    // It recovers from the impact (the recovery supervisor heard of it); a detector this
    // plain also fires on vibration later, which the outcome counts as false positives.
    assert_eq!(out.recovered, Some(true), "{out:?}");
    assert!(out.survived, "{out:?}");
    // Without any detector there is no recovery: the mission flies on into the pole.
    let mut blind = Flight::with_detector(&sc, 1, None);
    while !blind.finished() {
        blind.step();
    }
    let blind = blind.outcome();
    assert!(blind.detections.is_empty());
    assert_eq!(blind.detector, "none");
    assert!(blind.repeat_collisions > 0 || !blind.survived, "{blind:?}");
}

#[test]
fn an_outside_command_flies_the_vehicle() {
    let sc = scenario("cf_waypoints");
    let mut f = Flight::new(&sc, 1);
    for _ in 0..500 {
        f.step();
    }
    let x0 = f.observation().mocap.unwrap().pos_world;
    // 0.5 m/s along -y for 2 s, whatever the mission wants.
    f.command(Some(ExternalCommand::Velocity {
        vel_world: Vector3::new(0.0, -0.5, 0.0),
        yaw: 0.0,
    }));
    for _ in 0..2000 {
        f.step();
    }
    let o = f.observation();
    let v = o.mocap.unwrap().vel_world;
    assert!((v.y + 0.5).abs() < 0.15 && v.x.abs() < 0.15, "{v:?}");
    let moved = o.mocap.unwrap().pos_world - x0;
    assert!(moved.y < -0.6, "{moved:?}");
    // An attitude target tilted about x accelerates the vehicle along -y... and +y when
    // tilted the other way: the command reaches the vehicle as it is.
    let tilt = UnitQuaternion::from_euler_angles(-0.2, 0.0, 0.0);
    f.command(Some(ExternalCommand::Attitude(AttitudeTarget {
        thrust_acc: fcr_controllers::GRAVITY / 0.2f64.cos(),
        q_world_body: tilt,
    })));
    for _ in 0..600 {
        f.step();
    }
    let a = f.observation().attitude_command.unwrap();
    assert_eq!(a.q_world_body, tilt);
    let v2 = f.observation().mocap.unwrap().vel_world;
    assert!(v2.y > v.y + 0.3, "{v:?} -> {v2:?}");
    // The observation holds what the ground computer received: no later than the true state.
    let o = f.observation();
    assert!(o.mocap.unwrap().t <= o.t && o.imu.unwrap().t <= o.t);
}

#[test]
fn a_stop_stops_the_motors_whatever_the_attitude_error() {
    // Hovering, told to fly a target 0.5 rad in roll and 1 rad in yaw away with no thrust, then
    // to stop: from when the stop has crossed the link, every rotor command is the motors'
    // minimum and the vehicle falls. A zero thrust in an attitude command is not a stop: the
    // mixer serves roll and pitch first and runs two rotors to turn the vehicle (the
    // supervisor's motors-off command on the ground was such a command until the stop, and
    // flew spinning vehicles off the ground).
    let sc = scenario("cf_hover");
    let tilted = AttitudeTarget {
        thrust_acc: 0.0,
        q_world_body: UnitQuaternion::from_euler_angles(0.5, 0.0, 1.0),
    };
    let fly = |stop: bool| {
        let mut f = Flight::new(&sc, 1);
        for _ in 0..1000 {
            f.step();
        }
        f.command(Some(ExternalCommand::Attitude(tilted)));
        for _ in 0..10 {
            f.step();
        }
        if stop {
            f.command(Some(ExternalCommand::Stop));
        }
        let mut most = 0.0f64;
        for k in 0..300 {
            f.step();
            // Once the command has crossed the link (its latency is some 10 ms).
            if k >= 50 {
                most = most.max(f.view().rotor_commands.iter().copied().fold(0.0, f64::max));
            }
        }
        assert!(!f.crashed());
        (most, f.observation().imu.unwrap().accel_body.norm())
    };
    let (flown, _) = fly(false);
    assert!(
        flown > 1e-3,
        "a zero thrust command ran no rotor ({flown} N)"
    );
    let min = sc.vehicle.params.motor.thrust_min_n;
    let (stopped, force) = fly(true);
    assert_eq!(stopped, min.max(0.0), "a rotor ran after the stop");
    // The thrust decays with the motors' lag (some 70 ms): after 0.3 s it is nearly gone.
    assert!(
        force < 0.6,
        "specific force {force} m/s^2: not falling freely"
    );
}

/// The position integrators learn the tumble and the fall of a collision while the vehicle
/// stabilizes; once it is stable they start again from zero, so that none of that transient
/// holds the vehicle off its setpoint on the way to the goal.
#[test]
fn the_position_integrators_start_again_once_the_vehicle_is_stable() {
    use fcr_controllers::messages::MocapSample;
    use fcr_controllers::recovery::Phase;
    use fcr_controllers::stack::OffboardStack;
    let sc = scenario("cf_pole_headon");
    let v = &sc.vehicle;
    let mut stack = OffboardStack::attitude(&v.stack, sc.mission.clone())
        .unwrap()
        .with_recovery(v.recovery, v.params.epsilon());
    let dt = 1.0 / v.stack.rates.offboard_hz;
    let mut t = 0.0;
    let mut tick = |stack: &mut OffboardStack, z: f64, rate: f64| {
        t += dt;
        stack.on_telemetry(&ImuSample {
            t,
            accel_body: Vector3::new(0.0, 0.0, 9.81),
            gyro_body: Vector3::new(rate, 0.0, 0.0),
        });
        stack.on_mocap(&MocapSample {
            t,
            pos_world: Vector3::new(0.0, 0.0, z),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::identity(),
        });
        stack.step();
        (stack.phase(), stack.position_integrals().unwrap())
    };
    // Hovering at the start, then the collision: 0.5 m below where it was, still turning.
    for _ in 0..50 {
        tick(&mut stack, 1.0, 0.0);
    }
    // The point of collision a metre away: clear of it, as the supervisor asks.
    stack.on_detection(Some(Vector3::new(1.0, 0.0, 1.0)));
    assert_eq!(stack.phase(), Phase::Stabilize);
    let mut wound = Vector3::zeros();
    for _ in 0..50 {
        let (phase, i) = tick(&mut stack, 0.5, 5.0);
        assert_eq!(phase, Phase::Stabilize, "stable while turning at 5 rad/s");
        wound = i;
    }
    // The fall wound the z integrator up (half a metre below the setpoint for 0.5 s).
    assert!(wound.z > 0.1, "z integrator after the fall {wound}");
    // Still now: stable after the hold, and the integrators start from zero.
    let mut left = None;
    for k in 0..100 {
        let (phase, i) = tick(&mut stack, 0.5, 0.0);
        if phase != Phase::Stabilize {
            left = Some((k, i));
            break;
        }
    }
    let (k, i) = left.expect("the vehicle stabilizes once still");
    // (That step's own update has integrated once: z error 0.5 m times ki = 1 over 10 ms.)
    assert!(
        i.norm() < 0.01,
        "integrators {i} on leaving Stabilize (step {k}), {wound} before"
    );
}
