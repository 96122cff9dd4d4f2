//! The stacks: off board (mission and position control, at the radio rate) and on board
//! (attitude estimate, attitude and rate loops, mixer). The closed loop moves their messages
//! through the simulated radio link.

use nalgebra::{UnitQuaternion, Vector3};

use crate::attitude::{AttitudeController, RateController, lead_for_spin};
use crate::config::{AirframeModel, AttitudeSchedule, StackConfig, VelocityCommandGains};
use crate::estimator::AttitudeEstimator;
use crate::messages::{
    AttitudeTarget, ImuSample, LinkCommand, MocapSample, RotorCommand, Setpoint, VelocityTarget,
};
use crate::mission::{Mission, MissionSpec};
use crate::mixer::Mixer;
use crate::position::PositionController;
use crate::recovery::{Observed, Phase, RecoveryConfig, Supervisor};

/// How the off-board stack talks to the vehicle.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per stack
enum OffboardMode {
    Attitude(PositionController),
    Velocity(VelocityCommandGains),
}

/// Error in the stack's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct MissingSection(pub &'static str);

impl std::fmt::Display for MissingSection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the [controller.{}] table is required for this vehicle interface",
            self.0
        )
    }
}

impl std::error::Error for MissingSection {}

/// The ground computer: mission, then position control (low-level vehicles) or velocity
/// commands (velocity-command vehicles), at the off-board rate, on the latest mocap sample.
#[derive(Debug, Clone)]
pub struct OffboardStack {
    mission: Mission,
    mode: OffboardMode,
    dt: f64,
    mocap: Option<MocapSample>,
    setpoint: Option<Setpoint>,
    supervisor: Option<Supervisor>,
    gyro: Vector3<f64>,
}

impl OffboardStack {
    /// Off-board stack for a low-level vehicle (attitude and thrust commands).
    pub fn attitude(cfg: &StackConfig, mission: MissionSpec) -> Result<Self, MissingSection> {
        let gains = cfg.position.ok_or(MissingSection("position"))?;
        Ok(Self::with_mode(
            cfg,
            mission,
            OffboardMode::Attitude(PositionController::new(gains)),
        ))
    }

    /// Off-board stack for a velocity-command vehicle.
    pub fn velocity(cfg: &StackConfig, mission: MissionSpec) -> Result<Self, MissingSection> {
        let gains = cfg.velocity.ok_or(MissingSection("velocity"))?;
        Ok(Self::with_mode(cfg, mission, OffboardMode::Velocity(gains)))
    }

    fn with_mode(cfg: &StackConfig, mission: MissionSpec, mode: OffboardMode) -> Self {
        Self {
            mission: Mission::new(mission),
            mode,
            dt: 1.0 / cfg.rates.offboard_hz,
            mocap: None,
            setpoint: None,
            supervisor: None,
            gyro: Vector3::zeros(),
        }
    }

    /// Put the recovery supervisor over the mission's setpoint; `epsilon` is the vehicle's ε.
    pub fn with_recovery(mut self, cfg: RecoveryConfig, epsilon: f64) -> Self {
        let velocity = matches!(self.mode, OffboardMode::Velocity(_));
        self.supervisor = Some(Supervisor::new(
            cfg,
            self.mission.spec().goal,
            velocity,
            epsilon,
        ));
        self
    }

    /// An IMU telemetry sample arrives (its rate tells the supervisor how still the vehicle is).
    pub fn on_telemetry(&mut self, s: &ImuSample) {
        self.gyro = s.gyro_body;
    }

    /// What the ground computer observes of the vehicle now.
    fn observed(&self, m: &MocapSample) -> Observed {
        let (_, _, yaw) = m.q_world_body.euler_angles();
        Observed {
            t: m.t,
            pos: m.pos_world,
            vel: m.vel_world,
            tilt: crate::attitude::tilt(&m.q_world_body),
            rate: self.gyro.norm(),
            yaw,
        }
    }

    /// The detector fired; `poc` is the estimated point of collision.
    pub fn on_detection(&mut self, poc: Option<Vector3<f64>>) {
        if let Some(m) = self.mocap {
            let o = self.observed(&m);
            if let Some(sup) = self.supervisor.as_mut() {
                sup.on_detection(&o, poc);
                // The integrators learned the push against the obstacle: forget it.
                if let OffboardMode::Attitude(pc) = &mut self.mode {
                    pc.reset();
                }
            }
        }
    }

