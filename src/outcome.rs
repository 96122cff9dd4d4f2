//! What a run produced (`fcr run --json`), and the monitor that decides crashes and goal
//! arrival from the true state (`monitor.rs`, with the recovery tracker).

use fcr_sim::contact::ContactRecord;
use fcr_sim::world::TrueState;
use nalgebra::Vector3;
use serde::Serialize;

mod angles;
mod monitor;
pub use monitor::{DIVERGED_SPEED, Monitor, RECOVERY_LIMIT_S, RecoveryTracker};

/// One collision of the vehicle with an obstacle (the ground is not an obstacle here).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Collision {
    /// Time of the first real touch (s).
    pub t: f64,
    /// Obstacle name.
    pub obstacle: String,
    /// Vehicle part that touched (`body`, `rotorN`, `guardN`).
    pub part: String,
    /// Speed of the center of mass at the touch (m/s).
    pub speed: f64,
    /// Approach speed of the touching point along the contact normal (m/s).
    pub normal_speed: f64,
    /// Contact point at first touch (m, world).
    pub point: [f64; 3],
    /// Obstacle surface normal at the touch, pointing at the vehicle (world).
    pub normal: [f64; 3],
    /// Peak normal force (N).
    pub peak_force_n: f64,
    /// Normal impulse (N s).
    pub impulse_ns: f64,
    /// Contact duration (s); null if the run ended during the contact.
    pub duration_s: Option<f64>,
    /// Deepest penetration into the compliant layer (m).
    pub max_penetration_m: f64,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// Scenario name.
    pub scenario: String,
    /// Vehicle name.
    pub vehicle: String,
    /// Seed of the run.
    pub seed: u64,
    /// No crash.
    pub survived: bool,
    /// The goal was reached and held.
    pub reached_goal: bool,
    /// First arrival within the goal tolerance of the hold that counted (s).
    pub time_to_goal_s: Option<f64>,
    /// Simulated time of the run (s).
    pub flight_time_s: f64,
    /// Why the flight counts as a crash, or null.
    pub crash_reason: Option<String>,
    /// When it crashed (s), or null.
    pub crash_time_s: Option<f64>,
    /// When the user interrupted the run (Ctrl-C), or null: the outcome covers the flight up
    /// to then.
    pub interrupted_at_s: Option<f64>,
    /// Collisions with obstacles, in order.
    pub collisions: Vec<Collision>,
    /// Number of distinct ground contacts.
    pub ground_contacts: usize,
    /// Final position (m, world).
    pub final_position_m: [f64; 3],
    /// Largest tilt from level during the run (degrees).
    pub max_tilt_deg: f64,
    /// Physics steps simulated.
    pub steps: u64,
    /// The ground computer's collision detector (`none` when off).
    pub detector: String,
    /// Its detections.
    pub detections: Vec<DetectionOutcome>,
    /// Detections with no obstacle collision in the 0.3 s before them.
    pub false_positives: usize,
    /// False positives per minute of flight.
    pub false_positives_per_min: f64,
    /// Distance between the estimated and the true point of the first detected collision (m).
    pub poc_error_m: Option<f64>,
    /// After the first collision, stable within 3 s (null without a collision).
    pub recovered: Option<bool>,
    /// Time from the first touch to stable (s).
    pub time_to_stable_s: Option<f64>,
    /// Height lost between the first touch and stable (m).
    pub altitude_lost_m: Option<f64>,
    /// Collision events with the same obstacle after the first.
    pub repeat_collisions: usize,
    /// Obstacle contacts that lasted [`LONG_CONTACT_S`] or more with no detection within that
    /// time of their start: a vehicle pressed on an obstacle that nothing noticed.
    pub long_contacts_undetected: usize,
    /// The recovery supervisor's phase at the end (`nominal`, ..., `landed`).
    pub final_phase: String,
    /// The flight factors of the paper's Table I for the first collision (null without one).
    pub table_i: Option<TableI>,
    /// Rotors broken by a strike or failed by the scenario, in order (omitted when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rotors_broken: Vec<BrokenRotor>,
    /// The on-board rotor fault detection: the declaration pending or confirmed at the end
    /// (omitted when there is none; withdrawn declarations are counted apart).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault: Option<FaultOutcome>,
    /// Fault declarations withdrawn before they were confirmed (omitted when none).
    #[serde(skip_serializing_if = "is_zero")]
    pub faults_withdrawn: usize,
    /// Of those, the ones that named a rotor not broken when it was declared (omitted when
    /// none): false faults, taken back.
    #[serde(skip_serializing_if = "is_zero")]
    pub false_faults_withdrawn: usize,
    /// Normal speed of the first ground touch after the first break (m/s; omitted without a
    /// break or a touch).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub landing_speed_mps: Option<f64>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// A rotor that lost its thrust for good.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BrokenRotor {
    /// Rotor number, 1-4 in the vehicle file's order.
    pub rotor: usize,
    /// When (s).
    pub t_s: f64,
    /// `strike` (its propeller broke on an obstacle) or `failure` (the scenario's).
    pub cause: &'static str,
    /// The strike's normal speed at the contact point (m/s; strikes only).
    pub normal_speed_mps: Option<f64>,
    /// The obstacle struck, by name (`ground` for the ground; strikes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub obstacle: Option<String>,
    /// Whether the strike was on the ground (a landing or a crash, not the impact).
    #[serde(skip)]
    pub on_ground: bool,
    /// Fraction of its thrust it delivers from then on.
    pub thrust_fraction: f64,
    /// Height of the center of mass when it broke (m).
    pub height_m: f64,
    /// Vertical velocity then (m/s, up positive).
    pub vz_mps: f64,
    /// How long after the break the vehicle stayed on obstacles other than the ground (s): the
    /// contacts under way then, and each that began within the contact record's hold
    /// (`fcr_sim::contact::END_HOLD_S`) of the last one's end; to the end of the run where one
    /// lasts that long. 0 where none was under way. The fault detector's residual holds the
    /// contact's torque that long.
    pub contact_after_s: f64,
    /// Other propellers that touched an obstacle other than the ground within
    /// [`OTHERS_STRUCK_WITHIN_S`] of the break (before or after). A struck propeller stays more
    /// than 70 % short of its thrust for tens of milliseconds while its motor spins it back up
    /// (the vehicle file's `[controller.fault]`): two rotors short at once, which the fault
    /// detector's roll and pitch residual alone cannot tell from one gone.
    pub others_struck: usize,
    /// The true state when the vehicle left the obstacles after the break (`contact_after_s`
    /// after it; at the break where none was under way), for the first break of a run only;
    /// null where it was still on one [`crate::reach::FREE_RECORD_S`] after.
    pub free: Option<crate::reach::FreeState>,
    /// From `free`, how softly a tilt loop on the rotors left could still have landed, beside
    /// the crash speed: whether a landing under it was within reach. Null without `free`,
    /// where another propeller had broken by then (the estimate is for one lost), and for a
    /// break on the ground.
    pub reach: Option<crate::reach::Reach>,
}

