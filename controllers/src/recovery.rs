//! The recovery supervisor over the mission's setpoint: Nominal -> Stabilize -> Replan ->
//! Nominal to the goal, or Land when the goal is out of reach. It edits the setpoint only; the
//! controllers below it never change (the Crazyflie supervisor pattern).
//!
//! - Stabilize: hover where the collision happened, backed off from the point of collision,
//!   until level, still and clear of it (tilt from level < `stable_tilt_rad`, |ω| <
//!   `stable_rate_radps`, |v_z| < `stable_vz_mps`, at least `backoff_m` from the point of
//!   collision, held for `stable_hold_s`). The on-board attitude gains are scheduled on tilt
//!   meanwhile (see `OnboardStack`).
//! - Retreat (velocity-command vehicles, the paper's Tello): fly away from the point of
//!   collision at `retreat_speed_mps` for `retreat_s`.
//! - Replan: the artificial potential field of eq. (7)-(11) over the obstacles the points of
//!   collision describe (points closer than `join_m` are one wall-like segment, see
//!   [`crate::apf`]), saturated to `max_speed_mps`, with a tangential term when the goal lies
//!   behind an obstacle (the local minimum of a plain potential field). The way round (clockwise
//!   or not) is the shorter one, chosen once and kept until the mission resumes, so a wall hit
//!   again further along is followed on the same side. Back to Nominal on a straight line to the
//!   goal once that line clears every obstacle by `rho0_m`.
//! - Land: descend at `land_speed_mps` and cut the motors on the ground, when stabilizing or
//!   replanning times out, the vehicle stops making progress (hovers, or oscillates back to
//!   where it was), or it collides too often.

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use crate::apf::{self, Obstacle};
use crate::messages::Setpoint;
use crate::poc::PocMap;

/// The `[recovery]` table of a vehicle file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecoveryConfig {
    /// Level within this tilt counts as stable (rad).
    pub stable_tilt_rad: f64,
    /// Body rate below this counts as stable (rad/s).
    pub stable_rate_radps: f64,
    /// Vertical speed below this counts as stable (m/s).
    pub stable_vz_mps: f64,
    /// Stable for this long ends Stabilize (s).
    pub stable_hold_s: f64,
    /// Stabilize longer than this lands (s).
    pub stabilize_timeout_s: f64,
    /// The hover point is moved this far away from the point of collision (m).
    pub backoff_m: f64,
    /// Retreat speed of velocity-command vehicles (m/s).
    pub retreat_speed_mps: f64,
    /// Retreat duration of velocity-command vehicles (s).
    pub retreat_s: f64,
    /// ξ of eq. (8): attraction to the goal (1/s).
    pub xi: f64,
    /// η of eq. (9)-(10): repulsion of each point of collision.
    pub eta: f64,
    /// ρ0 of eq. (9)-(10): range of the repulsion (m); must exceed ε.
    pub rho0_m: f64,
    /// Tangential speed, as a fraction of `max_speed_mps`, round an obstacle that hides the goal.
    pub tangential_gain: f64,
    /// Points of collision closer than this are one obstacle, the segment between them (m).
    pub join_m: f64,
    /// Speed limit of the replanned motion (m/s).
    pub max_speed_mps: f64,
    /// Progress towards the goal of less than `stuck_progress_m` over `stuck_window_s` is stuck.
    pub stuck_window_s: f64,
    /// See `stuck_window_s` (m).
    pub stuck_progress_m: f64,
    /// Replan longer than this lands (s).
    pub replan_timeout_s: f64,
    /// Landing descent speed (m/s).
    pub land_speed_mps: f64,
    /// More detections than this land (repeated collisions).
    pub max_detections: usize,
}

/// The supervisor's phase (the discriminant is the value plotted in Rerun).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// Following the mission.
    Nominal,
    /// Hovering until stable after a collision.
    Stabilize,
    /// Flying away from the point of collision (velocity-command vehicles).
    Retreat,
    /// Potential-field motion around the known points of collision.
    Replan,
    /// Descending to land.
    Land,
    /// On the ground, motors off.
    Landed,
}

