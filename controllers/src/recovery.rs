//! The recovery supervisor over the mission's setpoint: Nominal -> Stabilize -> Replan ->
//! Nominal to the goal, or Land when the goal is out of reach. It edits the setpoint only; the
//! controllers below it never change (the Crazyflie supervisor pattern).
//!
//! - Stabilize: hover where the collision happened, backed off from the point of collision,
//!   until level and still (|roll|, |pitch| < `stable_tilt_rad`, |ω| < `stable_rate_radps`,
//!   |v_z| < `stable_vz_mps` held for `stable_hold_s`). The on-board attitude gains are scheduled
//!   on tilt meanwhile (see `OnboardStack`).
//! - Retreat (velocity-command vehicles, the paper's Tello): fly away from the point of
//!   collision at `retreat_speed_mps` for `retreat_s`.
//! - Replan: the artificial potential field of eq. (7)-(11) over the map of points of
//!   collision, saturated to `max_speed_mps`, with a tangential term when the goal lies behind a
//!   point of collision (the local minimum of a plain potential field). Back to Nominal on a
//!   straight line to the goal once that line clears every point by `rho0_m`.
//! - Land: descend at `land_speed_mps` and cut the motors on the ground, when stabilizing or
//!   replanning times out, the vehicle stops making progress, or it collides too often.

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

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
    /// Tangential term, as a fraction of the repulsion, when the goal lies behind a point.
    pub tangential_gain: f64,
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

/// Eq. (7)-(11): the velocity command `τ(x) = -∇U = F_att + Σ F_rep` at `x`, with
/// `F_att = -ξ (x - x_goal)` and, for each point `o` within ρ0,
/// `F_rep = η (1/ρ - 1/ρ0) (1/ρ²) ∇ρ`, `∇ρ = (x - o) / ρ`. Horizontal (obstacles are vertical).
pub fn apf_velocity(
    x: &Vector2<f64>,
    goal: &Vector2<f64>,
    pocs: &[Vector2<f64>],
    xi: f64,
    eta: f64,
    rho0: f64,
) -> Vector2<f64> {
    -xi * (x - goal) + apf_repulsion(x, pocs, eta, rho0)
}

/// Eq. (9)-(11): the sum of the repulsive terms of the points within ρ0 of `x`.
pub fn apf_repulsion(x: &Vector2<f64>, pocs: &[Vector2<f64>], eta: f64, rho0: f64) -> Vector2<f64> {
    let mut f = Vector2::zeros();
    for o in pocs {
        let d = x - o;
        let rho = d.norm();
        if rho > 1e-9 && rho <= rho0 {
            f += eta * (1.0 / rho - 1.0 / rho0) / (rho * rho) * (d / rho);
        }
    }
    f
}

/// The potential whose negative gradient is [`apf_velocity`].
pub fn apf_potential(
    x: &Vector2<f64>,
    goal: &Vector2<f64>,
    pocs: &[Vector2<f64>],
    xi: f64,
    eta: f64,
    rho0: f64,
) -> f64 {
    let mut u = 0.5 * xi * (x - goal).norm_squared();
    for o in pocs {
        let rho = (x - o).norm();
        if rho <= rho0 {
            u += 0.5 * eta * (1.0 / rho - 1.0 / rho0).powi(2);
        }
    }
    u
}

