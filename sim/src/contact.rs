//! Compliant contact between the vehicle and the world, and the ground-truth contact record.
//!
//! A rigid contact stops a 27 g quadrotor in one 1 ms step: its IMU would read over 1000 m/s²,
//! far above the 20-70 m/s² real Crazyflies report for 1-1.4 m/s pole impacts. Real airframes
//! give: propellers bend, arms flex, guards deform. So the vehicle's parts carry a compliant
//! layer with a Hunt-Crossley normal force
//!
//! `F_n = k δ^n (1 + α δ̇)`, `α = 8 (1 - e) / (5 e v_in)` (Flores et al. 2011),
//!
//! where δ is the penetration of the true part geometry into the obstacle, δ̇ its rate, `v_in`
//! the normal approach speed at first touch and `e` the restitution of the pair; within a step
//! the damping takes at most the point's normal momentum (a dashpot stops, never throws back:
//! a small `e`'s damping, growing as 1/e, would otherwise return the point faster than it came).
//! Friction is regularized Coulomb, `|F_t| <= μ F_n`, bounded so that it never reverses the
//! sliding velocity within a step. When δ exceeds `max_compression_m` (`body_max_compression_m` for the central
//! body) or would within the step, the layer has bottomed out and a rigid stop
//! removes the normal approach velocity in one step, so a fast vehicle cannot tunnel through a
//! thin obstacle. A stop in the contact's first compression leaves the point moving off at the
//! speed from which the layer's extension (its elastic energy, less its damping, against gravity
//! and the rotors' thrust) completes a touch of restitution `e` on `v_in`, whether or not its
//! layer bottomed out, but never faster than `e` times the speed it catches; a later stop (a
//! layer pressed to its bottom again) leaves at `e` times that speed. A touch too slow to climb
//! back out of a layer that barely holds the weight bounces faster than `e` (see
//! `ContactModel::stop_exit_speed`).
//!
//! Simultaneous contacts are consistent. Each part is one compliant layer: the points of a
//! manifold share their primitive's stiffness, and where two primitives of one part touch at the
//! same place (two guard capsules at their shared end) they share it too; separate parts (two
//! propellers on one pole) are layers in parallel, their stiffnesses adding. The rigid stops of
//! a step are solved together: the normal impulses `λ >= 0` with `K λ = v_n + u_s + Δv_c`
//! (`K` the points' coupled inverse effective mass, `u_s` the stop's leaving speed, `Δv_c` what
//! the step's compliant forces already do to each point's normal speed), so two points
//! bottoming out at once share one stop, and a stop adds to the layer's force of the step only
//! what the aim needs.
//!
//! A spinning propeller that strikes an obstacle ([`Blade`]) meets it at the blade's speed
//! (`ω r`, tens of m/s), not at the airframe's: its friction acts against the blade's motion
//! whatever the airframe does. The force reaches the airframe through the hub; its moment about
//! the rotor's axis goes into slowing the propeller (angular momentum `I_p ω`), and while the
//! propeller is below its commanded speed the motor drives it back up with its time constant,
//! its reaction torque acting on the airframe. A propeller stopped by the obstacle is a still
//! disk with ordinary friction.
//!
//! Geometry comes from parry's contact manifolds (the geometry library under rapier), computed
//! at the current poses each step, part primitive against obstacle. The pair's restitution is
//! `e_part * e_obstacle` (a rigid steel pole is 1); its friction `sqrt(μ_part μ_obstacle)`.
//!
//! Ground truth: a contact starts at the first step where the true geometry touches (δ >= 0,
//! not a predictive contact) and ends once the pair has been apart for [`END_HOLD_S`].

use nalgebra::{Matrix3, Vector3};
use parry3d::bounding_volume::Aabb;
use parry3d::query::{
    ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, PersistentQueryDispatcher,
};
use rapier3d::prelude::{Pose, SharedShape};
use serde::Serialize;

use crate::params::{ContactParams, Material};
use crate::vehicle::{Part, PartKind, from_vec3};