/// How near the break, before or after it, another propeller's touch counts in
/// [`BrokenRotor::others_struck`] (s): the fault detector's 100 ms goal.
pub const OTHERS_STRUCK_WITHIN_S: f64 = 0.1;

/// A rotor the on-board fault detector declared faulty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultOutcome {
    /// Rotor named, 1-4.
    pub rotor: usize,
    /// When, on the flight computer (s).
    pub t_s: f64,
    /// Fraction of its signature found missing (at hover, of its thrust;
    /// `controllers/src/fault.rs`).
    pub loss: f64,
    /// Whether that rotor is one that broke (false: a false fault).
    pub correct: bool,
    /// From the named rotor's break to the detection (s; null for a false fault).
    pub latency_s: Option<f64>,
    /// When the fault held long enough to be confirmed (s; null: the run ended first).
    pub confirmed_s: Option<f64>,
    /// When the flight computer's response began: at the confirmation, whatever the attitude
    /// (s; null: not yet, or `respond = false`).
    pub response_s: Option<f64>,
    /// Height of the center of mass when the response began (m; null without a response).
    pub response_height_m: Option<f64>,
    /// Vertical velocity then (m/s, up positive).
    pub response_vz_mps: Option<f64>,
    /// Tilt of the body z axis from the vertical then (degrees).
    pub response_tilt_deg: Option<f64>,
    /// Body yaw rate then (rad/s).
    pub response_yaw_rate_radps: Option<f64>,
}

/// The flight factors of the paper's Table I: during the crash (the 0.3 s after the first
/// touch) the peak |linear acceleration| and |angular rate| per body axis from the IMU
/// telemetry, and the largest |angle| per axis (roll, pitch, yaw change since the touch); and
/// the peak |angular rate| and largest |angle| per axis during the response (the 3 s after the
/// crash window).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct TableI {
    /// Peak |a| per body axis during the crash (m/s²).
    pub crash_linear_acc: [f64; 3],
    /// Peak |ω| per body axis during the crash (rad/s).
    pub crash_angular_rate: [f64; 3],
    /// Peak |ω| per body axis during the response (rad/s).
    pub response_angular_rate: [f64; 3],
    /// Largest |roll|, |pitch|, |yaw change| during the crash (rad).
    pub crash_max_angle: [f64; 3],
    /// Largest |roll|, |pitch|, |yaw change| during the response (rad).
    pub response_max_angle: [f64; 3],
}