    /// The recovery phase (Nominal without a supervisor).
    pub fn phase(&self) -> Phase {
        self.supervisor
            .as_ref()
            .map_or(Phase::Nominal, Supervisor::phase)
    }

    /// The supervisor, if recovery is on.
    pub fn supervisor(&self) -> Option<&Supervisor> {
        self.supervisor.as_ref()
    }

    /// A mocap sample arrives.
    pub fn on_mocap(&mut self, m: &MocapSample) {
        self.mocap = Some(*m);
    }

    /// One off-board step: the command to send, or `None` before the first mocap sample.
    pub fn step(&mut self) -> Option<LinkCommand> {
        let m = self.mocap?;
        let nominal = self.mission.update(&m.pos_world, self.dt);
        let o = self.observed(&m);
        let sp = match self.supervisor.as_mut() {
            None => Some(nominal),
            Some(sup) => {
                let before = sup.phase();
                let sp = sup.setpoint(&o, &nominal);
                // Stable again: what the integrators learned while the vehicle tumbled, fell and
                // climbed back is that transient, not a bias of the airframe or the air (the
                // one they held before the collision went at the detection). Carried on, it
                // holds the vehicle off its setpoint for seconds (ki against kp: a 4 s mode on
                // z), into the approach to the goal.
                if before == Phase::Stabilize
                    && sup.phase() != Phase::Stabilize
                    && let OffboardMode::Attitude(pc) = &mut self.mode
                {
                    pc.reset();
                }
                if sup.take_resumed() {
                    // Back to the mission on a straight line from here, not the old path.
                    let mut spec = self.mission.spec().clone();
                    spec.start = m.pos_world;
                    spec.waypoints.clear();
                    self.mission = Mission::new(spec);
                }
                sp
            }
        };
        let Some(sp) = sp else {
            // Landed: motors off.
            self.setpoint = None;
            return Some(match self.mode {
                OffboardMode::Attitude(_) => LinkCommand::Stop,
                OffboardMode::Velocity(_) => LinkCommand::Velocity(VelocityTarget {
                    vel_world: Vector3::new(0.0, 0.0, -0.5),
                    yaw_rate: 0.0,
                }),
            });
        };
        Some(self.fly(sp, &m))
    }

    /// The position controller's integrators (m/s² per axis, world frame); `None` for a
    /// velocity-command vehicle, which has none.
    pub fn position_integrals(&self) -> Option<Vector3<f64>> {
        match &self.mode {
            OffboardMode::Attitude(pc) => Some(pc.integrals()),
            OffboardMode::Velocity(_) => None,
        }
    }

    /// One off-board step flying `sp` instead of the mission's (or the supervisor's) setpoint:
    /// an outside policy in command. The mission does not advance meanwhile. `None` before the
    /// first mocap sample.
    pub fn step_to(&mut self, sp: Setpoint) -> Option<LinkCommand> {
        let m = self.mocap?;
        Some(self.fly(sp, &m))
    }

    /// The command that flies `sp` from the pose `m`, through the vehicle's interface.
    fn fly(&mut self, sp: Setpoint, m: &MocapSample) -> LinkCommand {
        self.setpoint = Some(sp);
        match &mut self.mode {
            OffboardMode::Attitude(pc) => LinkCommand::Attitude(pc.update(
                &sp,
                &m.pos_world,
                &m.vel_world,
                &m.q_world_body,
                self.dt,
            )),
            OffboardMode::Velocity(g) => {
                let speed_limit = self.mission.spec().cruise_speed;
                let mut v = sp.vel_world + g.kp * (sp.pos_world - m.pos_world);
                if v.norm() > speed_limit {
                    v *= speed_limit / v.norm();
                }
                let (_, _, yaw) = m.q_world_body.euler_angles();
                let yaw_err = wrap_pi(sp.yaw - yaw);
                LinkCommand::Velocity(VelocityTarget {
                    vel_world: v,
                    yaw_rate: g.kp_yaw * yaw_err,
                })
            }
        }
    }

    /// The latest setpoint of the mission.
    pub fn setpoint(&self) -> Option<&Setpoint> {
        self.setpoint.as_ref()
    }

    /// The mission.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = a % two_pi;
    if x > std::f64::consts::PI {
        x -= two_pi;
    } else if x <= -std::f64::consts::PI {
        x += two_pi;
    }
    x
}

