//! The closed loop: a [`Flight`] stepped to its end, every tick reported to an [`Observer`]
//! (Rerun, flight logs, tests). The stages of a tick are [`Flight::step`]'s.

use fcr_controllers::detector::Residuals;
use fcr_controllers::messages::{AttitudeTarget, MocapSample, Setpoint, VelocityTarget};
use fcr_controllers::recovery::Phase;
use fcr_controllers::stack::OnboardTelemetry;
use fcr_sim::World;
use fcr_sim::contact::{ContactRecord, ContactWrench};
use fcr_sim::sensors::ImuReading;
use fcr_sim::world::TrueState;
use nalgebra::Vector3;

use crate::config::Scenario;
use crate::flight::Flight;
use crate::outcome::Outcome;

/// A detection of the ground computer's collision detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundDetection {
    /// Time of the sample that fired (s), as received on the ground.
    pub t: f64,
    /// The test that fired.
    pub test: &'static str,
    /// Its statistic.
    pub residual: f64,
    /// Its threshold.
    pub threshold: f64,
    /// Estimated point of collision, eq. (4)-(6) (m, world).
    pub poc: Option<Vector3<f64>>,
    /// Where the ground computer believed the vehicle was then (latest mocap, m, world).
    pub from: Option<Vector3<f64>>,
}

/// Everything an observer may look at after one tick.
pub struct TickView<'a> {
    /// Tick index (the step that just ended is `tick`; its end time is `state.t`).
    pub tick: u64,
    /// True state at the end of the step.
    pub state: &'a TrueState,
    /// The mission's current setpoint.
    pub setpoint: Option<&'a Setpoint>,
    /// The last attitude target the vehicle received (low-level vehicles).
    pub attitude_target: Option<&'a AttitudeTarget>,
    /// The last velocity target the vehicle received (velocity-command vehicles).
    pub velocity_target: Option<&'a VelocityTarget>,
    /// On-board stack telemetry (low-level vehicles).
    pub onboard: Option<&'a OnboardTelemetry>,
    /// Rotor thrust commands after clamping (N).
    pub rotor_commands: [f64; 4],
    /// Rotor thrusts applied in this step (N): the motors' delivered thrust, less what struck
    /// propellers lost.
    pub rotor_thrusts: [f64; 4],
    /// Contact wrench of this step.
    pub contact: &'a ContactWrench,
    /// Every contact record so far.
    pub contacts: &'a [ContactRecord],
    /// IMU samples delivered to the flight computer in this tick.
    pub imu: &'a [ImuReading],
    /// IMU telemetry samples the ground computer received in this tick.
    pub telemetry: &'a [ImuReading],
    /// When the ground computer received them: the start of the tick (s), the time its
    /// detector stamps them with.
    pub received_at: f64,
    /// Collective thrust per unit mass of the ground computer's latest command (m/s²), at
    /// command time; `None` for velocity-command vehicles and before the first command.
    pub thrust_acc_command: Option<f64>,
    /// The latest mocap sample the ground computer received.
    pub mocap: Option<&'a MocapSample>,
    /// Detections of this tick.
    pub detections: &'a [GroundDetection],
    /// The detector's statistics and (xy, z) thresholds, when it saw a sample this tick.
    pub detector: Option<(Residuals, (f64, f64))>,
    /// The recovery supervisor's phase.
    pub phase: Phase,
    /// Rotors broken so far (propeller strikes and motor failures).
    pub rotor_breaks: &'a [fcr_sim::world::RotorBreak],
    /// The rotor the on-board fault detector declared, once it has.
    pub rotor_fault: Option<fcr_controllers::fault::RotorFault>,
}

/// Receives every tick of a run (Rerun, flight logs, tests).
pub trait Observer {
    /// Called once before the first tick.
    fn on_start(&mut self, _scenario: &Scenario, _world: &World, _seed: u64) {}
    /// Called after every tick (where [`Observer::observes_ticks`]).
    fn on_tick(&mut self, _view: &TickView<'_>) {}
    /// Whether [`Observer::on_tick`] looks at the ticks: one that does not spares the run
    /// building a view of every tick.
    fn observes_ticks(&self) -> bool {
        true
    }
    /// Called once at the end.
    fn on_end(&mut self, _outcome: &Outcome) {}
}

/// Set (by the first Ctrl-C of `fcr run`) to end the run at the next step: the outcome, the
/// flight log and the Rerun recording cover the flight up to then.
pub static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn observes_ticks(&self) -> bool {
        false
    }
}

/// Several observers, called in order.
pub struct Observers<'a>(pub Vec<&'a mut dyn Observer>);

impl Observer for Observers<'_> {
    fn on_start(&mut self, scenario: &Scenario, world: &World, seed: u64) {
        self.0
            .iter_mut()
            .for_each(|o| o.on_start(scenario, world, seed));
    }
    fn on_tick(&mut self, view: &TickView<'_>) {
        self.0.iter_mut().for_each(|o| o.on_tick(view));
    }
    fn on_end(&mut self, outcome: &Outcome) {
        self.0.iter_mut().for_each(|o| o.on_end(outcome));
    }
    fn observes_ticks(&self) -> bool {
        self.0.iter().any(|o| o.observes_ticks())
    }
}

/// Fly the scenario once with `seed`, reporting every tick to `observer`.
pub fn run(sc: &Scenario, seed: u64, observer: &mut dyn Observer) -> Outcome {
    let mut flight = Flight::new(sc, seed);
    observer.on_start(sc, flight.world(), seed);
    let observes = observer.observes_ticks();
    while !flight.finished() {
        if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
            flight.interrupt();
            break;
        }
        flight.step();
        if observes {
            observer.on_tick(&flight.view());
        }
    }
    let outcome = flight.outcome();
    observer.on_end(&outcome);
    outcome
}