mod blade;
mod record;
mod response;
pub use blade::Blade;

/// Contacts apart for less than this are one contact (s).
pub const END_HOLD_S: f64 = 0.005;
/// Smallest approach speed used in the damping coefficient (m/s).
const MIN_APPROACH_SPEED: f64 = 0.05;
/// Points of two primitives of one part closer than this touch at the same place (m).
const SAME_PLACE_M: f64 = 0.002;

/// Where a pair first touched in a step: point, normal at the vehicle, normal approach speed.
type FirstTouch = (Vector3<f64>, Vector3<f64>, f64);

/// The share of its layer that touching point `a` has: one over the number of primitives of
/// its part touching the obstacle at its place. Points are gathered primitive by primitive, so
/// each primitive's points are contiguous.
fn layer_share(points: &[Touch], a: &Touch) -> f64 {
    let mut others = 0;
    let mut last = None;
    for b in points.iter().filter(|b| {
        b.ip == a.ip
            && b.io == a.io
            && b.prim != a.prim
            && (b.point - a.point).norm() < SAME_PLACE_M
    }) {
        if last != Some(b.prim) {
            others += 1;
            last = Some(b.prim);
        }
    }
    1.0 / (1 + others) as f64
}

/// One touching point of a (part, obstacle) pair in a step.
struct Touch {
    ip: usize,
    io: usize,
    prim: usize,
    point: Vector3<f64>,
    /// Normal from the vehicle into the obstacle.
    n: Vector3<f64>,
    /// From the center of mass.
    r: Vector3<f64>,
    v_point: Vector3<f64>,
    v_n: f64,
    delta: f64,
    /// Share of its primitive's layer (a manifold's points share it).
    w: f64,
    e: f64,
    mu: f64,
    max_delta: f64,
    v_in: f64,
}

/// One ground-truth contact of a vehicle part with an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactRecord {
    /// Index of the obstacle in the world (0 is the ground).
    pub obstacle: usize,
    /// The part that touched.
    #[serde(skip)]
    pub part: PartKind,
    /// Time of the first real touch (s).
    pub t_start: f64,
    /// Time the contact ended (s), `None` while it lasts.
    pub t_end: Option<f64>,
    /// Contact point at first touch, world frame (m).
    pub point: [f64; 3],
    /// Obstacle surface normal at first touch, pointing at the vehicle, world frame.
    pub normal: [f64; 3],
    /// Speed of the vehicle's center of mass at first touch (m/s).
    pub speed: f64,
    /// Approach speed of the touching point along the normal at first touch (m/s).
    pub normal_speed: f64,
    /// Peak total normal force of the pair (N).
    pub peak_force: f64,
    /// Normal impulse of the pair over the contact (N s).
    pub impulse: f64,
    /// Deepest penetration (m).
    pub max_penetration: f64,
}

/// An obstacle as the contact model sees it.
pub struct ContactObstacle {
    /// Shape.
    pub shape: SharedShape,
    /// Pose in the world.
    pub pose: Pose,
    /// Material.
    pub material: Material,
    /// Bounding box in the world; `None` for the ground half-space z <= 0.
    pub aabb: Option<Aabb>,
}

impl ContactObstacle {
    /// Whether a sphere at `c` of radius `r` is within `margin` of the obstacle's bounding box.
    fn may_touch(&self, c: &Vector3<f64>, r: f64, margin: f64) -> bool {
        match &self.aabb {
            None => c.z - r < margin,
            Some(b) => {
                let d2: f64 = (0..3)
                    .map(|i| {
                        let (lo, hi) = (b.mins[i] as f64, b.maxs[i] as f64);
                        let d = (lo - c[i]).max(c[i] - hi).max(0.0);
                        d * d
                    })
                    .sum();
                d2.sqrt() < r + margin
            }
        }
    }
}