/// What the on-board stack computed last, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OnboardTelemetry {
    /// Body-rate target (rad/s).
    pub rate_target: Vector3<f64>,
    /// Body torque demanded (N m).
    pub torque: Vector3<f64>,
    /// Collective thrust demanded (N).
    pub thrust: f64,
    /// Rotor thrust commands (N).
    pub rotors: RotorCommand,
}

/// The flight computer of a low-level vehicle: attitude estimate, attitude loop, rate loop,
/// mixer. Without a command yet it keeps the motors at their minimum.
#[derive(Debug, Clone)]
pub struct OnboardStack {
    airframe: AirframeModel,
    estimator: AttitudeEstimator,
    attitude: AttitudeController,
    schedule: Option<AttitudeSchedule>,
    rate: RateController,
    mixer: Mixer,
    target: Option<AttitudeTarget>,
    rate_target: Vector3<f64>,
    yaw_authority: f64,
    last_rate_t: Option<f64>,
    telemetry: OnboardTelemetry,
    fault: Option<crate::fault::FaultDetector>,
    fault_cfg: Option<crate::fault::FaultConfig>,
    /// The rotor given up after a fault, while the flight computer responds to it.
    lost: Option<usize>,
    /// The response's attitude control on the two rotors left beside the lost one, where the
    /// vehicle file configures it (`[controller.fault.spin]`).
    spin: Option<crate::spin::SpinController>,
    /// Height and vertical velocity of the latest mocap pose (m, m/s, world).
    vz: Option<(f64, f64)>,
    /// When that pose was measured (s).
    mocap_t: Option<f64>,
    /// The airframe's reach of the ground ([`ground_reach`]).
    ground_reach: f64,
    /// When the response to a fault began.
    responded_at: Option<f64>,
    /// Whether the fault detector's confirmation starts the response (false: only being told,
    /// [`OnboardStack::respond_to_lost_rotor`], does).
    detector_responds: bool,
    /// Told to stop the motors ([`LinkCommand::Stop`]), and no attitude command since.
    ///
    /// [`LinkCommand::Stop`]: crate::messages::LinkCommand::Stop
    stopped: bool,
}

impl OnboardStack {
    /// The on-board stack of a low-level vehicle.
    pub fn new(cfg: &StackConfig, airframe: AirframeModel) -> Result<Self, MissingSection> {
        let att = cfg.attitude.ok_or(MissingSection("attitude"))?;
        let rates = cfg.body_rate.ok_or(MissingSection("body_rate"))?;
        let est = cfg.estimator.ok_or(MissingSection("estimator"))?;
        Ok(Self {
            estimator: AttitudeEstimator::new(est.mocap_attitude_gain)
                .with_latency(est.mocap_latency_s),
            attitude: AttitudeController { gains: att },
            schedule: cfg.attitude_schedule.clone(),
            rate: RateController::new(rates, airframe.inertia_diag),
            mixer: Mixer::new(&airframe),
            fault: cfg
                .fault
                .map(|f| crate::fault::FaultDetector::new(f, &airframe)),
            fault_cfg: cfg.fault,
            lost: None,
            spin: None,
            vz: None,
            mocap_t: None,
            ground_reach: ground_reach(&airframe),
            responded_at: None,
            detector_responds: true,
            stopped: false,
            airframe,
            target: None,
            rate_target: Vector3::zeros(),
            yaw_authority: 1.0,
            last_rate_t: None,
            telemetry: OnboardTelemetry::default(),
        })
    }

    /// An IMU sample arrives (at the IMU rate).
    pub fn on_imu(&mut self, s: &ImuSample) {
        self.estimator.on_imu(s);
        if let Some(f) = &mut self.fault {
            f.on_accel(s.t, &s.accel_body);
        }
    }

    /// A mocap pose arrives over the link (external pose for the estimator).
    pub fn on_mocap(&mut self, m: &MocapSample) {
        self.vz = Some((m.pos_world.z, m.vel_world.z));
        self.mocap_t = Some(m.t);
        self.estimator.on_mocap(m);
    }

    /// A command arrives over the link.
    pub fn on_command(&mut self, c: &AttitudeTarget) {
        self.target = Some(*c);
        self.stopped = false;
    }

    /// The stop command arrives over the link: the motors stop from the next rate-loop step,
    /// and the rate loop is reset, until the next attitude command.
    pub fn on_stop(&mut self) {
        self.stopped = true;
    }

