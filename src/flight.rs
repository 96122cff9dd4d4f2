//! One flight of a scenario, advanced a physics tick at a time: [`Flight::step`] runs the
//! stages of the closed loop in the order of the Crazyflie stabilizer loop (sensors due ->
//! ground computer at its rate -> radio link -> the vehicle's own loops -> motors and physics
//! -> ground truth). [`crate::closed_loop::run`] is a loop over it; a caller that steps it
//! itself can read what the ground computer sees ([`Flight::observation`]), replace the
//! built-in detector ([`Flight::with_detector`]) and take command ([`Flight::command`]).

use fcr_controllers::config::Rates;
use fcr_controllers::detector::{Detection, Detector, Residuals, build as build_detector};
use fcr_controllers::messages::{
    AttitudeTarget, ImuSample, LinkCommand, MocapSample, VelocityTarget,
};
use fcr_controllers::rate::Every;
use fcr_controllers::recovery::Phase;
use fcr_controllers::stack::{OffboardStack, OnboardStack};
use fcr_sim::delay::{DelayLine, ticks};
use fcr_sim::internal::InternalController;
use fcr_sim::motor::Motors;
use fcr_sim::params::Interface;
use fcr_sim::rng::{Stream, stream};
use fcr_sim::sensors::{Imu, ImuReading, Mocap, MocapReading};
use fcr_sim::world::TrueState;
use fcr_sim::{Lockstep, World};
use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

mod ground;
mod lockstep;
mod outcome;
mod stages;
pub use lockstep::Flights;

use crate::closed_loop::{GroundDetection, TickView};
use crate::config::Scenario;
use crate::outcome::{Monitor, RecoveryTracker, TableITracker};

/// A message on the radio link from the ground computer to the vehicle.
#[derive(Debug, Clone, Copy)]
enum Uplink {
    Command(LinkCommand),
    Pose(MocapSample),
}

/// The vehicle side of the link (one per run, so the size difference does not matter).
#[allow(clippy::large_enum_variant)]
enum OnVehicle {
    LowLevel(Box<OnboardStack>),
    Velocity {
        internal: InternalController,
        target: VelocityTarget,
    },
}

/// A command from outside the built-in stack, sent by the ground computer at its rate in place
/// of the mission's and the supervisor's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExternalCommand {
    /// Fly this world velocity (m/s) with this heading (rad): through the position controller
    /// on a low-level vehicle, as a velocity command on a velocity-command vehicle.
    Velocity {
        /// World velocity (m/s).
        vel_world: Vector3<f64>,
        /// Heading (rad).
        yaw: f64,
    },
    /// Send this attitude and collective thrust target as it is (low-level vehicles only).
    Attitude(AttitudeTarget),
    /// Stop the motors ([`LinkCommand::Stop`], low-level vehicles only), until an attitude
    /// command.
    Stop,
}

/// What the ground computer has received by the end of a tick: no true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Simulated time at the end of the tick (s).
    pub t: f64,
    /// The latest mocap sample (position, velocity, attitude, and its own time).
    pub mocap: Option<MocapSample>,
    /// The latest IMU telemetry sample (body-frame specific force and rate, and its time).
    pub imu: Option<ImuSample>,
    /// The latest attitude command sent (low-level vehicles).
    pub attitude_command: Option<AttitudeTarget>,
    /// The latest velocity command sent (velocity-command vehicles).
    pub velocity_command: Option<VelocityTarget>,
    /// Detections so far.
    pub detections: usize,
    /// The recovery supervisor's phase.
    pub phase: Phase,
}

/// What a tick carries across rapier's step.
#[derive(Debug, Clone, Copy)]
struct Pending {
    t: f64,
    thrusts: [f64; 4],
    before: Vector3<f64>,
}

/// The true state when the fault response began: what it had to answer.
#[derive(Clone, Copy)]
struct ResponseState {
    height_m: f64,
    vz_mps: f64,
    tilt_deg: f64,
    yaw_rate_radps: f64,
}

/// The schedules of the loops a tick may run.
#[derive(Clone, Copy)]
struct Loops {
    offboard: Every,
    attitude: Every,
    /// The rate loop, or a velocity-command vehicle's internal controller.
    rate: Every,
}

impl Loops {
    fn new(physics_hz: f64, rates: &Rates, on_vehicle: &OnVehicle) -> Self {
        let rate_hz = match on_vehicle {
            OnVehicle::LowLevel(_) => rates.rate_hz,
            OnVehicle::Velocity { internal, .. } => internal.rate_hz(),
        };
        Self {
            offboard: Every::new(physics_hz, rates.offboard_hz),
            attitude: Every::new(physics_hz, rates.attitude_hz),
            rate: Every::new(physics_hz, rate_hz),
        }
    }
}