/// The kinematic state of the vehicle body that the contact forces depend on.
pub struct BodyState {
    /// Pose of the body frame (origin at the center of mass).
    pub pose: Pose,
    /// Center of mass, world (m).
    pub com: Vector3<f64>,
    /// Linear velocity, world (m/s).
    pub vel: Vector3<f64>,
    /// Angular velocity, world (rad/s).
    pub omega: Vector3<f64>,
    /// Attitude, body to world.
    pub rotation: nalgebra::UnitQuaternion<f64>,
    /// Mass (kg).
    pub mass: f64,
    /// Inverse inertia tensor in the world frame.
    pub inv_inertia_world: Matrix3<f64>,
    /// The rotors' total thrust on the airframe (N, along body z), as the aim of a rigid stop
    /// counts it (see [`ContactModel::stop_exit_speed`]).
    pub thrust_n: f64,
}

impl BodyState {
    /// The body's effective mass at the lever arm `r` (m, from the center of mass, world) for
    /// a push along the unit direction `dir`: `1 / (1/m + (r × d) · I⁻¹ (r × d))` (kg).
    pub fn effective_mass(&self, r: &Vector3<f64>, dir: &Vector3<f64>) -> f64 {
        let rd = r.cross(dir);
        1.0 / (1.0 / self.mass + rd.dot(&(self.inv_inertia_world * rd)))
    }
}

#[derive(Default)]
struct PrimPair {
    manifolds: Vec<ContactManifold<(), ()>>,
    workspace: Option<ContactManifoldsWorkspace>,
}

/// Live state of one (part, obstacle) pair.
#[derive(Clone, Copy)]
struct Active {
    record: usize,
    v_in: f64,
    last_touch: f64,
    /// Still in the contact's first compression: no rigid stop has caught its layer and no
    /// point of it has yet moved off the obstacle.
    compressing: bool,
}

/// Total wrench from the contacts of one step, and the pairs touching in it.
#[derive(Debug, Clone, Default)]
pub struct ContactWrench {
    /// Force on the body, world frame (N).
    pub force: Vector3<f64>,
    /// Torque about the center of mass, world frame (N m).
    pub torque: Vector3<f64>,
    /// (part, obstacle) pairs that touch in this step.
    pub touching: Vec<(PartKind, usize)>,
}

impl ContactWrench {
    fn clear(&mut self) {
        self.force = Vector3::zeros();
        self.torque = Vector3::zeros();
        self.touching.clear();
    }
}

/// The contact model: per-pair geometry caches, live contacts and the record.
pub struct ContactModel {
    params: ContactParams,
    obstacles: Vec<ContactObstacle>,
    /// Bounding sphere of each primitive: center in the body frame and radius.
    spheres: Vec<Vec<(Vector3<f64>, f64)>>,
    wrench: ContactWrench,
    prediction: f32,
    /// `pairs[part][primitive][obstacle]`
    pairs: Vec<Vec<Vec<PrimPair>>>,
    active: Vec<Vec<Option<Active>>>,
    /// How many of `active` are `Some`: a live contact of any pair.
    n_active: usize,
    records: Vec<ContactRecord>,
    blades: Vec<Option<Blade>>,
    /// Per-step scratch, kept to spare allocations.
    scratch: Scratch,
}

/// Buffers one [`ContactModel::compute`] fills and the next reuses.
#[derive(Default)]
struct Scratch {
    points: Vec<Touch>,
    first_touch: Vec<Option<FirstTouch>>,
    deepest: Vec<f64>,
    pair_force: Vec<f64>,
    shares: Vec<f64>,
    rigid: Vec<usize>,
    /// (part, obstacle) pairs whose first compression ended in this step (a rigid stop caught
    /// a point, or a point moved off).
    decompressed: Vec<(usize, usize)>,
}