impl Phase {
    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Nominal => "nominal",
            Phase::Stabilize => "stabilize",
            Phase::Retreat => "retreat",
            Phase::Replan => "replan",
            Phase::Land => "land",
            Phase::Landed => "landed",
        }
    }
}

/// What the supervisor knows of the vehicle at a step (from mocap and IMU telemetry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    /// Time (s).
    pub t: f64,
    /// Position (m, world).
    pub pos: Vector3<f64>,
    /// Velocity (m/s, world).
    pub vel: Vector3<f64>,
    /// Tilt from level (rad).
    pub tilt: f64,
    /// Body rate magnitude (rad/s).
    pub rate: f64,
    /// Heading (rad).
    pub yaw: f64,
}

/// The supervisor.
#[derive(Debug, Clone)]
pub struct Supervisor {
    cfg: RecoveryConfig,
    velocity_vehicle: bool,
    goal: Vector3<f64>,
    phase: Phase,
    since: f64,
    map: PocMap,
    hold: Vector3<f64>,
    away: Vector2<f64>,
    stable_since: Option<f64>,
    /// Start of the current stuck window: time, distance to the goal, position.
    progress: (f64, f64, Vector3<f64>),
    /// Start of the window before it: distance to the goal, position.
    progress_prev: Option<(f64, Vector3<f64>)>,
    detections: usize,
    yaw: f64,
    merge_m: f64,
    resumed: bool,
    sense: Option<f64>,
    /// The map's point of the latest detection (merged), if it had one.
    last_poc: Option<Vector3<f64>>,
    /// The obstacles of the map's points.
    obstacles: Vec<Obstacle>,
}