/// Length of the crash window after the first touch (s).
pub const CRASH_WINDOW_S: f64 = 0.3;
/// Length of the response window after the crash window (s).
pub const RESPONSE_WINDOW_S: f64 = 3.0;

/// Accumulates the Table I factors of the first obstacle collision.
#[derive(Debug, Clone, Default)]
pub struct TableITracker {
    /// The first touch's time and the yaw then: (cos, sin, angle).
    start: Option<(f64, (f64, f64, f64))>,
    f: TableI,
    crash_angles: angles::AngleMaxima,
    response_angles: angles::AngleMaxima,
}

impl TableITracker {
    /// Update with the true state and the telemetry samples received in this tick.
    pub fn update(
        &mut self,
        s: &TrueState,
        contacts: &[ContactRecord],
        telemetry: &[fcr_sim::sensors::ImuReading],
    ) {
        if self.start.is_none() {
            let Some(c) = contacts.iter().find(|c| c.obstacle != 0) else {
                return;
            };
            let (_, _, yaw) = s.q_world_body.euler_angles();
            self.start = Some((c.t_start, (yaw.cos(), yaw.sin(), yaw)));
        }
        let (t0, yaw0) = self.start.unwrap();
        let dt = s.t - t0;
        if dt > CRASH_WINDOW_S + RESPONSE_WINDOW_S {
            return;
        }
        let max3 = |a: &mut [f64; 3], b: [f64; 3]| {
            for i in 0..3 {
                a[i] = a[i].max(b[i]);
            }
        };
        if dt <= CRASH_WINDOW_S {
            self.crash_angles.update(&s.q_world_body, yaw0);
            for r in telemetry {
                let (acc, gyro) = (&r.accel_body, &r.gyro_body);
                // Specific force minus the 1 g of level flight on z: the linear acceleration felt.
                max3(
                    &mut self.f.crash_linear_acc,
                    [acc.x.abs(), acc.y.abs(), (acc.z - crate::outcome::G).abs()],
                );
                max3(
                    &mut self.f.crash_angular_rate,
                    [gyro.x.abs(), gyro.y.abs(), gyro.z.abs()],
                );
            }
        } else {
            self.response_angles.update(&s.q_world_body, yaw0);
            for r in telemetry {
                let g = &r.gyro_body;
                max3(
                    &mut self.f.response_angular_rate,
                    [g.x.abs(), g.y.abs(), g.z.abs()],
                );
            }
        }
    }

    /// The factors, if there was a collision.
    pub fn factors(&self) -> Option<TableI> {
        self.start.map(|_| {
            let mut f = self.f;
            f.crash_max_angle = self.crash_angles.get();
            f.response_max_angle = self.response_angles.get();
            for v in [
                &mut f.crash_linear_acc,
                &mut f.crash_angular_rate,
                &mut f.response_angular_rate,
                &mut f.crash_max_angle,
                &mut f.response_max_angle,
            ] {
                *v = v.map(r6);
            }
            f
        })
    }
}

/// Standard gravity (m/s²).
pub const G: f64 = 9.81;

/// One detection, scored against ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionOutcome {
    /// Time (s).
    pub t: f64,
    /// The test that fired.
    pub test: String,
    /// Its statistic.
    pub residual: f64,
    /// What it detected: `"obstacle"` (a collision began in the 0.3 s before it, or a contact
    /// with an obstacle lasted into that window), `"ground"` (a touch of the ground in that
    /// window: a hard landing is an impact too, so it is not a false positive) or `"none"` (a
    /// false positive).
    pub cause: &'static str,
    /// Time since the first touch of the collision it detects (s), or null.
    pub latency_s: Option<f64>,
    /// Estimated point of collision (m, world).
    pub poc: Option<[f64; 3]>,
    /// Distance to the true contact point of that collision (m).
    pub poc_error_m: Option<f64>,
    /// Angle between the estimated and the true direction of the contact, seen horizontally
    /// from where the vehicle was believed to be (degrees).
    pub poc_direction_error_deg: Option<f64>,
}

/// Detections scored against the ground-truth contacts.
pub struct Scored {
    /// Scored detections.
    pub detections: Vec<DetectionOutcome>,
    /// False positives.
    pub false_positives: usize,
    /// Per minute of flight.
    pub false_positives_per_min: f64,
    /// POC error of the first detected collision.
    pub poc_error_m: Option<f64>,
}

/// A detection within this long after a collision's first touch detects it (s).
pub const DETECTION_WINDOW_S: f64 = 0.3;