impl ContactModel {
    /// A contact model for `parts` against `obstacles`.
    pub fn new(
        params: ContactParams,
        parts: &[Part],
        obstacles: Vec<ContactObstacle>,
        prediction: f64,
    ) -> Self {
        let n_obstacles = obstacles.len();
        let spheres = parts
            .iter()
            .map(|p| {
                p.primitives
                    .iter()
                    .map(|prim| {
                        let bs = prim.shape.compute_bounding_sphere(&prim.pose_body);
                        (from_vec3(bs.center), bs.radius as f64)
                    })
                    .collect()
            })
            .collect();
        let pairs = parts
            .iter()
            .map(|p| {
                p.primitives
                    .iter()
                    .map(|_| (0..n_obstacles).map(|_| PrimPair::default()).collect())
                    .collect()
            })
            .collect();
        Self {
            params,
            obstacles,
            spheres,
            wrench: ContactWrench::default(),
            prediction: prediction as f32,
            pairs,
            active: vec![vec![None; n_obstacles]; parts.len()],
            n_active: 0,
            records: Vec::new(),
            blades: Vec::new(),
            scratch: Scratch::default(),
        }
    }

    /// Model blade strikes for these propellers (indexed by rotor; `None`: not modelled).
    pub fn with_blades(mut self, blades: Vec<Option<Blade>>) -> Self {
        self.blades = blades;
        self
    }

    /// The propellers' spin states.
    pub fn blades(&self) -> &[Option<Blade>] {
        &self.blades
    }

    /// Set each propeller's commanded speed from the thrust it delivers (N).
    pub fn set_thrusts(&mut self, thrusts: &[f64; 4]) {
        for (b, t) in self.blades.iter_mut().zip(thrusts) {
            if let Some(b) = b {
                b.omega_cmd = (t.max(0.0) / b.kf).sqrt();
                b.deficit = b.deficit.min(b.omega_cmd);
            }
        }
    }

    /// The motors' reaction to driving struck propellers back up to speed: torque on the
    /// airframe about body z (N m); the deficits shrink by what that torque gives over `dt`.
    pub fn blade_recovery(&mut self, dt: f64) -> f64 {
        let mut tz = 0.0;
        for b in self.blades.iter_mut().flatten() {
            if b.deficit > 0.0 && b.share > 0.0 {
                let torque = b.recovery_torque(dt);
                tz -= b.spin * torque;
                b.deficit = (b.deficit - torque * dt / b.spinning_inertia()).max(0.0);
            }
        }
        tz
    }

    /// Net angular momentum of the propellers about body z (N m s): zero when they all turn
    /// as fast as their thrusts say, not once a strike has slowed one or one has broken.
    pub fn blade_momentum(&self) -> f64 {
        self.blades
            .iter()
            .flatten()
            .map(Blade::angular_momentum)
            .sum()
    }

    /// Rotor `i`'s propeller broke: `share` of it is left ([`Blade::share`]; nothing where
    /// blade strikes are not modelled).
    pub fn break_blade(&mut self, i: usize, share: f64) {
        if let Some(Some(b)) = self.blades.get_mut(i) {
            b.share = share.clamp(0.0, 1.0);
        }
    }

    /// Every contact so far, in order of first touch.
    pub fn records(&self) -> &[ContactRecord] {
        &self.records
    }

    /// The wrench of the last [`ContactModel::compute`].
    pub fn wrench(&self) -> &ContactWrench {
        &self.wrench
    }

    /// Free flight: no live contact, and the vehicle's bounding sphere (radius `reach` about
    /// its center of mass `com`) far from every obstacle. [`ContactModel::compute`] would then
    /// skip every pair and change no record: [`ContactModel::clear`] does the same.
    pub fn idle(&self, com: &Vector3<f64>, reach: f64) -> bool {
        let margin = self.prediction as f64;
        self.n_active == 0
            && !self
                .obstacles
                .iter()
                .any(|o| o.may_touch(com, reach, margin))
    }

    /// An idle step ([`ContactModel::idle`]): no wrench.
    pub fn clear(&mut self) {
        self.wrench.clear();
    }