/// One flight of a scenario with a seed.
pub struct Flight {
    sc: Scenario,
    seed: u64,
    dt: f64,
    world: World,
    blade_strikes: bool,
    motors: Motors,
    imu: Imu,
    hover_total: f64,
    mocap: Mocap,
    uplink: DelayLine<Uplink>,
    downlink: DelayLine<ImuReading>,
    telemetry_every: u64,
    every: Loops,
    imu_count: u64,
    imu_batch: Vec<ImuReading>,
    ground_batch: Vec<ImuReading>,
    thrust_acc_command: Option<f64>,
    offboard: OffboardStack,
    on_vehicle: OnVehicle,
    last_attitude_target: Option<AttitudeTarget>,
    last_velocity_command: Option<VelocityTarget>,
    last_telemetry: Option<ImuSample>,
    ground_mocap: Option<MocapSample>,
    detector: Option<Box<dyn Detector + Send + Sync>>,
    detector_name: String,
    epsilon: f64,
    detections: Vec<GroundDetection>,
    new_detections: usize,
    detector_view: Option<(Residuals, (f64, f64))>,
    detection_downlink: DelayLine<Detection>,
    fired: Vec<Detection>,
    external: Option<ExternalCommand>,
    recovery: RecoveryTracker,
    gust_a: f64,
    gust_rng: ChaCha8Rng,
    gust: Vector3<f64>,
    table_i: TableITracker,
    monitor: Monitor,
    state: TrueState,
    k: u64,
    steps: u64,
    interrupted: Option<f64>,
    motor_failed: bool,
    /// The true state when the fault response began.
    response_state: Option<ResponseState>,
    /// The true state at each step of the [`crate::reach::FREE_RECORD_S`] after the first
    /// break: where the vehicle was when it left the obstacle.
    after_break: Vec<crate::reach::FreeState>,
}

impl Flight {
    /// A flight of `sc` with `seed`, with the scenario's own detector.
    pub fn new(sc: &Scenario, seed: u64) -> Self {
        // Checked when the vehicle file was read and the detector chosen.
        let detector =
            build_detector(&sc.detector, &sc.vehicle.detector).expect("validated detector table");
        let mut f = Self::with_detector(sc, seed, detector);
        f.detector_name.clone_from(&sc.detector);
        f
    }

    /// A flight of `sc` with `seed` whose collision detector is `detector` (none: no detector
    /// and no recovery). It sees the data the scenario's `detector_data` names, and its
    /// detections are scored and reach the recovery supervisor like the built-in ones.
    pub fn with_detector(
        sc: &Scenario,
        seed: u64,
        detector: Option<Box<dyn Detector + Send + Sync>>,
    ) -> Self {
        let dt = sc.dt();
        let v = &sc.vehicle;
        let p = &v.params;
        let (roll0, pitch0) = sc.start.roll_pitch;
        let q0 = UnitQuaternion::from_euler_angles(roll0, pitch0, sc.start.yaw);
        let world = World::new(
            p,
            sc.ground,
            &sc.obstacles,
            sc.start.position,
            q0,
            sc.start.velocity,
            dt,
        );
        // Blade spin, where modelled, decides a struck rotor's thrust; else `[prop_strike]`.
        let blade_strikes = world.models_blade_strikes();
        let motors = Motors::new(
            p.motor,
            p.prop_strike.thrust_fraction,
            p.prop_strike.duration_s,
            dt,
            p.hover_thrust_per_rotor(),
        );
        let mut imu = Imu::new(
            p.imu,
            dt,
            stream(seed, Stream::Imu),
            stream(seed, Stream::Vibration),
        );
        let mut mocap = Mocap::new(p.mocap, dt, stream(seed, Stream::Mocap));
        let (mut offboard, mut on_vehicle) = stacks(sc, q0);
        let epsilon = p.epsilon();
        if detector.is_some() {
            offboard = offboard.with_recovery(v.recovery, epsilon);
        }
        let monitor = Monitor::new(
            p.crash,
            sc.mission.goal,
            sc.mission.goal_tolerance,
            sc.goal_hold_s,
        );
        // The vehicle was flying before the run: the stacks start from a pose it held then.
        let mut ground_mocap = None;
        if let Some(r) = std::iter::repeat_with(|| mocap.measure(world.state()))
            .take(100)
            .flatten()
            .next()
        {
            let m = mocap_msg(&r);
            offboard.on_mocap(&m);
            ground_mocap = Some(m);
            if let OnVehicle::LowLevel(onboard) = &mut on_vehicle {
                onboard.on_mocap(&m);
            }
        }
        imu.sense(0, world.state(), 1.0);
        mocap.sense(0, world.state());
        let state = *world.state();
        Self {
            seed,
            dt,
            blade_strikes,
            motors,
            imu,
            hover_total: 4.0 * p.hover_thrust_per_rotor(),
            mocap,
            uplink: DelayLine::new(ticks(p.link.command_delay_s, dt)),
            downlink: DelayLine::new(ticks(p.telemetry.latency_s, dt)),
            telemetry_every: (p.imu.rate_hz / p.telemetry.rate_hz).round().max(1.0) as u64,
            every: Loops::new(sc.physics_hz, &v.stack.rates, &on_vehicle),
            imu_count: 0,
            imu_batch: Vec::with_capacity(4),
            ground_batch: Vec::with_capacity(4),
            thrust_acc_command: None,
            offboard,
            on_vehicle,
            last_attitude_target: None,
            last_velocity_command: None,
            last_telemetry: None,
            ground_mocap,
            detector_name: detector
                .as_ref()
                .map_or("none".into(), |d| d.name().to_string()),
            detector,
            epsilon,
            detections: Vec::new(),
            new_detections: 0,
            detector_view: None,
            detection_downlink: DelayLine::new(ticks(p.telemetry.latency_s, dt)),
            fired: Vec::new(),
            external: None,
            recovery: RecoveryTracker::default(),
            gust_a: (-dt / sc.gust.1).exp(),
            gust_rng: stream(seed, Stream::Disturbance),
            gust: Vector3::zeros(),
            table_i: TableITracker::default(),
            monitor,
            state,
            k: 0,
            steps: sc.steps(),
            interrupted: None,
            motor_failed: false,
            response_state: None,
            after_break: Vec::new(),
            world,
            sc: sc.clone(),
        }
    }

