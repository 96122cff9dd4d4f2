//! A flight's outcome: what the run did, from the world's record and the stacks' state.

use fcr_sim::contact::END_HOLD_S;
use fcr_sim::world::BreakCause;

use super::{Flight, OnVehicle};
use crate::outcome::{
    BrokenRotor, FaultOutcome, Outcome, RECOVERY_LIMIT_S, collision, r6, repeat_collisions,
};

impl Flight {
    /// The outcome of the flight so far (final once [`Flight::finished`]).
    pub fn outcome(&self) -> Outcome {
        let world = &self.world;
        let state = *world.state();
        let p = &self.sc.vehicle.params;
        let monitor = &self.monitor;
        let recovery = &self.recovery;
        let collisions = world
            .contacts()
            .iter()
            .filter(|c| c.obstacle != 0)
            .map(|c| collision(c, &world.obstacle(c.obstacle).name))
            .collect();
        let ground_contacts = world.contacts().iter().filter(|c| c.obstacle == 0).count();
        let scored = crate::outcome::score_detections(&self.detections, world.contacts(), state.t);
        Outcome {
            scenario: self.sc.name.clone(),
            vehicle: p.name.clone(),
            seed: self.seed,
            survived: monitor.crash.is_none(),
            reached_goal: monitor.reached_at.is_some(),
            time_to_goal_s: monitor.reached_at.map(r6),
            flight_time_s: r6(state.t),
            crash_reason: monitor.crash.as_ref().map(|c| c.0.clone()),
            crash_time_s: monitor.crash.as_ref().map(|c| r6(c.1)),
            interrupted_at_s: self.interrupted.map(r6),
            collisions,
            ground_contacts,
            final_position_m: [
                r6(state.pos_world.x),
                r6(state.pos_world.y),
                r6(state.pos_world.z),
            ],
            max_tilt_deg: r6(monitor.max_tilt().to_degrees()),
            detector: self.detector_name.clone(),
            detections: scored.detections,
            false_positives: scored.false_positives,
            false_positives_per_min: scored.false_positives_per_min,
            poc_error_m: scored.poc_error_m,
            recovered: recovery.collided().then(|| {
                recovery
                    .time_to_stable
                    .is_some_and(|t| t <= RECOVERY_LIMIT_S)
                    && monitor.crash.is_none()
            }),
            time_to_stable_s: recovery.time_to_stable.map(r6),
            altitude_lost_m: recovery.collided().then_some(r6(recovery.altitude_lost)),
            repeat_collisions: repeat_collisions(world.contacts()),
            long_contacts_undetected: crate::outcome::long_contacts_undetected(
                world.contacts(),
                &self.detections.iter().map(|d| d.t).collect::<Vec<_>>(),
                state.t,
            ),
            final_phase: self.offboard.phase().name().to_string(),
            table_i: self.table_i.factors(),
            steps: self.k,
            rotors_broken: self.rotors_broken(),
            fault: self.fault_outcome(),
            faults_withdrawn: self.faults_withdrawn().len(),
            // A withdrawn declaration of a rotor not broken by then named an intact one.
            false_faults_withdrawn: self
                .faults_withdrawn()
                .iter()
                .filter(|f| {
                    !world
                        .rotor_breaks()
                        .iter()
                        .any(|b| b.rotor == f.rotor && b.t <= f.t)
                })
                .count(),
            landing_speed_mps: world.rotor_breaks().first().and_then(|b| {
                world
                    .contacts()
                    .iter()
                    .find(|c| c.obstacle == 0 && c.t_start >= b.t)
                    .map(|c| r6(c.normal_speed))
            }),
        }
    }
    /// The broken rotors, the first with where the vehicle was when it left the obstacles
    /// after it and what a response could still have reached from there.
    fn rotors_broken(&self) -> Vec<BrokenRotor> {
        let world = &self.world;
        world
            .rotor_breaks()
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let mut r = broken(world, b);
                // Where the vehicle was when it left the obstacle after the first break.
                if i == 0 {
                    let left = b.t + r.contact_after_s - 1e-9;
                    r.free = self
                        .after_break
                        .iter()
                        .find(|s| s.t_s >= left)
                        .map(crate::reach::FreeState::rounded);
                    // For one propeller lost only: by the time the vehicle left the
                    // obstacles no other had broken (the free state's time is rounded as
                    // outcomes are). Not for a break on the ground: the touch that broke
                    // it is the landing.
                    let lost_by = |t: f64| {
                        world
                            .rotor_breaks()
                            .iter()
                            .filter(|x| x.t <= t + 1e-6)
                            .count()
                    };
                    r.reach = r
                        .free
                        .filter(|f| !r.on_ground && lost_by(f.t_s) == 1)
                        .map(|f| crate::reach::Reach::of(&f, world.params()));
                }
                r
            })
            .collect()
    }

    /// The fault the detector declared, with its timing and the state the response began in.
    fn fault_outcome(&self) -> Option<FaultOutcome> {
        let world = &self.world;
        self.rotor_fault().map(|f| {
            let broke = world.rotor_breaks();
            FaultOutcome {
                rotor: f.rotor + 1,
                t_s: r6(f.t),
                loss: r6(f.loss),
                correct: broke.iter().any(|b| b.rotor == f.rotor),
                // From the named rotor's own break (none for a false fault).
                latency_s: broke
                    .iter()
                    .find(|b| b.rotor == f.rotor)
                    .map(|b| r6(f.t - b.t))
                    .filter(|l| *l >= 0.0),
                confirmed_s: match &self.on_vehicle {
                    OnVehicle::LowLevel(o) => o.fault_confirmed().map(r6),
                    OnVehicle::Velocity { .. } => None,
                },
                response_s: match &self.on_vehicle {
                    OnVehicle::LowLevel(o) => o.fault_response_began().map(r6),
                    OnVehicle::Velocity { .. } => None,
                },
                response_height_m: self.response_state.map(|s| r6(s.height_m)),
                response_vz_mps: self.response_state.map(|s| r6(s.vz_mps)),
                response_tilt_deg: self.response_state.map(|s| r6(s.tilt_deg)),
                response_yaw_rate_radps: self.response_state.map(|s| r6(s.yaw_rate_radps)),
            }
        })
    }
}