    /// Compute the contact wrench at time `t` for the body state, and update the record.
    /// `reach` is the radius of a sphere about the center of mass that holds every part. On an
    /// [`ContactModel::idle`] step it finds nothing and changes no record, as
    /// [`ContactModel::clear`] does without building the body state (the caller's choice).
    pub fn compute(&mut self, t: f64, dt: f64, body: &BodyState, parts: &[Part], reach: f64) {
        let mut out = std::mem::take(&mut self.wrench);
        out.clear();
        // 1. Every touching point of every (part, obstacle) pair, from the contact manifolds.
        let mut sc = std::mem::take(&mut self.scratch);
        let n_pairs = parts.len() * self.obstacles.len();
        self.gather(body, parts, reach, &mut sc);
        // 2. One part is one compliant layer: where two primitives of a part touch the
        // obstacle at the same place (two guard capsules at their shared end) they share it.
        let points = &sc.points;
        sc.shares.clear();
        sc.shares
            .extend(points.iter().map(|a| layer_share(points, a)));
        let shares = &sc.shares;
        // 3. Compliant normal force and friction of every point.
        sc.pair_force.clear();
        sc.pair_force.resize(n_pairs, 0.0);
        let pair_force = &mut sc.pair_force;
        sc.rigid.clear();
        sc.decompressed.clear();
        let rigid = &mut sc.rigid;
        for (ic, (c, share)) in points.iter().zip(shares.iter()).enumerate() {
            let pair = c.ip * self.obstacles.len() + c.io;
            let w = c.w * share;
            let alpha = 8.0 * (1.0 - c.e) / (5.0 * c.e * c.v_in);
            let k = self.params.stiffness;
            let elastic = k * c.delta.powf(self.params.exponent);
            let mut f_n = w * (elastic * (1.0 + alpha * c.v_n)).max(0.0);
            // A dashpot brings the point to rest at most, never throws it back: over the step
            // the layer's damping takes no more than the point's share of its normal momentum.
            // (The damping grows as 1/e: at a pair restitution of 0.001 it is 1600 times the
            // elastic force per m/s of approach, and stepped explicitly it would return the
            // point faster than it came.)
            if c.v_n > 0.0 {
                let most = w * (elastic + body.effective_mass(&c.r, &c.n) * c.v_n / dt);
                if f_n > most {
                    f_n = most;
                }
            }
            // The layer bottoms out within this step at this approach speed (a 10 m/s impact
            // moves 10 mm per 1 ms step): a rigid stop, solved jointly below.
            if c.v_n > 0.0 && c.delta + c.v_n * dt > c.max_delta {
                rigid.push(ic);
            }
            if c.v_n <= 0.0 {
                sc.decompressed.push((c.ip, c.io));
            }
            let f = -f_n * c.n + self.friction(c, f_n, w, body, parts, dt, &mut out);
            out.force += f;
            out.torque += c.r.cross(&f);
            pair_force[pair] += f_n;
        }
        // 4. Rigid stops: the impulses that leave every bottomed-out point moving off at the
        // speed `rigid_impulses` aims at, together (two propellers on one pole share the stop
        // instead of each stopping the whole vehicle), net of what the compliant forces of this
        // step already do.
        if !rigid.is_empty() {
            let lambdas = self.rigid_impulses(t, points, shares, rigid, &out, body, dt);
            for (&ic, &lambda) in rigid.iter().zip(&lambdas) {
                if lambda <= 0.0 {
                    continue;
                }
                let c = &points[ic];
                let f = -(lambda / dt) * c.n;
                out.force += f;
                out.torque += c.r.cross(&f);
                pair_force[c.ip * self.obstacles.len() + c.io] += lambda / dt;
                sc.decompressed.push((c.ip, c.io));
            }
        }
        for (ip, part) in parts.iter().enumerate() {
            for io in 0..self.obstacles.len() {
                let pair = ip * self.obstacles.len() + io;
                let touching = sc.first_touch[pair].is_some();
                self.update_record(
                    t,
                    dt,
                    ip,
                    io,
                    part.kind,
                    body,
                    touching,
                    sc.first_touch[pair],
                    pair_force[pair],
                    sc.deepest[pair],
                );
                if touching {
                    out.touching.push((part.kind, io));
                }
            }
        }
        for &(ip, io) in &sc.decompressed {
            if let Some(a) = self.active[ip][io].as_mut() {
                a.compressing = false;
            }
        }
        self.wrench = out;
        self.scratch = sc;
    }