    /// The scenario flown.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// The seed of the flight.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The simulated world (true state, contacts, obstacles).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The true state at the end of the last tick (what no sensor reports).
    pub fn true_state(&self) -> &TrueState {
        &self.state
    }

    /// Ticks flown.
    pub fn ticks(&self) -> u64 {
        self.k
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Whether the flight is over: its duration flown, a crash, or the goal held when the
    /// scenario stops there, or interrupted.
    pub fn finished(&self) -> bool {
        self.k >= self.steps
            || self.interrupted.is_some()
            || self.monitor.crash.is_some()
            || (self.sc.stop_at_goal && self.monitor.reached_at.is_some())
    }

    /// Whether the vehicle has crashed (the flight is then over).
    pub fn crashed(&self) -> bool {
        self.monitor.crash.is_some()
    }

    /// Whether the vehicle has reached the goal and held it.
    pub fn reached_goal(&self) -> bool {
        self.monitor.reached_at.is_some()
    }

    /// The mission's goal (m, world).
    pub fn goal(&self) -> Vector3<f64> {
        self.sc.mission.goal
    }

    /// End the flight now (the outcome records the time).
    pub fn interrupt(&mut self) {
        if self.interrupted.is_none() {
            self.interrupted = Some(self.state.t);
        }
    }

    /// Take command with `cmd` from the next ground-computer step on, in place of the mission
    /// and the recovery supervisor (which still hears of detections); `None` hands back.
    pub fn command(&mut self, cmd: Option<ExternalCommand>) {
        self.external = cmd;
    }

    /// What the ground computer has received by now.
    pub fn observation(&self) -> Observation {
        Observation {
            t: self.state.t,
            mocap: self.ground_mocap,
            imu: self.last_telemetry,
            attitude_command: self.last_attitude_target,
            velocity_command: self.last_velocity_command,
            detections: self.detections.len(),
            phase: self.offboard.phase(),
        }
    }

    /// The detections so far.
    pub fn detections(&self) -> &[GroundDetection] {
        &self.detections
    }

    /// Advance one physics tick. Does nothing once [`Flight::finished`].
    ///
    /// # Panics
    /// If the flight is in a [`Flights`] lockstep (step that instead).
    pub fn step(&mut self) {
        if let Some(pending) = self.begin_tick(None) {
            self.world.integrate();
            self.end_tick(pending, None);
        }
    }

    /// A tick up to rapier's step: the stages before physics, then the wrench applied to the
    /// body (in `lockstep`'s pipeline when the world is in one). `None` once finished.
    fn begin_tick(&mut self, lockstep: Option<&mut Lockstep>) -> Option<Pending> {
        if self.finished() {
            return None;
        }
        let t = self.k as f64 * self.dt;
        self.sensors();
        self.ground_computer(t);
        self.link(t);
        self.vehicle_loops(t);
        Some(self.motors_and_apply(t, lockstep))
    }

    /// The rest of the tick once rapier has stepped the body.
    fn end_tick(&mut self, pending: Pending, lockstep: Option<&Lockstep>) {
        self.world.advance(lockstep);
        let on_ground = self.after_physics(&pending);
        self.ground_truth(&pending.before, on_ground);
    }

    /// Everything an observer may look at after the last tick.
    pub fn view(&self) -> TickView<'_> {
        let (onboard, velocity_target) = match &self.on_vehicle {
            OnVehicle::LowLevel(o) => (Some(o.telemetry()), None),
            OnVehicle::Velocity { target, .. } => (None, Some(target)),
        };
        TickView {
            tick: self.k,
            state: &self.state,
            setpoint: self.offboard.setpoint(),
            attitude_target: self.last_attitude_target.as_ref(),
            velocity_target,
            onboard,
            rotor_commands: self.motors.commands(),
            rotor_thrusts: self.world.applied_thrusts(),
            rotor_breaks: self.world.rotor_breaks(),
            rotor_fault: self.rotor_fault(),
            contact: self.world.contact_wrench(),
            contacts: self.world.contacts(),
            imu: &self.imu_batch,
            telemetry: &self.ground_batch,
            received_at: self.k.saturating_sub(1) as f64 * self.dt,
            thrust_acc_command: self.thrust_acc_command,
            mocap: self.ground_mocap.as_ref(),
            detections: &self.detections[self.detections.len() - self.new_detections..],
            detector: self.detector_view,
            phase: self.offboard.phase(),
        }
    }