/// A rotor break as the outcome lists it.
fn broken(world: &fcr_sim::World, b: &fcr_sim::world::RotorBreak) -> BrokenRotor {
    let (cause, normal_speed_mps, obstacle) = match b.cause {
        BreakCause::Strike {
            normal_speed,
            obstacle,
        } => (
            "strike",
            Some(r6(normal_speed)),
            Some(world.obstacle(obstacle).name.clone()),
        ),
        BreakCause::Failure => ("failure", None, None),
        BreakCause::Broken => ("broken", None, None),
    };
    BrokenRotor {
        rotor: b.rotor + 1,
        t_s: r6(b.t),
        cause,
        normal_speed_mps,
        obstacle,
        on_ground: matches!(b.cause, BreakCause::Strike { obstacle: 0, .. }),
        thrust_fraction: b.thrust_fraction,
        height_m: r6(b.height_m),
        vz_mps: r6(b.vz_mps),
        contact_after_s: r6(on_obstacles_after(world, b.t)),
        others_struck: others_struck(world, b),
        free: None,
        reach: None,
    }
}

/// Propellers other than `b`'s that touched an obstacle other than the ground within
/// [`crate::outcome::OTHERS_STRUCK_WITHIN_S`] of its break (a contact under way then counts).
fn others_struck(world: &fcr_sim::World, b: &fcr_sim::world::RotorBreak) -> usize {
    let within = crate::outcome::OTHERS_STRUCK_WITHIN_S + 1e-9;
    let mut struck = [false; 4];
    for (part, start, end) in obstacle_spans(world) {
        if let fcr_sim::vehicle::PartKind::Rotor(i) = part
            && i != b.rotor
            && i < struck.len()
            && start <= b.t + within
            && end >= b.t - within
        {
            struck[i] = true;
        }
    }
    struck.iter().filter(|&&s| s).count()
}

/// Every contact with an obstacle other than the ground: the part, its start and its end (now,
/// for one still on).
fn obstacle_spans(
    world: &fcr_sim::World,
) -> impl Iterator<Item = (fcr_sim::vehicle::PartKind, f64, f64)> + '_ {
    let now = world.tick() as f64 * world.dt();
    world
        .contacts()
        .iter()
        .filter(|c| c.obstacle != 0)
        .map(move |c| (c.part, c.t_start, c.t_end.unwrap_or(now)))
}

/// How long after `t` the vehicle stayed on obstacles other than the ground (s): the contacts
/// under way at `t`, chained through each that began within [`END_HOLD_S`] of the last one's
/// end (a contact still on counts to now).
fn on_obstacles_after(world: &fcr_sim::World, t: f64) -> f64 {
    let mut spans: Vec<(f64, f64)> = obstacle_spans(world)
        .map(|(_, start, end)| (start, end))
        .filter(|&(_, end)| end >= t - 1e-9)
        .collect();
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The first must be under way at `t`; each later one must begin within the hold of the
    // span so far.
    let mut end = None::<f64>;
    for (start, stop) in spans {
        let latest_start = end.map_or(t, |e| e + END_HOLD_S);
        if start > latest_start + 1e-9 {
            break;
        }
        end = Some(end.unwrap_or(t).max(stop));
    }
    end.map_or(0.0, |e| e - t)
}
