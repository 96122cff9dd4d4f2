//! The rapier world: ground, obstacles and one vehicle, stepped at a fixed dt.
//!
//! rapier integrates the vehicle's rigid body (mass, full inertia, gyroscopic terms); the world
//! holds no colliders: contacts are found and their forces computed by the compliant model of
//! [`crate::contact`] against the obstacles' shapes, so rapier's broad and narrow phases would
//! only add work to every step.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rapier3d::glamx::{Mat3, Quat, Vec3};
use rapier3d::prelude::*;

use crate::contact::{ContactModel, ContactObstacle, ContactRecord, ContactWrench};
use crate::params::{Material, VehicleParams};
use crate::vehicle::{self, Part, PartKind, from_vec3, to_vec3};

mod lockstep;
mod obstacle;
pub use lockstep::Lockstep;
pub use obstacle::{ObstacleKind, ObstacleSpec};

/// The true state of the vehicle at the end of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueState {
    /// Time (s).
    pub t: f64,
    /// Center of mass, world (m).
    pub pos_world: Vector3<f64>,
    /// Velocity, world (m/s).
    pub vel_world: Vector3<f64>,
    /// Attitude, body to world.
    pub q_world_body: UnitQuaternion<f64>,
    /// Angular velocity, body frame (rad/s).
    pub omega_body: Vector3<f64>,
    /// Acceleration of the center of mass over the last step, world (m/s²).
    pub accel_world: Vector3<f64>,
    /// Angular acceleration over the last step, body frame (rad/s²).
    pub alpha_body: Vector3<f64>,
}

/// Why a rotor lost its thrust for good.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BreakCause {
    /// Its propeller struck an obstacle at this normal speed (m/s) and broke.
    Strike {
        /// Normal speed of the first touch at the contact point (m/s).
        normal_speed: f64,
        /// The obstacle (0 is the ground).
        obstacle: usize,
    },
    /// The scenario failed the motor.
    Failure,
    /// Its propeller was broken by the caller ([`World::break_propeller`]: a study or a test),
    /// as a strike would break it.
    Broken,
}

/// A rotor broken in a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorBreak {
    /// Rotor index (0-based, the vehicle file's order).
    pub rotor: usize,
    /// Start of the step in which it broke (s).
    pub t: f64,
    /// Fraction of its thrust it delivers from then on.
    pub thrust_fraction: f64,
    /// Why.
    pub cause: BreakCause,
    /// Height of the center of mass above the ground plane at the start of that step (m).
    pub height_m: f64,
    /// Vertical velocity then (m/s, up positive).
    pub vz_mps: f64,
}

/// The simulated world.
pub struct World {
    /// rapier's pipeline and the vehicle's body, or `None` while the body is stepped in a
    /// [`Lockstep`] with other worlds'.
    own: Option<Box<PhysicsWorld>>,
    body: RigidBodyHandle,
    params: VehicleParams,
    parts: Vec<Part>,
    inertia_body: Matrix3<f64>,
    inv_inertia_body: Matrix3<f64>,
    obstacles: Vec<ObstacleSpec>,
    contacts: ContactModel,
    bounding_radius: f64,
    dt: f64,
    tick: u64,
    state: TrueState,
    applied: [f64; 4],
    /// Whether every wrench applied so far was finite (rapier drops a non-finite one).
    wrench_finite: bool,
    health: [f64; 4],
    breaks: Vec<RotorBreak>,
    records_seen: usize,
    /// The body, while a lockstep has it parked.
    parked: Option<RigidBody>,
}

/// How far ahead of a touch the contact geometry is computed (m).
const PREDICTION_M: f64 = 0.02;