    /// The touching points of this step into `sc.points`, each pair's first touch and deepest
    /// penetration into `sc.first_touch` and `sc.deepest`.
    fn gather(&mut self, body: &BodyState, parts: &[Part], reach: f64, sc: &mut Scratch) {
        let dispatcher = DefaultQueryDispatcher;
        let margin = self.prediction as f64;
        let n_pairs = parts.len() * self.obstacles.len();
        sc.points.clear();
        sc.first_touch.clear();
        sc.first_touch.resize(n_pairs, None);
        sc.deepest.clear();
        sc.deepest.resize(n_pairs, 0.0);
        let points = &mut sc.points;
        let first_touch = &mut sc.first_touch;
        let deepest = &mut sc.deepest;
        for (ip, part) in parts.iter().enumerate() {
            for io in 0..self.obstacles.len() {
                let obs = &self.obstacles[io];
                if !(self.active[ip][io].is_some() || obs.may_touch(&body.com, reach, margin)) {
                    continue;
                }
                let pair = ip * self.obstacles.len() + io;
                let e = part.material.restitution * obs.material.restitution;
                let mu = (part.material.friction * obs.material.friction).sqrt();
                let v_in = self.active[ip][io].map(|a| a.v_in);
                let max_delta = match part.kind {
                    PartKind::Body => self
                        .params
                        .body_max_compression_m
                        .unwrap_or(self.params.max_compression_m),
                    _ => self.params.max_compression_m,
                };
                for (ik, prim) in part.primitives.iter().enumerate() {
                    let (c_body, r) = self.spheres[ip][ik];
                    let c_world = body.com + body.rotation * c_body;
                    let pp = &mut self.pairs[ip][ik][io];
                    if !obs.may_touch(&c_world, r, margin) {
                        pp.manifolds.clear();
                        continue;
                    }
                    let pose1 = body.pose * prim.pose_body;
                    let pos12 = pose1.inverse() * obs.pose;
                    if dispatcher
                        .contact_manifolds(
                            &pos12,
                            &*prim.shape.0,
                            &*obs.shape.0,
                            self.prediction,
                            &mut pp.manifolds,
                            &mut pp.workspace,
                        )
                        .is_err()
                    {
                        continue;
                    }
                    for m in &pp.manifolds {
                        let n = from_vec3(pose1.rotation * m.local_n1).normalize();
                        // The layer's stiffness belongs to the primitive, not to each point
                        // of its manifold: a face on a face shares it among its points.
                        let touching_points = m.points.iter().filter(|c| c.dist <= 0.0).count();
                        let w = 1.0 / touching_points.max(1) as f64;
                        for c in m.points.iter().filter(|c| c.dist <= 0.0) {
                            let delta = -(c.dist as f64);
                            deepest[pair] = deepest[pair].max(delta);
                            let p1 = from_vec3(pose1 * c.local_p1);
                            let p2 = from_vec3(obs.pose * c.local_p2);
                            let point = 0.5 * (p1 + p2);
                            let r = point - body.com;
                            let v_point = body.vel + body.omega.cross(&r);
                            let v_n = v_point.dot(&n); // > 0: approaching
                            if first_touch[pair].is_none() {
                                first_touch[pair] = Some((point, -n, v_n));
                            }
                            points.push(Touch {
                                ip,
                                io,
                                prim: ik,
                                point,
                                n,
                                r,
                                v_point,
                                v_n,
                                delta,
                                w,
                                e,
                                mu,
                                max_delta,
                                v_in: v_in.unwrap_or(v_n).max(MIN_APPROACH_SPEED),
                            });
                        }
                    }
                }
            }
        }
    }
}
