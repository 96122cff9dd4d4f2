//! The monitor that decides crashes and goal arrival from the true state, and the recovery
//! tracker after the first collision (see the parent module).

use fcr_sim::contact::ContactRecord;
use fcr_sim::params::CrashParams;
use fcr_sim::world::TrueState;
use nalgebra::Vector3;

/// Speed, angular rate or position beyond which a run is declared diverged.
pub const DIVERGED_SPEED: f64 = 100.0;
const DIVERGED_RATE: f64 = 500.0;
/// Twice the extent a scenario may give (`MAX_EXTENT_M`): beyond, rapier's f32 positions are
/// too coarse for the flight to mean anything.
const DIVERGED_POSITION: f64 = 2.0 * crate::config::MAX_EXTENT_M;
/// How long a vehicle may lie tilted on the ground before it counts as tipped over (s).
const TIPPED_HOLD_S: f64 = 0.2;

/// Watches the true state for crashes and goal arrival.
#[derive(Debug, Clone)]
pub struct Monitor {
    crash_params: CrashParams,
    goal: Vector3<f64>,
    tolerance: f64,
    hold: f64,
    in_goal_since: Option<f64>,
    /// Time the goal was reached (start of the successful hold).
    pub reached_at: Option<f64>,
    inverted_since: Option<f64>,
    tipped_since: Option<f64>,
    /// Crash reason and time.
    pub crash: Option<(String, f64)>,
    contacts_seen: usize,
    min_cos_tilt: f64,
    cos_ground_tilt: f64,
}

impl Monitor {
    /// A monitor for the goal, its tolerance and hold time.
    pub fn new(crash_params: CrashParams, goal: Vector3<f64>, tolerance: f64, hold: f64) -> Self {
        Self {
            crash_params,
            goal,
            tolerance,
            hold,
            in_goal_since: None,
            reached_at: None,
            inverted_since: None,
            tipped_since: None,
            crash: None,
            contacts_seen: 0,
            min_cos_tilt: 1.0,
            cos_ground_tilt: crash_params.ground_tilt_deg.to_radians().cos(),
        }
    }

    /// Largest tilt seen (rad).
    pub fn max_tilt(&self) -> f64 {
        self.min_cos_tilt.acos()
    }

    /// Update after a step ending at `s.t`; `on_ground` says whether a part touches the ground.
    pub fn update(&mut self, s: &TrueState, contacts: &[ContactRecord], on_ground: bool) {
        if self.crash.is_some() {
            return;
        }
        let t = s.t;
        // Three fixed-size checks (a chained iterator over the nine numbers was a fold of its
        // own in the step's profile).
        let finite = [s.pos_world, s.vel_world, s.omega_body]
            .iter()
            .all(|v| v.x.is_finite() && v.y.is_finite() && v.z.is_finite());
        if !finite {
            self.crash = Some(("diverged: non-finite state".into(), t));
            return;
        }
        if s.vel_world.norm() > DIVERGED_SPEED
            || s.omega_body.norm() > DIVERGED_RATE
            || s.pos_world.norm() > DIVERGED_POSITION
        {
            self.crash = Some((
                format!(
                    "diverged: speed {:.1} m/s, rate {:.1} rad/s at ({:.2}, {:.2}, {:.2}) m",
                    s.vel_world.norm(),
                    s.omega_body.norm(),
                    s.pos_world.x,
                    s.pos_world.y,
                    s.pos_world.z
                ),
                t,
            ));
            return;
        }
        for rec in &contacts[self.contacts_seen..] {
            if rec.obstacle == 0 && rec.normal_speed > self.crash_params.ground_speed_mps {
                self.crash = Some((
                    format!(
                        "ground impact at {:.2} m/s (limit {:.2} m/s)",
                        rec.normal_speed, self.crash_params.ground_speed_mps
                    ),
                    rec.t_start,
                ));
                return;
            }
        }
        self.contacts_seen = contacts.len();
        let z_body = s.q_world_body * Vector3::z();
        // Compare cosines: no acos on the hot path.
        let cos_tilt = z_body.z.clamp(-1.0, 1.0);
        self.min_cos_tilt = self.min_cos_tilt.min(cos_tilt);
        if cos_tilt < 0.0 {
            let since = *self.inverted_since.get_or_insert(t);
            if t - since >= self.crash_params.inverted_hold_s {
                self.crash = Some((format!("inverted for {:.2} s", t - since), t));
                return;
            }
        } else {
            self.inverted_since = None;
        }
        if on_ground && cos_tilt < self.cos_ground_tilt {
            let since = *self.tipped_since.get_or_insert(t);
            if t - since >= TIPPED_HOLD_S {
                self.crash = Some((
                    format!(
                        "tipped over on the ground ({:.0} deg)",
                        cos_tilt.acos().to_degrees()
                    ),
                    t,
                ));
                return;
            }
        } else {
            self.tipped_since = None;
        }
        if self.reached_at.is_none() {
            if (s.pos_world - self.goal).norm() <= self.tolerance {
                let since = *self.in_goal_since.get_or_insert(t);
                if t - since >= self.hold {
                    self.reached_at = Some(since);
                }
            } else {
                self.in_goal_since = None;
            }
        }
    }
}

/// Stability gates after a collision (DESIGN: |roll|, |pitch| < 0.2 rad, |ω| < 1 rad/s,
/// |v_z| < 0.3 m/s), held this long.
const STABLE_HOLD_S: f64 = 0.2;
/// A collision counts as recovered when stable within this time (s).
pub const RECOVERY_LIMIT_S: f64 = 3.0;

/// Recovery after the first obstacle collision, from the true state.
#[derive(Debug, Clone, Default)]
pub struct RecoveryTracker {
    first: Option<(f64, f64)>,
    min_z: f64,
    stable_since: Option<f64>,
    /// Time from the first touch to stable (s).
    pub time_to_stable: Option<f64>,
    /// Height lost between the first touch and stable (or the end) (m).
    pub altitude_lost: f64,
}

impl RecoveryTracker {
    /// Update after a step.
    pub fn update(&mut self, s: &TrueState, contacts: &[ContactRecord]) {
        if self.first.is_none() {
            if let Some(c) = contacts.iter().find(|c| c.obstacle != 0) {
                self.first = Some((c.t_start, s.pos_world.z));
                self.min_z = s.pos_world.z;
            } else {
                return;
            }
        }
        let (t0, z0) = self.first.unwrap();
        if self.time_to_stable.is_some() {
            return;
        }
        self.min_z = self.min_z.min(s.pos_world.z);
        self.altitude_lost = (z0 - self.min_z).max(0.0);
        // The rates and the climb first: the angles take three inverse trigonometric calls.
        let stable = s.omega_body.norm() < 1.0 && s.vel_world.z.abs() < 0.3 && {
            let (roll, pitch, _) = s.q_world_body.euler_angles();
            roll.abs() < 0.2 && pitch.abs() < 0.2
        };
        if stable && s.t > t0 + 0.05 {
            let since = *self.stable_since.get_or_insert(s.t);
            if s.t - since >= STABLE_HOLD_S {
                self.time_to_stable = Some(since - t0);
            }
        } else {
            self.stable_since = None;
        }
    }

    /// Whether there was a collision.
    pub fn collided(&self) -> bool {
        self.first.is_some()
    }
}