    /// The rotor the on-board fault detector declared faulty, once it has.
    /// (The declaration pending or confirmed; withdrawn ones are not faults, see
    /// [`Flight::faults_withdrawn`].)
    pub fn rotor_fault(&self) -> Option<fcr_controllers::fault::RotorFault> {
        match &self.on_vehicle {
            OnVehicle::LowLevel(o) => o.rotor_fault(),
            OnVehicle::Velocity { .. } => None,
        }
    }

    /// When the flight computer began its response to a lost rotor (on the fault detector's
    /// confirmation, or told by the scenario's `fault_oracle`).
    pub fn fault_response_began(&self) -> Option<f64> {
        match &self.on_vehicle {
            OnVehicle::LowLevel(o) => o.fault_response_began(),
            OnVehicle::Velocity { .. } => None,
        }
    }

    /// Fault declarations withdrawn before they were confirmed, in order.
    pub fn faults_withdrawn(&self) -> &[fcr_controllers::fault::RotorFault] {
        match &self.on_vehicle {
            OnVehicle::LowLevel(o) => o.faults_withdrawn(),
            OnVehicle::Velocity { .. } => &[],
        }
    }
}

fn imu_msg(r: &ImuReading) -> ImuSample {
    ImuSample {
        t: r.t,
        accel_body: r.accel_body,
        gyro_body: r.gyro_body,
    }
}

fn mocap_msg(r: &MocapReading) -> MocapSample {
    MocapSample {
        t: r.t,
        pos_world: r.pos_world,
        vel_world: r.vel_world,
        q_world_body: r.q_world_body,
    }
}

/// The off-board and on-vehicle stacks of scenario `sc`, the vehicle at attitude `q0`: it was
/// flying before the run starts, so the on-board side holds a level hover.
fn stacks(sc: &Scenario, q0: UnitQuaternion<f64>) -> (OffboardStack, OnVehicle) {
    let v = &sc.vehicle;
    let p = &v.params;
    match p.interface {
        Interface::LowLevel => {
            let mut onboard = OnboardStack::new(
                &v.stack,
                sc.nominal_airframe.clone().unwrap_or_else(|| v.airframe()),
            )
            .expect("validated stack");
            onboard.on_command(&AttitudeTarget {
                thrust_acc: fcr_controllers::GRAVITY,
                q_world_body: q0,
            });
            if sc.fault_oracle {
                onboard.respond_only_when_told();
            }
            (
                OffboardStack::attitude(&v.stack, sc.mission.clone()).expect("validated stack"),
                OnVehicle::LowLevel(Box::new(onboard)),
            )
        }
        Interface::Velocity => (
            OffboardStack::velocity(&v.stack, sc.mission.clone()).expect("validated stack"),
            OnVehicle::Velocity {
                internal: InternalController::new(p).expect("validated internal controller"),
                target: VelocityTarget {
                    vel_world: Vector3::zeros(),
                    yaw_rate: 0.0,
                },
            },
        ),
    }
}
