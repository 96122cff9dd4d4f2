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
/// |v_z| < 0.3 m/s), held this long, in the air: a vehicle at rest on the ground meets every
/// gate without having recovered anything, so a step with a part on the ground is not stable
/// (a touch of the ground on the way, a bounce, is no failure: stability held in the air later
/// counts).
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
    /// Update after a step; `on_ground` says whether a part touches the ground.
    pub fn update(&mut self, s: &TrueState, contacts: &[ContactRecord], on_ground: bool) {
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
        let stable = !on_ground && s.omega_body.norm() < 1.0 && s.vel_world.z.abs() < 0.3 && {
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

#[cfg(test)]
mod tests {
    use super::*;
    use fcr_sim::vehicle::PartKind;
    use nalgebra::UnitQuaternion;

    /// A level, still vehicle at height `z` at time `t`.
    fn still(t: f64, z: f64) -> TrueState {
        TrueState {
            t,
            pos_world: Vector3::new(0.0, 0.0, z),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::identity(),
            omega_body: Vector3::zeros(),
            accel_world: Vector3::zeros(),
            alpha_body: Vector3::zeros(),
        }
    }

    /// A pole touch at 1 s.
    fn touch() -> ContactRecord {
        ContactRecord {
            obstacle: 1,
            part: PartKind::Rotor(0),
            t_start: 1.0,
            t_end: Some(1.02),
            point: [0.1, 0.0, 1.0],
            normal: [-1.0, 0.0, 0.0],
            speed: 1.0,
            normal_speed: 1.0,
            peak_force: 1.0,
            impulse: 0.01,
            max_penetration: 0.001,
        }
    }

    /// Steps of 1 ms from 1 s to 3 s, the vehicle level and still at `z`, on the ground at the
    /// times `on_ground` says.
    fn track(z: f64, on_ground: impl Fn(f64) -> bool) -> RecoveryTracker {
        let contacts = [touch()];
        let mut r = RecoveryTracker::default();
        for k in 1000..3000 {
            let t = k as f64 * 1e-3;
            r.update(&still(t, z), &contacts, on_ground(t));
        }
        r
    }

    #[test]
    fn lying_still_on_the_ground_is_not_a_recovery() {
        // Level, at rest and on the ground from the touch on: every gate but the air holds.
        let ground = track(0.01, |_| true);
        assert_eq!(ground.time_to_stable, None);
        assert!((ground.altitude_lost - 0.0).abs() < 1e-12);
        // The same state in the air is stable once the 0.05 s after the touch and the hold
        // are over.
        let air = track(1.0, |_| false);
        let t = air.time_to_stable.expect("stable in the air");
        assert!((t - 0.05).abs() < 2e-3, "time to stable {t}");
        // A ground touch that ends restarts the hold; stability in the air after it counts.
        let bounce = track(1.0, |t| (1.1..1.3).contains(&t));
        let t = bounce
            .time_to_stable
            .expect("stable in the air after the bounce");
        assert!((t - 0.3).abs() < 2e-3, "time to stable {t}");
    }
}