impl World {
    /// A world with the ground, `obstacles`, and the vehicle at `pos` with attitude `q` and
    /// velocity `vel`, stepped at `dt`. The ground's material is `ground`.
    pub fn new(
        params: &VehicleParams,
        ground: Material,
        obstacles: &[ObstacleSpec],
        pos: Vector3<f64>,
        q: UnitQuaternion<f64>,
        vel: Vector3<f64>,
        dt: f64,
    ) -> Self {
        let mut phys = pipeline(dt);

        let inertia_body = vehicle::inertia_matrix(params);
        let m = inertia_body.cast::<f32>();
        let mat = Mat3::from_cols(
            Vec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
            Vec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
            Vec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
        );
        let mprops =
            MassProperties::with_inertia_matrix(Vec3::ZERO, params.body.mass_kg as f32, mat);
        let qf: Quat = q.cast::<f32>().into();
        let body = phys.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(to_vec3(&pos), qf))
                .linvel(to_vec3(&vel))
                .additional_mass_properties(mprops)
                .can_sleep(false),
        );
        let parts = vehicle::build_parts(params);
        let bounding_radius = vehicle::bounding_radius(params);
        let mut all = vec![ObstacleSpec {
            name: "ground".into(),
            kind: ObstacleKind::Ground,
            material: ground,
        }];
        all.extend(obstacles.iter().cloned());
        let contact_obstacles = all
            .iter()
            .map(|spec| {
                let (shape, pose) = spec.shape_and_pose();
                let aabb = match spec.kind {
                    ObstacleKind::Ground => None,
                    _ => Some(shape.compute_aabb(&pose)),
                };
                ContactObstacle {
                    shape,
                    pose,
                    material: spec.material,
                    aabb,
                }
            })
            .collect();
        let obstacles = all;
        let r = &params.rotors;
        let blades = r
            .positions_m
            .iter()
            .zip(&r.spin)
            .map(|(hub, spin)| {
                r.momentum_per_sqrt_thrust()
                    .is_some()
                    .then(|| crate::contact::Blade {
                        hub_body: Vector3::from(*hub),
                        spin: spin.sign(),
                        inertia: r.prop_inertia_kgm2,
                        kf: r.thrust_coefficient_n_per_radps2,
                        tau: params.motor.tau_s,
                        omega_cmd: (params.hover_thrust_per_rotor()
                            / r.thrust_coefficient_n_per_radps2)
                            .sqrt(),
                        deficit: 0.0,
                        max_recovery_torque: r.prop_inertia_kgm2
                            * (params.motor.thrust_max_n / r.thrust_coefficient_n_per_radps2)
                                .sqrt()
                            / (2.5 * params.motor.tau_s),
                        share: 1.0,
                    })
            })
            .collect();
        let contacts = ContactModel::new(params.contact, &parts, contact_obstacles, PREDICTION_M)
            .with_blades(blades);
        let inv_inertia_body = inertia_body
            .try_inverse()
            .expect("validated inertia is invertible");
        let mut w = Self {
            own: Some(Box::new(phys)),
            body,
            params: params.clone(),
            parts,
            inertia_body,
            inv_inertia_body,
            obstacles,
            contacts,
            bounding_radius,
            dt,
            tick: 0,
            applied: [0.0; 4],
            wrench_finite: true,
            health: [1.0; 4],
            breaks: Vec::new(),
            records_seen: 0,
            parked: None,
            state: TrueState {
                t: 0.0,
                pos_world: pos,
                vel_world: vel,
                q_world_body: q,
                omega_body: Vector3::zeros(),
                accel_world: Vector3::zeros(),
                alpha_body: Vector3::zeros(),
            },
        };
        w.state = w.read_state(w.body(None), Vector3::zeros(), Vector3::zeros());
        w
    }

    /// The vehicle's rigid body: in the world's own pipeline, or in `lockstep`'s.
    fn body<'a>(&'a self, lockstep: Option<&'a Lockstep>) -> &'a RigidBody {
        if let Some(rb) = &self.parked {
            return rb;
        }
        match (&self.own, lockstep) {
            (Some(own), _) => &own.bodies[self.body],
            (None, Some(l)) => &l.phys.bodies[self.body],
            (None, None) => panic!("{LOCKSTEP_MISUSE}"),
        }
    }

    fn body_mut<'a>(&'a mut self, lockstep: Option<&'a mut Lockstep>) -> &'a mut RigidBody {
        assert!(
            self.parked.is_none(),
            "the world's body is parked: unpark it before stepping the world"
        );
        match (&mut self.own, lockstep) {
            (Some(own), _) => &mut own.bodies[self.body],
            (None, Some(l)) => &mut l.phys.bodies[self.body],
            (None, None) => panic!("{LOCKSTEP_MISUSE}"),
        }
    }

    /// Whether the world's body is stepped in a [`Lockstep`].
    pub fn in_lockstep(&self) -> bool {
        self.own.is_none()
    }

    fn read_state(
        &self,
        rb: &RigidBody,
        accel_world: Vector3<f64>,
        alpha_body: Vector3<f64>,
    ) -> TrueState {
        let q: UnitQuaternion<f32> = (*rb.rotation()).into();
        let q = q.cast::<f64>();
        let omega_world = from_vec3(rb.angvel());
        TrueState {
            t: self.tick as f64 * self.dt,
            pos_world: from_vec3(rb.translation()),
            vel_world: from_vec3(rb.linvel()),
            q_world_body: q,
            omega_body: q.inverse() * omega_world,
            accel_world,
            alpha_body,
        }
    }

    /// Advance one step with the delivered rotor thrusts (N) in a wind of `wind_world` (m/s).
    /// The contact wrench applied in the step is [`World::contact_wrench`] afterwards.
    ///
    /// # Panics
    /// If the world is in a [`Lockstep`] (step that instead).
    pub fn step(&mut self, thrusts: &[f64; 4], wind_world: &Vector3<f64>) {
        self.apply(None, thrusts, wind_world);
        self.integrate();
        self.advance(None);
    }

    /// rapier's step of the world's own pipeline, between [`World::apply`] and
    /// [`World::advance`].
    ///
    /// # Panics
    /// If the world is in a [`Lockstep`].
    pub fn integrate(&mut self) {
        self.own.as_mut().expect(LOCKSTEP_MISUSE).step();
    }

    /// The first half of a step: the contact model and the rotors' and air's wrench, applied to
    /// the body (in `lockstep`'s pipeline when the world is in one). rapier then steps, and
    /// [`World::advance`] reads the new state.
    pub fn apply(
        &mut self,
        lockstep: Option<&mut Lockstep>,
        thrusts: &[f64; 4],
        wind_world: &Vector3<f64>,
    ) {
        let s = self.state;
        // A failed motor turns its whole propeller slower, at the speed of the thrust it
        // delivers; a broken propeller turns at its motor's speed with less of its blade.
        let mut spun = *thrusts;
        for b in &self.breaks {
            if b.cause == BreakCause::Failure {
                spun[b.rotor] *= self.health[b.rotor];
            }
        }
        self.contacts.set_thrusts(&spun);
        // In free flight the contact model has nothing to do (most steps of most flights):
        // the body's state for it is built only where it may touch.
        if self.contacts.idle(&s.pos_world, self.bounding_radius) {
            self.contacts.clear();
        } else {
            let r = s.q_world_body.to_rotation_matrix();
            let inv_inertia_world = r.matrix() * self.inv_inertia_body * r.matrix().transpose();
            let pose = *self.body(lockstep.as_deref()).position();
            let body_state = crate::contact::BodyState {
                pose,
                com: s.pos_world,
                vel: s.vel_world,
                omega: s.q_world_body * s.omega_body,
                rotation: s.q_world_body,
                mass: self.params.body.mass_kg,
                inv_inertia_world,
                // What the rotors pushed with in the step before.
                thrust_n: self.applied.iter().sum(),
            };
            self.contacts
                .compute(s.t, self.dt, &body_state, &self.parts, self.bounding_radius);
        }
        if self.params.damage.enabled {
            self.break_struck_rotors(s.t);
        }
        let blade_tz = self.contacts.blade_recovery(self.dt);
        // The propellers' net spin, once a strike has slowed one or one has broken, turns with
        // the airframe: the gyroscopic torque -ω × L on the body. A broken rotor keeps the
        // share of its spinning inertia that its thrust keeps (assumed: the blade carries the
        // inertia, and a stopped motor or a blade gone spins nothing).
        let gyro = -s
            .omega_body
            .cross(&Vector3::new(0.0, 0.0, self.contacts.blade_momentum()));
        let contact = self.contacts.wrench();

        // A struck propeller turns slower and pushes less until its motor has it back up.
        let mut thrusts = *thrusts;
        // (An unstruck one, no spin lost, delivers its thrust whole: a factor of exactly 1.)
        for (t, b) in thrusts.iter_mut().zip(self.contacts.blades()) {
            if let Some(b) = b
                && b.deficit > 0.0
            {
                *t *= b.thrust_factor();
            }
        }
        // A broken rotor delivers its fraction for good.
        for b in &self.breaks {
            thrusts[b.rotor] *= self.health[b.rotor];
        }
        self.applied = thrusts;
        let (f_rotor, tau_rotor) = vehicle::rotor_wrench(&self.params, &thrusts);
        let v_air_body = s.q_world_body.inverse() * (s.vel_world - wind_world);
        let omega_sum = vehicle::rotor_speed_sum(&self.params, &thrusts);
        let f_drag = vehicle::drag_body(&self.params, &v_air_body, omega_sum);
        let force = s.q_world_body * (f_rotor + f_drag) + contact.force;
        let torque =
            s.q_world_body * (tau_rotor + gyro + Vector3::new(0.0, 0.0, blade_tz)) + contact.torque;

        // rapier works in f32: a wrench beyond its range is as lost as a NaN.
        let (force, torque) = (to_vec3(&force), to_vec3(&torque));
        if !(force.is_finite() && torque.is_finite()) {
            self.wrench_finite = false;
        }
        let rb = self.body_mut(lockstep);
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force(force, true);
        rb.add_torque(torque, true);
    }

    /// The second half of a step, once rapier has stepped the body: the new true state.
    pub fn advance(&mut self, lockstep: Option<&Lockstep>) {
        let s = self.state;
        self.tick += 1;
        let rb = self.body(lockstep);
        let v_new = from_vec3(rb.linvel());
        let w_new = from_vec3(rb.angvel());
        let accel = (v_new - s.vel_world) / self.dt;
        let q_new = {
            let q: UnitQuaternion<f32> = (*rb.rotation()).into();
            q.cast::<f64>()
        };
        let alpha_body = q_new.inverse() * ((w_new - s.q_world_body * s.omega_body) / self.dt);
        self.state = self.read_state(rb, accel, alpha_body);
    }

    /// Rotors whose propeller touched an obstacle for the first time in this step at the
    /// vehicle file's breaking normal speed or faster break.
    fn break_struck_rotors(&mut self, t: f64) {
        let d = self.params.damage;
        let records = self.contacts.records();
        let struck: Vec<(usize, f64, usize)> = records[self.records_seen..]
            .iter()
            .filter_map(|r| match r.part {
                PartKind::Rotor(i) if r.normal_speed >= d.break_normal_speed_mps => {
                    Some((i, r.normal_speed, r.obstacle))
                }
                _ => None,
            })
            .collect();
        self.records_seen = records.len();
        for (rotor, normal_speed, obstacle) in struck {
            self.break_rotor(
                rotor,
                t,
                d.broken_thrust_fraction,
                BreakCause::Strike {
                    normal_speed,
                    obstacle,
                },
            );
        }
    }

    fn break_rotor(&mut self, rotor: usize, t: f64, fraction: f64, cause: BreakCause) {
        if rotor >= 4 || self.breaks.iter().any(|b| b.rotor == rotor) {
            return;
        }
        self.health[rotor] = fraction;
        // A broken propeller keeps the share of its blade, and of its spinning inertia, that
        // its thrust keeps; a failed motor's propeller stays whole and turns at sqrt(fraction)
        // of the speed (see `apply`), so its momentum is sqrt(fraction) of an intact one's,
        // none once the motor has stopped.
        let share = match cause {
            BreakCause::Failure if fraction > 0.0 => 1.0,
            _ => fraction,
        };
        self.contacts.break_blade(rotor, share);
        self.breaks.push(RotorBreak {
            rotor,
            t,
            thrust_fraction: fraction,
            cause,
            height_m: self.state.pos_world.z,
            vz_mps: self.state.vel_world.z,
        });
    }

    /// Fail rotor `rotor` (0-based) from the next step on: it delivers `thrust_fraction` of
    /// its thrust for good (a motor failure; nothing if it is broken already).
    pub fn fail_rotor(&mut self, rotor: usize, thrust_fraction: f64) {
        let t = self.tick as f64 * self.dt;
        self.break_rotor(rotor, t, thrust_fraction, BreakCause::Failure);
    }

    /// Break rotor `rotor`'s propeller (0-based) from the next step on, as a strike at the
    /// breaking speed would: it keeps `fraction` of its blade, of its thrust and of its
    /// spinning inertia, at its motor's speed (nothing if it is broken already).
    pub fn break_propeller(&mut self, rotor: usize, fraction: f64) {
        let t = self.tick as f64 * self.dt;
        self.break_rotor(rotor, t, fraction, BreakCause::Broken);
    }

    /// The rotors broken so far, in the order they broke.
    pub fn rotor_breaks(&self) -> &[RotorBreak] {
        &self.breaks
    }

    /// Whether propeller strikes are modelled from blade spin (exposed rotors with a
    /// propeller inertia and thrust coefficient); otherwise `[prop_strike]` applies.
    pub fn models_blade_strikes(&self) -> bool {
        self.contacts.blades().iter().any(Option::is_some)
    }

    /// The rotor thrusts the last step applied (N): the delivered ones, less what struck
    /// propellers lost.
    pub fn applied_thrusts(&self) -> [f64; 4] {
        self.applied
    }

    /// Whether every force and torque applied to the body so far was finite: a wind, a drag or
    /// a contact that overflows gives an infinite or NaN wrench, which rapier does not apply,
    /// so that the body would go on as if nothing pushed it.
    pub fn wrench_finite(&self) -> bool {
        self.wrench_finite
    }

    /// The propellers' spin states (`None` where blade strikes are not modelled).
    pub fn blades(&self) -> &[Option<crate::contact::Blade>] {
        self.contacts.blades()
    }

    /// The contact wrench of the last step and the pairs that touched in it.
    pub fn contact_wrench(&self) -> &ContactWrench {
        self.contacts.wrench()
    }

    /// The true state after the last step.
    pub fn state(&self) -> &TrueState {
        &self.state
    }

    /// Steps taken so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Every contact so far.
    pub fn contacts(&self) -> &[ContactRecord] {
        self.contacts.records()
    }

    /// Obstacle `i` (0 is the ground).
    pub fn obstacle(&self, i: usize) -> &ObstacleSpec {
        &self.obstacles[i]
    }

    /// Number of obstacles including the ground.
    pub fn obstacle_count(&self) -> usize {
        self.obstacles.len()
    }

    /// The vehicle's parts.
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The vehicle's parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The inertia tensor in the body frame.
    pub fn inertia_body(&self) -> &Matrix3<f64> {
        &self.inertia_body
    }

    /// The bare rapier world, for benchmarking: step it with a constant body-frame wrench.
    ///
    /// # Panics
    /// If the world is in a [`Lockstep`].
    pub fn bare_step(&mut self, force_body: &Vector3<f64>, torque_body: &Vector3<f64>) {
        self.bare_apply(None, force_body, torque_body);
        self.integrate();
    }

    /// The bare world's wrench, applied for a step of `lockstep` (benchmarking).
    pub fn bare_apply(
        &mut self,
        lockstep: Option<&mut Lockstep>,
        force_body: &Vector3<f64>,
        torque_body: &Vector3<f64>,
    ) {
        let rb = self.body_mut(lockstep);
        let q = *rb.rotation();
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force(q * to_vec3(force_body), true);
        rb.add_torque(q * to_vec3(torque_body), true);
    }
}

const LOCKSTEP_MISUSE: &str =
    "the world's body is in a Lockstep: step it through the Lockstep (apply, step, advance)";

/// rapier's pipeline as every world uses it: gravity, the step, no contact recycling and no
/// continuous collision detection (there are no colliders; contacts are the compliant model's,
/// whose rigid stop catches a layer bottoming out within a step). Without CCD rapier skips its
/// per-body fast-motion test after every solve, which it makes even for a body with nothing to
/// collide with; the motion is the same. Nor are there stabilization passes: after each substep
/// rapier solves its constraints once more without bias, and with no constraint that pass
/// changes nothing (the substeps' integration is the same, bit for bit) but costs a twentieth
/// of a lone body's step.
fn pipeline(dt: f64) -> PhysicsWorld {
    let mut phys = PhysicsWorld::new();
    phys.gravity = Vector::new(0.0, 0.0, -crate::GRAVITY as f32);
    phys.integration_parameters.dt = dt as f32;
    phys.integration_parameters.contact_recycling = false;
    phys.integration_parameters.max_ccd_substeps = 0;
    phys.integration_parameters
        .num_internal_stabilization_iterations = 0;
    phys
}