impl Supervisor {
    /// A supervisor for a mission to `goal`; `epsilon` is the vehicle's ε of eq. (5).
    pub fn new(
        cfg: RecoveryConfig,
        goal: Vector3<f64>,
        velocity_vehicle: bool,
        epsilon: f64,
    ) -> Self {
        Self {
            cfg,
            velocity_vehicle,
            goal,
            phase: Phase::Nominal,
            since: 0.0,
            map: PocMap::default(),
            hold: goal,
            away: Vector2::zeros(),
            stable_since: None,
            progress: (0.0, f64::INFINITY, goal),
            progress_prev: None,
            detections: 0,
            yaw: 0.0,
            merge_m: epsilon,
            resumed: false,
            sense: None,
            last_poc: None,
            obstacles: Vec::new(),
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The map of points of collision.
    pub fn map(&self) -> &PocMap {
        &self.map
    }

    fn start_progress(&mut self, o: &Observed) {
        self.progress = (o.t, (o.pos - self.goal).norm(), o.pos);
        self.progress_prev = None;
    }

    /// The obstacles the map's points of collision describe (see [`crate::apf`]); rebuilt
    /// when a point of collision is added.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.since = t;
        self.stable_since = None;
    }

    /// A collision was detected at `o.t`, with the estimated point of collision `poc`.
    pub fn on_detection(&mut self, o: &Observed, poc: Option<Vector3<f64>>) {
        if matches!(self.phase, Phase::Land | Phase::Landed) {
            return;
        }
        self.detections += 1;
        if let Some(p) = poc {
            let i = self.map.add(p, self.merge_m);
            let pts: Vec<_> = self.map.points().iter().map(|p| p.xy()).collect();
            self.obstacles = apf::obstacles(&pts, self.cfg.join_m);
            self.last_poc = Some(self.map.points()[i]);
            let d = (o.pos - p).xy();
            self.away = d
                .try_normalize(1e-9)
                .unwrap_or_else(|| -o.vel.xy().try_normalize(1e-9).unwrap_or_default());
        } else {
            self.last_poc = None;
            self.away = -o.vel.xy().try_normalize(1e-9).unwrap_or_default();
        }
        self.hold = o.pos + Vector3::new(self.away.x, self.away.y, 0.0) * self.cfg.backoff_m;
        self.yaw = o.yaw;
        if self.detections > self.cfg.max_detections {
            self.enter(Phase::Land, o.t);
        } else if self.velocity_vehicle {
            self.enter(Phase::Retreat, o.t);
        } else {
            self.enter(Phase::Stabilize, o.t);
        }
    }

    /// The setpoint to fly now: `nominal` in the Nominal phase, an override otherwise. Returns
    /// `None` when the motors must stay off (landed).
    pub fn setpoint(&mut self, o: &Observed, nominal: &Setpoint) -> Option<Setpoint> {
        match self.phase {
            Phase::Nominal => Some(*nominal),
            Phase::Stabilize => Some(self.stabilize(o)),
            Phase::Retreat => Some(self.retreat(o)),
            Phase::Replan => Some(self.replan(o, nominal)),
            Phase::Land => self.land(o),
            Phase::Landed => None,
        }
    }

    /// Stabilize: hover at the hold point until level, still and clear of the obstacle.
    fn stabilize(&mut self, o: &Observed) -> Setpoint {
        let c = self.cfg;
        let t = o.t;
        // Brake where the vehicle is rather than fly back past the obstacle: the hold
        // point follows the vehicle horizontally (backed off from the point of
        // collision) until it has slowed down. Its height stays the one of the
        // collision: a vehicle knocked into a fall must climb back, not have its
        // setpoint fall with it.
        if o.vel.xy().norm() > 0.3 {
            let away = self.last_poc.map_or(self.away, |p| {
                (o.pos - p).xy().try_normalize(1e-9).unwrap_or(self.away)
            });
            let z = self.hold.z;
            self.hold = o.pos + Vector3::new(away.x, away.y, 0.0) * c.backoff_m;
            self.hold.z = z;
        }
        // Let go before moving on: stable is not enough while the vehicle is still
        // within `backoff_m` of the point of collision, where it may be pressed on
        // the obstacle, or rest a propeller on it (a level, still vehicle leaning on a
        // pole looks stable). The hold point lies `backoff_m` beyond it, so the
        // position loop keeps pulling it off until then.
        let clear = self
            .last_poc
            .is_none_or(|p| (o.pos - p).xy().norm() >= c.backoff_m);
        let stable = o.tilt < c.stable_tilt_rad
            && o.rate < c.stable_rate_radps
            && o.vel.z.abs() < c.stable_vz_mps
            && clear;
        if stable {
            let s = *self.stable_since.get_or_insert(t);
            if t - s >= c.stable_hold_s {
                self.start_progress(o);
                self.enter(Phase::Replan, t);
            }
        } else {
            self.stable_since = None;
        }
        if self.phase == Phase::Stabilize && t - self.since > c.stabilize_timeout_s {
            self.enter(Phase::Land, t);
        }
        hover(self.hold, self.yaw)
    }

    /// Retreat (velocity-command vehicles): fly away from the point of collision.
    fn retreat(&mut self, o: &Observed) -> Setpoint {
        let c = self.cfg;
        let t = o.t;
        if t - self.since >= c.retreat_s {
            self.start_progress(o);
            self.enter(Phase::Replan, t);
        }
        let v = Vector3::new(self.away.x, self.away.y, 0.0) * c.retreat_speed_mps;
        Setpoint {
            pos_world: o.pos + v * 0.2,
            vel_world: v,
            acc_world: Vector3::zeros(),
            yaw: self.yaw,
        }
    }

    /// Replan: the potential field round the known obstacles, back to Nominal once the line to
    /// the goal is clear.
    fn replan(&mut self, o: &Observed, nominal: &Setpoint) -> Setpoint {
        let c = self.cfg;
        let t = o.t;
        let x = o.pos.xy();
        let g = self.goal.xy();
        // Clear line to the goal: back to the mission.
        let Some(block) = apf::blocking(&x, &g, &self.obstacles, c.rho0_m) else {
            self.enter(Phase::Nominal, t);
            self.sense = None;
            self.resumed = true;
            return hover(o.pos, nominal.yaw);
        };
        // The way round: the shorter one, chosen once and kept until the line is clear
        // (at the middle of a wall both ways are alike, and a choice remade at every
        // step flips sides and oscillates).
        let sense = *self
            .sense
            .get_or_insert_with(|| apf::shorter_sense(&x, &g, &block).unwrap_or(1.0));
        // Eq. (7)-(11), with the attraction capped at the speed limit so that the
        // repulsion of a nearby obstacle always wins over a distant goal.
        let mut att = -c.xi * (x - g);
        if att.norm() > c.max_speed_mps {
            att *= c.max_speed_mps / att.norm();
        }
        let obstacles = &self.obstacles;
        let mut v = att + apf::repulsion(&x, obstacles, c.eta, c.rho0_m);
        // The local minimum of a goal behind an obstacle: turn around it. A simplification:
        // every obstacle in reach is turned in the one sense chosen for the blocking one
        // (points closer than `join_m` are one obstacle already).
        for ob in obstacles {
            let d = x - ob.nearest(&x);
            if d.norm() <= c.rho0_m
                && (g - x).dot(&d) < 0.0
                && let Some(tn) = apf::tangent(&x, ob, sense)
            {
                v += tn * c.tangential_gain * c.max_speed_mps;
            }
        }
        if v.norm() > c.max_speed_mps {
            v *= c.max_speed_mps / v.norm();
        }
        let vz = (self.goal.z - o.pos.z).clamp(-0.3, 0.3);
        let vel = Vector3::new(v.x, v.y, vz);
        // Stuck or out of time: land.
        // Stuck: over a window, neither closer to the goal nor anywhere else (moving
        // around an obstacle is progress; hovering in place is not), or over two
        // windows not closer and back where it was (oscillating).
        let dist = (o.pos - self.goal).norm();
        if t - self.progress.0 >= c.stuck_window_s {
            let p = c.stuck_progress_m;
            let (_, d1, p1) = self.progress;
            let hovering = d1 - dist < p && (o.pos - p1).norm() < p;
            let oscillating = self
                .progress_prev
                .is_some_and(|(d2, p2)| d2 - dist < p && (o.pos - p2).norm() < p);
            if hovering || oscillating {
                self.enter(Phase::Land, t);
            } else {
                self.progress_prev = Some((d1, p1));
                self.progress = (t, dist, o.pos);
            }
        }
        if t - self.since > c.replan_timeout_s {
            self.enter(Phase::Land, t);
        }
        if self.phase == Phase::Land {
            self.hold = o.pos;
        }
        Setpoint {
            pos_world: o.pos + vel * 0.2,
            vel_world: vel,
            acc_world: Vector3::zeros(),
            yaw: nominal.yaw,
        }
    }

    /// Land: descend at the hold point; `None` once on the ground.
    fn land(&mut self, o: &Observed) -> Option<Setpoint> {
        let c = self.cfg;
        let t = o.t;
        if o.pos.z < 0.05 && o.vel.z.abs() < 0.1 {
            self.enter(Phase::Landed, t);
            return None;
        }
        let z = (o.pos.z - c.land_speed_mps * 0.3).max(-0.1);
        Some(Setpoint {
            pos_world: Vector3::new(self.hold.x, self.hold.y, z),
            vel_world: Vector3::new(0.0, 0.0, -c.land_speed_mps),
            acc_world: Vector3::zeros(),
            yaw: self.yaw,
        })
    }

    /// True once after Replan hands back to the mission: the mission must restart on a
    /// straight line from the current position, not on its old path through the obstacle.
    pub fn take_resumed(&mut self) -> bool {
        std::mem::take(&mut self.resumed)
    }
}

/// Hover at `p` with heading `yaw`.
fn hover(p: Vector3<f64>, yaw: f64) -> Setpoint {
    Setpoint {
        pos_world: p,
        vel_world: Vector3::zeros(),
        acc_world: Vector3::zeros(),
        yaw,
    }
}

#[cfg(test)]
mod tests;