    /// Attitude loop step.
    pub fn attitude_step(&mut self) {
        if let (Some(t), Some(q)) = (self.target, self.estimator.attitude()) {
            if let Some(s) = &self.schedule {
                let tilt = crate::attitude::tilt(&q);
                let (kp, max_rate) = s.at(tilt);
                self.attitude.gains.kp_rp = kp;
                self.attitude.gains.max_rate_rp = max_rate;
                self.yaw_authority = s.yaw_at(tilt);
            }
            self.rate_target = self.attitude.update(&t.q_world_body, &q);
        }
    }

    /// Rate loop and mixer step at time `t`; returns the rotor commands.
    pub fn rate_step(&mut self, t: f64) -> RotorCommand {
        let dt = self.last_rate_t.map_or(0.0, |t0| t - t0);
        self.last_rate_t = Some(t);
        let Some(target) = self.target.filter(|_| self.estimator.attitude().is_some()) else {
            self.telemetry.rotors = RotorCommand([self.airframe.thrust_min; 4]);
            return self.telemetry.rotors;
        };
        if self.stopped {
            // Motors off whatever the attitude error: the mixer, which serves roll and pitch
            // before collective thrust, would otherwise run the rotors to turn a tilted or
            // spinning vehicle, and fly it off the ground it was stopped on.
            self.rate.reset();
            self.telemetry = OnboardTelemetry {
                rotors: RotorCommand([self.airframe.thrust_min; 4]),
                ..OnboardTelemetry::default()
            };
            return self.telemetry.rotors;
        }
        let omega = self.estimator.body_rate();
        // Yaw authority below 1 shrinks the yaw-rate error the loop sees, so its integrator
        // winds no more than the output it is allowed.
        let mut rate_target = self.rate_target;
        // After a fault yaw is given up: the loop does not act on the yaw rate.
        let yaw_authority = if self.lost.is_some() {
            0.0
        } else {
            self.yaw_authority
        };
        rate_target.z = omega.z + yaw_authority * (rate_target.z - omega.z);
        let torque = lead_for_spin(
            &self.rate.update(&rate_target, &omega, dt),
            omega.z,
            self.airframe.motor_tau,
        );
        // After a fault the rotors' unbalanced spin is left to act: its gyroscopic torque turns
        // the tilt rate onto the diagonal the two rotors left hold, which is what lets three
        // rotors fly (cancelling it in the torque asked for lands the hover failure harder).
        let (thrust, rotors) = match (self.lost, self.fault_cfg) {
            (Some(lost), Some(cfg)) => {
                // Descend at the configured speed on the three rotors left, the collective
                // tilted with the thrust axis.
                let (z, vz) = self.vz.unwrap_or((1.0, 0.0));
                let acc = crate::GRAVITY + cfg.descent_gain_per_s * (-cfg.descent_mps - vz);
                // Down (within a body height of the ground, no longer sinking): motors off.
                let down = z < GROUND_CUT_M && vz.abs() < 0.1;
                let cos_tilt = self
                    .estimator
                    .attitude()
                    .map_or(1.0, |q| (q * Vector3::z()).z);
                // Upright enough, the descent loop; tilted, all the thrust two rotors have, as
                // long as some of it holds the vehicle up; upside down, none (it would push the
                // vehicle down).
                let thrust = if down {
                    0.0
                } else if cos_tilt > UPRIGHT_COS {
                    self.airframe.mass * acc.max(0.0) / cos_tilt
                } else if cos_tilt > 0.0 {
                    2.0 * self.airframe.thrust_max
                } else {
                    0.0
                };
                let rotors = if down {
                    RotorCommand([self.airframe.thrust_min; 4])
                } else if let Some(spin) = self.spin.as_mut() {
                    let up_body = self
                        .estimator
                        .attitude()
                        .map_or(Vector3::z(), |q| q.inverse() * Vector3::z());
                    RotorCommand(spin.step(
                        &self.airframe,
                        thrust,
                        &omega,
                        &up_body,
                        &self.telemetry.rotors.0,
                        dt,
                    ))
                } else {
                    self.mixer.mix_without(lost, thrust, &torque)
                };
                (thrust, rotors)
            }
            _ => {
                let thrust = target.thrust_acc * self.airframe.mass;
                (thrust, self.mixer.mix(thrust, &torque))
            }
        };
        if let Some(f) = &mut self.fault {
            // The pose is a mocap sample's age old (latency and link): carried forward at its
            // vertical speed, the lower of the two heights counts.
            let age = self.mocap_t.map_or(0.0, |t0| (t - t0).max(0.0));
            let reach = self.ground_reach;
            f.near_ground(self.vz.is_some_and(|(z, vz)| z.min(z + vz * age) < reach));
            f.update(t, &omega, &rotors.0);
            // The response takes over once the fault is confirmed, whatever the attitude: the
            // three rotors left, with the spin of their unbalanced momentum turning the tilt
            // rate onto the axis they hold, do better than the nominal loop asking the lost
            // rotor for thrust it cannot give.
            if self.lost.is_none()
                && self.detector_responds
                && self.fault_cfg.is_some_and(|c| c.respond)
                && f.confirmed().is_some()
                && let Some(fault) = f.fault()
            {
                self.respond_to_lost_rotor(fault.rotor, t);
            }
        }
        self.telemetry = OnboardTelemetry {
            rate_target: self.rate_target,
            torque,
            thrust,
            rotors,
        };
        rotors
    }