/// Distance from point `p` to the segment `a`-`b`.
fn segment_distance(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * s - p).norm()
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
    progress: (f64, f64),
    progress_pos: Vector3<f64>,
    detections: usize,
    yaw: f64,
    merge_m: f64,
    resumed: bool,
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
            progress: (0.0, f64::INFINITY),
            progress_pos: goal,
            detections: 0,
            yaw: 0.0,
            merge_m: epsilon,
            resumed: false,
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
            self.map.add(p, self.merge_m);
            let d = (o.pos - p).xy();
            self.away = d
                .try_normalize(1e-9)
                .unwrap_or_else(|| -o.vel.xy().try_normalize(1e-9).unwrap_or_default());
        } else {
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
        let c = self.cfg;
        let t = o.t;
        let hover = |p: Vector3<f64>, yaw: f64| Setpoint {
            pos_world: p,
            vel_world: Vector3::zeros(),
            acc_world: Vector3::zeros(),
            yaw,
        };
        match self.phase {
            Phase::Nominal => Some(*nominal),
            Phase::Stabilize => {
                // Brake where the vehicle is rather than fly back past the obstacle: the hold
                // point follows the vehicle (backed off from the point of collision) until it
                // has slowed down.
                if o.vel.xy().norm() > 0.3 {
                    let away = self.map.points().last().map_or(self.away, |p| {
                        (o.pos - p).xy().try_normalize(1e-9).unwrap_or(self.away)
                    });
                    self.hold = o.pos + Vector3::new(away.x, away.y, 0.0) * c.backoff_m;
                }
                let stable = o.tilt < c.stable_tilt_rad
                    && o.rate < c.stable_rate_radps
                    && o.vel.z.abs() < c.stable_vz_mps;
                if stable {
                    let s = *self.stable_since.get_or_insert(t);
                    if t - s >= c.stable_hold_s {
                        self.progress = (t, (o.pos - self.goal).norm());
                        self.progress_pos = o.pos;
                        self.enter(Phase::Replan, t);
                    }
                } else {
                    self.stable_since = None;
                }
                if self.phase == Phase::Stabilize && t - self.since > c.stabilize_timeout_s {
                    self.enter(Phase::Land, t);
                }
                Some(hover(self.hold, self.yaw))
            }
            Phase::Retreat => {
                if t - self.since >= c.retreat_s {
                    self.progress = (t, (o.pos - self.goal).norm());
                    self.progress_pos = o.pos;
                    self.enter(Phase::Replan, t);
                }
                let v = Vector3::new(self.away.x, self.away.y, 0.0) * c.retreat_speed_mps;
                Some(Setpoint {
                    pos_world: o.pos + v * 0.2,
                    vel_world: v,
                    acc_world: Vector3::zeros(),
                    yaw: self.yaw,
                })
            }
            Phase::Replan => {
                let x = o.pos.xy();
                let g = self.goal.xy();
                let pocs: Vec<Vector2<f64>> = self.map.points().iter().map(|p| p.xy()).collect();
                // Clear line to the goal: back to the mission.
                if pocs.iter().all(|p| segment_distance(p, &x, &g) > c.rho0_m) {
                    self.enter(Phase::Nominal, t);
                    self.resumed = true;
                    return Some(hover(o.pos, nominal.yaw));
                }
                // Eq. (7)-(11), with the attraction capped at the speed limit so that the
                // repulsion of a nearby point always wins over a distant goal.
                let mut att = -c.xi * (x - g);
                if att.norm() > c.max_speed_mps {
                    att *= c.max_speed_mps / att.norm();
                }
                let mut v = att + apf_repulsion(&x, &pocs, c.eta, c.rho0_m);
                // The local minimum of a goal straight behind a point: turn around it.
                for p in &pocs {
                    let d = x - p;
                    let rho = d.norm();
                    if rho <= c.rho0_m && rho > 1e-9 && (g - x).dot(&d) < 0.0 {
                        let n = d / rho;
                        let mut tangent = Vector2::new(-n.y, n.x);
                        if tangent.dot(&(g - x)) < 0.0 {
                            tangent = -tangent;
                        }
                        v += tangent * c.tangential_gain * c.max_speed_mps;
                    }
                }
                if v.norm() > c.max_speed_mps {
                    v *= c.max_speed_mps / v.norm();
                }
                let vz = (self.goal.z - o.pos.z).clamp(-0.3, 0.3);
                let vel = Vector3::new(v.x, v.y, vz);
                // Stuck or out of time: land.
                // Stuck: over a window, neither closer to the goal nor anywhere else (moving
                // around an obstacle is progress; hovering or oscillating in place is not).
                let dist = (o.pos - self.goal).norm();
                if t - self.progress.0 >= c.stuck_window_s {
                    let moved = (o.pos - self.progress_pos).norm();
                    if self.progress.1 - dist < c.stuck_progress_m && moved < c.stuck_progress_m {
                        self.enter(Phase::Land, t);
                    } else {
                        self.progress = (t, dist);
                        self.progress_pos = o.pos;
                    }
                }
                if t - self.since > c.replan_timeout_s {
                    self.enter(Phase::Land, t);
                }
                if self.phase == Phase::Land {
                    self.hold = o.pos;
                }
                Some(Setpoint {
                    pos_world: o.pos + vel * 0.2,
                    vel_world: vel,
                    acc_world: Vector3::zeros(),
                    yaw: nominal.yaw,
                })
            }
            Phase::Land => {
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
            Phase::Landed => None,
        }
    }

    /// True once after Replan hands back to the mission: the mission must restart on a
    /// straight line from the current position, not on its old path through the obstacle.
    pub fn take_resumed(&mut self) -> bool {
        std::mem::take(&mut self.resumed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> RecoveryConfig {
        RecoveryConfig {
            stable_tilt_rad: 0.2,
            stable_rate_radps: 1.0,
            stable_vz_mps: 0.3,
            stable_hold_s: 0.2,
            stabilize_timeout_s: 3.0,
            backoff_m: 0.1,
            retreat_speed_mps: 0.3,
            retreat_s: 3.0,
            xi: 1.0,
            eta: 0.02,
            rho0_m: 0.4,
            tangential_gain: 0.5,
            max_speed_mps: 0.5,
            stuck_window_s: 2.0,
            stuck_progress_m: 0.1,
            replan_timeout_s: 15.0,
            land_speed_mps: 0.3,
            max_detections: 3,
        }
    }

    #[test]
    fn apf_gradient_matches_finite_differences() {
        let goal = Vector2::new(3.0, 0.5);
        let pocs = [Vector2::new(1.0, 0.0), Vector2::new(1.2, 0.3)];
        for x in [
            Vector2::new(0.8, 0.1),
            Vector2::new(1.1, -0.2),
            Vector2::new(0.2, 0.9),
        ] {
            let v = apf_velocity(&x, &goal, &pocs, 1.0, 0.02, 0.4);
            let h = 1e-6;
            let u = |p: Vector2<f64>| apf_potential(&p, &goal, &pocs, 1.0, 0.02, 0.4);
            let grad = Vector2::new(
                (u(x + Vector2::new(h, 0.0)) - u(x - Vector2::new(h, 0.0))) / (2.0 * h),
                (u(x + Vector2::new(0.0, h)) - u(x - Vector2::new(0.0, h))) / (2.0 * h),
            );
            assert!(
                (v + grad).norm() < 1e-5 * (1.0 + v.norm()),
                "at {x:?}: {v:?} vs -{grad:?}"
            );
        }
    }

    fn obs(t: f64, pos: [f64; 3], tilt: f64) -> Observed {
        Observed {
            t,
            pos: Vector3::from(pos),
            vel: Vector3::zeros(),
            tilt,
            rate: 0.0,
            yaw: 0.0,
        }
    }

    /// A detection at time `t` while at (1.9, 0, 1) next to a pole at x = 2.
    fn hit_pole(s: &mut Supervisor, t: f64, tilt: f64) {
        s.on_detection(
            &obs(t, [1.9, 0.0, 1.0], tilt),
            Some(Vector3::new(2.0, 0.0, 1.0)),
        );
    }

    fn nominal() -> Setpoint {
        Setpoint {
            pos_world: Vector3::new(9.0, 9.0, 9.0),
            vel_world: Vector3::zeros(),
            acc_world: Vector3::zeros(),
            yaw: 0.0,
        }
    }

    #[test]
    fn nominal_stabilize_replan_nominal() {
        let goal = Vector3::new(3.0, 0.0, 1.0);
        let mut s = Supervisor::new(cfg(), goal, false, 0.07);
        assert_eq!(
            s.setpoint(&obs(0.0, [0.0, 0.0, 1.0], 0.0), &nominal()),
            Some(nominal())
        );
        // Collision with a pole ahead at x = 2.
        s.on_detection(
            &obs(1.0, [1.93, 0.0, 1.0], 0.3),
            Some(Vector3::new(2.0, 0.0, 1.0)),
        );
        assert_eq!(s.phase(), Phase::Stabilize);
        let sp = s
            .setpoint(&obs(1.0, [1.93, 0.0, 1.0], 0.5), &nominal())
            .unwrap();
        assert!(
            (sp.pos_world.x - 1.83).abs() < 1e-9,
            "backed off from the POC: {sp:?}"
        );
        // Tilted: stays. Level for 0.2 s: replan.
        s.setpoint(&obs(1.5, [1.85, 0.0, 0.9], 0.3), &nominal());
        assert_eq!(s.phase(), Phase::Stabilize);
        s.setpoint(&obs(1.6, [1.85, 0.0, 0.9], 0.05), &nominal());
        s.setpoint(&obs(1.85, [1.85, 0.0, 0.9], 0.05), &nominal());
        assert_eq!(s.phase(), Phase::Replan);
        // Goal straight behind the POC: the field turns the vehicle sideways.
        let sp = s
            .setpoint(&obs(1.9, [1.8, 0.0, 0.9], 0.0), &nominal())
            .unwrap();
        assert!(
            sp.vel_world.y.abs() > 0.05,
            "tangential escape from the local minimum: {sp:?}"
        );
        assert!(sp.vel_world.xy().norm() <= 0.5 + 1e-9);
        // Once beside the pole with a clear line to the goal: nominal again.
        s.setpoint(&obs(3.0, [2.0, 0.6, 1.0], 0.0), &nominal());
        assert_eq!(s.phase(), Phase::Nominal);
        assert!(s.take_resumed() && !s.take_resumed());
    }

    #[test]
    fn stabilize_timeout_and_repeated_collisions_land() {
        let goal = Vector3::new(3.0, 0.0, 1.0);
        let mut s = Supervisor::new(cfg(), goal, false, 0.07);
        hit_pole(&mut s, 1.0, 0.3);
        s.setpoint(&obs(4.5, [1.9, 0.0, 1.0], 1.0), &nominal());
        assert_eq!(s.phase(), Phase::Land);
        // Landing descends, then cuts the motors on the ground.
        let sp = s
            .setpoint(&obs(4.6, [1.9, 0.0, 0.5], 0.0), &nominal())
            .unwrap();
        assert!(sp.pos_world.z < 0.5 && sp.vel_world.z < 0.0);
        assert_eq!(
            s.setpoint(&obs(6.0, [1.9, 0.0, 0.02], 0.0), &nominal()),
            None
        );
        assert_eq!(s.phase(), Phase::Landed);

        let mut s = Supervisor::new(cfg(), goal, false, 0.07);
        for k in 0..4 {
            hit_pole(&mut s, k as f64, 0.0);
        }
        assert_eq!(s.phase(), Phase::Land);
    }

    #[test]
    fn replanning_too_long_lands() {
        let goal = Vector3::new(3.0, 0.0, 1.0);
        let mut s = Supervisor::new(cfg(), goal, false, 0.07);
        hit_pole(&mut s, 1.0, 0.0);
        s.setpoint(&obs(1.1, [1.9, 0.0, 1.0], 0.0), &nominal());
        s.setpoint(&obs(1.35, [1.9, 0.0, 1.0], 0.0), &nominal());
        assert_eq!(s.phase(), Phase::Replan);
        // Circling the pole (moving, so not stuck) without ever clearing the line to the goal.
        let mut t = 1.4;
        while t < 18.0 && s.phase() == Phase::Replan {
            let a = t;
            s.setpoint(
                &obs(t, [2.0 - 0.3 * a.cos(), 0.3 * a.sin(), 1.0], 0.0),
                &nominal(),
            );
            t += 0.1;
        }
        assert_eq!(s.phase(), Phase::Land);
        assert!(
            t > 1.35 + 15.0 - 0.2,
            "landed at {t} s, before the replan timeout"
        );
    }

    #[test]
    fn velocity_vehicles_retreat_then_replan_and_stuck_lands() {
        let goal = Vector3::new(0.0, 1.0, 1.0);
        let mut s = Supervisor::new(cfg(), goal, true, 0.08);
        s.on_detection(
            &obs(15.0, [0.0, -0.1, 1.0], 0.0),
            Some(Vector3::new(0.0, -0.02, 1.0)),
        );
        assert_eq!(s.phase(), Phase::Retreat);
        let sp = s
            .setpoint(&obs(15.1, [0.0, -0.1, 1.0], 0.0), &nominal())
            .unwrap();
        assert!(sp.vel_world.y < -0.29, "away from the wall: {sp:?}");
        s.setpoint(&obs(18.1, [0.0, -0.9, 1.0], 0.0), &nominal());
        assert_eq!(s.phase(), Phase::Replan);
        // No progress for the stuck window: land.
        for k in 0..50 {
            s.setpoint(
                &obs(18.1 + 0.1 * k as f64, [0.0, -0.3, 1.0], 0.0),
                &nominal(),
            );
        }
        assert_eq!(s.phase(), Phase::Land);
    }
}