/// Score detections against obstacle contacts over `flight_s`; a detection after a ground touch
/// detects neither a collision nor nothing (see [`DetectionOutcome::cause`]).
pub fn score_detections(
    dets: &[crate::closed_loop::GroundDetection],
    contacts: &[ContactRecord],
    flight_s: f64,
) -> Scored {
    let mut out = Vec::with_capacity(dets.len());
    let mut false_positives = 0;
    let mut poc_error = None;
    for d in dets {
        let within =
            |c: &&ContactRecord| c.t_start <= d.t + 1e-9 && d.t - c.t_start <= DETECTION_WINDOW_S;
        let hit = contacts
            .iter()
            .filter(|c| c.obstacle != 0)
            .filter(within)
            .min_by(|a, b| a.t_start.total_cmp(&b.t_start));
        // Touching in the window (a contact that began earlier and lasts, or the ground).
        let touching = |ground: bool| {
            contacts.iter().any(|c| {
                (c.obstacle == 0) == ground
                    && c.t_start <= d.t + 1e-9
                    && c.t_end.is_none_or(|e| e >= d.t - DETECTION_WINDOW_S)
            })
        };
        let cause = if hit.is_some() || touching(false) {
            "obstacle"
        } else if touching(true) {
            "ground"
        } else {
            "none"
        };
        let err = match (hit, d.poc) {
            (Some(c), Some(p)) => Some((p - Vector3::from(c.point)).norm()),
            _ => None,
        };
        let dir_err = match (hit, d.poc, d.from) {
            (Some(c), Some(p), Some(x)) => {
                let (est, truth) = ((p - x).xy(), (Vector3::from(c.point) - x).xy());
                (est.norm() > 1e-9 && truth.norm() > 1e-9).then(|| est.angle(&truth).to_degrees())
            }
            _ => None,
        };
        if cause == "none" {
            false_positives += 1;
        } else if poc_error.is_none() {
            poc_error = err.map(r6);
        }
        out.push(DetectionOutcome {
            t: r6(d.t),
            test: d.test.to_string(),
            residual: r6(d.residual),
            cause,
            latency_s: hit.map(|c| r6(d.t - c.t_start)),
            poc: d.poc.map(|p| [r6(p.x), r6(p.y), r6(p.z)]),
            poc_error_m: err.map(r6),
            poc_direction_error_deg: dir_err.map(r6),
        });
    }
    Scored {
        detections: out,
        false_positives,
        false_positives_per_min: if flight_s > 0.0 {
            r6(false_positives as f64 / (flight_s / 60.0))
        } else {
            0.0
        },
        poc_error_m: poc_error,
    }
}

/// Round to 6 decimals: outputs stay readable, and are still bit-identical for a given seed.
pub fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn r6v(v: [f64; 3]) -> [f64; 3] {
    v.map(r6)
}

/// Turn a ground-truth contact record into a collision entry.
pub fn collision(rec: &ContactRecord, obstacle: &str) -> Collision {
    Collision {
        t: r6(rec.t_start),
        obstacle: obstacle.to_string(),
        part: rec.part.name(),
        speed: r6(rec.speed),
        normal_speed: r6(rec.normal_speed),
        point: r6v(rec.point),
        normal: r6v(rec.normal),
        peak_force_n: r6(rec.peak_force),
        impulse_ns: r6(rec.impulse),
        duration_s: rec.t_end.map(|e| r6(e - rec.t_start)),
        max_penetration_m: r6(rec.max_penetration),
    }
}

/// Obstacle collision events after the first: records more than the detection window after
/// the start of the previous event, with the same obstacle as the first.
pub fn repeat_collisions(contacts: &[ContactRecord]) -> usize {
    let mut obstacle_events = contacts.iter().filter(|c| c.obstacle != 0);
    let Some(first) = obstacle_events.next() else {
        return 0;
    };
    let mut last_event = first.t_start;
    let mut n = 0;
    for c in obstacle_events {
        if c.t_start - last_event > DETECTION_WINDOW_S {
            last_event = c.t_start;
            if c.obstacle == first.obstacle {
                n += 1;
            }
        }
    }
    n
}

/// A contact at least this long must be detected within this time of its start (s).
pub const LONG_CONTACT_S: f64 = 0.5;

/// Obstacle contacts lasting at least [`LONG_CONTACT_S`] (to `t_end` if still on) with no
/// detection (times `detections`) within that time of their start.
pub fn long_contacts_undetected(
    contacts: &[ContactRecord],
    detections: &[f64],
    t_end: f64,
) -> usize {
    contacts
        .iter()
        .filter(|c| c.obstacle != 0)
        .filter(|c| c.t_end.unwrap_or(t_end) - c.t_start >= LONG_CONTACT_S - 1e-9)
        .filter(|c| {
            !detections
                .iter()
                .any(|&t| t >= c.t_start - 1e-9 && t <= c.t_start + LONG_CONTACT_S + 1e-9)
        })
        .count()
}