    /// Respond to a lost rotor only when told of it ([`OnboardStack::respond_to_lost_rotor`]),
    /// not on the fault detector's confirmation: the detector still runs and names rotors.
    pub fn respond_only_when_told(&mut self) {
        self.detector_responds = false;
    }

    /// The flight computer is told that `rotor` is lost at `t`, as if its fault detector had
    /// confirmed it then: the response begins (where the vehicle file has it respond and none
    /// has begun).
    pub fn respond_to_lost_rotor(&mut self, rotor: usize, t: f64) {
        if self.lost.is_none() && self.fault_cfg.is_some_and(|c| c.respond) {
            self.lost = Some(rotor);
            self.spin = self
                .fault_cfg
                .and_then(|c| c.spin)
                .map(|c| crate::spin::SpinController::new(&c, &self.airframe, rotor));
            self.responded_at = Some(t);
        }
    }

    /// The attitude the flight computer believes.
    pub fn attitude_estimate(&self) -> Option<UnitQuaternion<f64>> {
        self.estimator.attitude()
    }

    /// What the last steps computed.
    pub fn telemetry(&self) -> &OnboardTelemetry {
        &self.telemetry
    }

    /// The rotor the fault detector declared faulty, once it has.
    pub fn rotor_fault(&self) -> Option<crate::fault::RotorFault> {
        self.fault
            .as_ref()
            .and_then(crate::fault::FaultDetector::fault)
    }

    /// Fault declarations withdrawn before confirmation.
    pub fn faults_withdrawn(&self) -> &[crate::fault::RotorFault] {
        self.fault
            .as_ref()
            .map_or(&[], crate::fault::FaultDetector::withdrawn)
    }

    /// When the response to a fault began (at its confirmation).
    pub fn fault_response_began(&self) -> Option<f64> {
        self.responded_at
    }

    /// When the declared fault was confirmed (`None`: not yet).
    pub fn fault_confirmed(&self) -> Option<f64> {
        self.fault
            .as_ref()
            .and_then(crate::fault::FaultDetector::confirmed)
    }
}

/// After a rotor fault, the response's descent loop flies only with the thrust axis within
/// 60 deg of up (its cosine); more tilted, it gives all the thrust two rotors have while the
/// axis points above the horizon, and none below it.
pub const UPRIGHT_COS: f64 = 0.5;

/// After a rotor fault, the motors stop once the vehicle is this close to the ground and no
/// longer sinking (m): about the Crazyflie's height with its feet.
const GROUND_CUT_M: f64 = 0.05;

/// How near the ground (m, the centre's height) it may be touching the airframe: the farthest
/// a rotor's disc reaches from the centre (its hub's distance in the rotor plane and its
/// radius, with the hub's height off the centre), which is how low that disc comes at the
/// worst attitude. The fault detector says nothing of any rotor nearer (the Crazyflie:
/// 0.046 m + 0.023 m, 0.012 m up: 0.070 m; it rests with its centre under 0.01 m up). No pose
/// yet, no guard: every scenario starts in the air.
fn ground_reach(a: &AirframeModel) -> f64 {
    a.rotor_pos_body
        .iter()
        .map(|p| (p.x.hypot(p.y) + a.rotor_radius).hypot(p.z))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_angles() {
        assert!((wrap_pi(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert!((wrap_pi(-3.5) + (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert_eq!(wrap_pi(0.5), 0.5);
    }
}
