//! What a response could still reach once a propeller has broken: the vertical motion's
//! slowest touchdown, and a tilt loop through the motors' lag from the state the vehicle was
//! in when it left the obstacle.
//!
//! Both are simplified models for judging the response against, not the response itself: the
//! results page sets the runs' landings beside them.

use fcr_sim::world::TrueState;
use serde::Serialize;

use crate::outcome::r6;

/// The true state of the vehicle at one moment after a break, as the reach estimates take it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FreeState {
    /// Time (s).
    pub t_s: f64,
    /// Height of the center of mass above the ground plane (m).
    pub height_m: f64,
    /// Vertical velocity (m/s, up positive).
    pub vz_mps: f64,
    /// Tilt of the body z axis from the vertical (degrees).
    pub tilt_deg: f64,
    /// Rate of that tilt (rad/s, positive: tipping further); where the body is upright, the
    /// size of its roll/pitch rate.
    pub tilt_rate_radps: f64,
}

impl FreeState {
    /// The state `s`, unrounded.
    pub fn of(s: &TrueState) -> Self {
        // The world's vertical seen from the body turns at -ω × u; the tilt is its angle from
        // body z, so d(tilt)/dt = (ω_x u_y - ω_y u_x) / sin(tilt).
        let u = s.q_world_body.inverse() * nalgebra::Vector3::z();
        let (w, sin) = (&s.omega_body, u.xy().norm());
        let rate = if sin > 1e-9 {
            (w.x * u.y - w.y * u.x) / sin
        } else {
            w.xy().norm()
        };
        Self {
            t_s: s.t,
            height_m: s.pos_world.z,
            vz_mps: s.vel_world.z,
            tilt_deg: u.z.clamp(-1.0, 1.0).acos().to_degrees(),
            tilt_rate_radps: rate,
        }
    }

    /// Rounded as outcomes are.
    pub fn rounded(&self) -> Self {
        Self {
            t_s: r6(self.t_s),
            height_m: r6(self.height_m),
            vz_mps: r6(self.vz_mps),
            tilt_deg: r6(self.tilt_deg),
            tilt_rate_radps: r6(self.tilt_rate_radps),
        }
    }
}

/// How long after a break the flight keeps its true state for [`FreeState`] (s): longer than
/// the contacts a break happens in (86 ms at the 99th percentile, the vehicle file's
/// `[controller.fault]`); a vehicle still on the obstacle by then has none.
pub const FREE_RECORD_S: f64 = 0.5;

/// The slowest first ground touch a vertical motion can reach from height `h` (m) at vertical
/// velocity `vz` (m/s, up positive) with a constant upward net acceleration `a` (m/s², negative:
/// the thrust cannot hold the weight): 0 where it can stop before the ground.
pub fn slowest_touchdown(h: f64, vz: f64, a: f64) -> f64 {
    let h = h.max(0.0);
    if a > 0.0 && (vz >= 0.0 || vz * vz <= 2.0 * a * h) {
        0.0
    } else {
        (vz * vz - 2.0 * a * h).max(0.0).sqrt()
    }
}

/// The airframe a [`tilt_loop_touchdown`] flies.
#[derive(Debug, Clone, Copy)]
pub struct TiltPlant {
    /// Largest angular acceleration about the tilt axis (rad/s²).
    pub alpha: f64,
    /// Motor time constant (s): the torque follows its command through this lag.
    pub tau: f64,
    /// Thrust along the body axis (N), given while that axis points above the horizon.
    pub thrust: f64,
    /// Mass (kg).
    pub mass: f64,
}

/// A tilt loop's gains: angular acceleration asked `-kp tilt - kd tilt_rate` (1/s², 1/s).
#[derive(Debug, Clone, Copy)]
pub struct TiltGains {
    pub kp: f64,
    pub kd: f64,
}

/// The gains [`best_touchdown`] tries, every `kp` with every `kd`: closed-loop frequencies
/// `sqrt(kp)` of 10 to 63 rad/s about the motors' 14 rad/s (1/τ for 72 ms), damping from
/// light to heavy.
pub const GAIN_KP: [f64; 5] = [100.0, 300.0, 1000.0, 2000.0, 4000.0];
/// See [`GAIN_KP`].
pub const GAIN_KD: [f64; 4] = [10.0, 20.0, 40.0, 80.0];

/// Every pair of [`GAIN_KP`] and [`GAIN_KD`].
pub fn gain_grid() -> impl Iterator<Item = TiltGains> {
    GAIN_KP
        .iter()
        .flat_map(|&kp| GAIN_KD.iter().map(move |&kd| TiltGains { kp, kd }))
}

/// The first ground touch's speed (m/s; 0 where the vehicle stops above the ground) of a
/// tilt loop on one axis from tilt `tilt` (rad) at rate `rate` (rad/s), height `h` above the
/// ground (m) and vertical velocity `vz` (m/s, up positive): the torque it asks, at most the
/// plant's, reaches the airframe through the motors' lag from none; the thrust pushes along the
/// body axis while that points above the horizon, and not at all below it. Explicit Euler at
/// 0.5 ms, for at most 3 s.
pub fn tilt_loop_touchdown(
    plant: &TiltPlant,
    gains: &TiltGains,
    (tilt, rate): (f64, f64),
    (h, vz): (f64, f64),
) -> f64 {
    let dt = 5e-4;
    let (mut th, mut w, mut u) = (tilt, rate, 0.0);
    let (mut z, mut v) = (h, vz);
    for _ in 0..6000 {
        let asked = (-gains.kp * th - gains.kd * w).clamp(-plant.alpha, plant.alpha);
        u += (asked - u) * dt / plant.tau;
        w += u * dt;
        th += w * dt;
        let up = th.cos().max(0.0) * plant.thrust / plant.mass;
        v += (up - fcr_sim::GRAVITY) * dt;
        z += v * dt;
        if z <= 0.0 {
            return -v;
        }
    }
    if v >= 0.0 { 0.0 } else { -v }
}

/// The slowest [`tilt_loop_touchdown`] over [`gain_grid`]: the gains chosen for each start.
pub fn best_touchdown(plant: &TiltPlant, tilt: (f64, f64), height: (f64, f64)) -> f64 {
    gain_grid()
        .map(|g| tilt_loop_touchdown(plant, &g, tilt, height))
        .fold(f64::INFINITY, f64::min)
}

/// The airframes [`best_touchdown`] flies for vehicle `p`: a tilt loop on one axis with the
/// torque of one rotor's whole thrust range at the shortest arm about the larger roll/pitch
/// inertia, through the motors' lag, and the thrust of two rotors at their limit (what holds
/// the vehicle at hover on the rotors left) and of all three (which no attitude holds on them:
/// a bound).
pub fn plants(p: &fcr_sim::params::VehicleParams) -> (TiltPlant, TiltPlant) {
    let arm = shortest_arm(p);
    let inertia = p.body.inertia_kgm2[0].max(p.body.inertia_kgm2[1]);
    let range = p.motor.thrust_max_n - p.motor.thrust_min_n;
    let two = TiltPlant {
        alpha: range * arm / inertia,
        tau: p.motor.tau_s,
        thrust: 2.0 * p.motor.thrust_max_n,
        mass: p.body.mass_kg,
    };
    let three = TiltPlant {
        thrust: 3.0 * p.motor.thrust_max_n,
        ..two
    };
    (two, three)
}

/// The shortest distance of a rotor hub from the body z axis (m).
pub fn shortest_arm(p: &fcr_sim::params::VehicleParams) -> f64 {
    p.rotors
        .positions_m
        .iter()
        .map(|h| h[0].hypot(h[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The (tilt, tilt rate) and the (height of the underside, vertical velocity) that
/// [`best_touchdown`] starts from at the free state `f` of vehicle `p`: the ground is touched
/// when the underside reaches it.
pub fn start(f: &FreeState, p: &fcr_sim::params::VehicleParams) -> ((f64, f64), (f64, f64)) {
    (
        (f.tilt_deg.to_radians(), f.tilt_rate_radps),
        (f.height_m - p.body.half_extents_m[2], f.vz_mps),
    )
}

/// What a response could still have landed from where the vehicle left the obstacles after
/// its first break ([`BrokenRotor::free`](crate::outcome::BrokenRotor::free)): the slowest first
/// ground touch of the best tilt loop of [`gain_grid`] on the airframes of [`plants`], beside
/// the crash speed. Not a bound for two rotors (a loop that knows the lag can do better, but
/// two rotors torque about one body axis only, and their difference takes from their thrust);
/// a bound for three.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reach {
    /// On the thrust of the two rotors that hold the vehicle at hover on those left (m/s; 0:
    /// it stops above the ground).
    pub two_rotors_mps: f64,
    /// On all three rotors' thrust at their limit (m/s).
    pub three_rotors_mps: f64,
    /// The vehicle file's crash speed on the ground (`crash.ground_speed_mps`).
    pub crash_speed_mps: f64,
}

/// The [`best_touchdown`] from free state `f` of vehicle `p` on each of its [`plants`]: (two
/// rotors' thrust, three's), m/s.
pub fn touchdowns(f: &FreeState, p: &fcr_sim::params::VehicleParams) -> (f64, f64) {
    let (two, three) = plants(p);
    let (tilt, height) = start(f, p);
    (
        best_touchdown(&two, tilt, height),
        best_touchdown(&three, tilt, height),
    )
}

impl Reach {
    /// From free state `f` of vehicle `p`, rounded as outcomes are.
    pub fn of(f: &FreeState, p: &fcr_sim::params::VehicleParams) -> Self {
        let (two, three) = touchdowns(f, p);
        Self {
            two_rotors_mps: r6(two),
            three_rotors_mps: r6(three),
            crash_speed_mps: p.crash.ground_speed_mps,
        }
    }

    /// Whether the tilt loop lands below the crash speed on two rotors' thrust.
    pub fn within_two_rotors(&self) -> bool {
        self.two_rotors_mps < self.crash_speed_mps
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{UnitQuaternion, Vector3};

    use super::*;

    const PLANT: TiltPlant = TiltPlant {
        alpha: 393.0,
        tau: 0.072,
        thrust: 0.284,
        mass: 0.027,
    };

    #[test]
    fn the_tilt_rate_is_the_rate_of_the_angle_from_the_vertical() {
        let mut s = TrueState {
            t: 0.0,
            pos_world: Vector3::new(0.0, 0.0, 1.0),
            vel_world: Vector3::zeros(),
            q_world_body: UnitQuaternion::from_euler_angles(0.4, 0.0, 0.7),
            omega_body: Vector3::new(3.0, 0.0, 5.0),
            accel_world: Vector3::zeros(),
            alpha_body: Vector3::zeros(),
        };
        let f = FreeState::of(&s);
        // A roll rate about a rolled body's x axis tips it further at that rate, whatever the
        // heading; a yaw rate leaves the tilt alone.
        assert!((f.tilt_deg - 0.4f64.to_degrees()).abs() < 1e-9);
        assert!((f.tilt_rate_radps - 3.0).abs() < 1e-9, "{f:?}");
        // Checked against the angle's change over a short step.
        s.omega_body = Vector3::new(1.5, -2.0, 7.0);
        let dt = 1e-7;
        let mut s2 = s;
        s2.q_world_body = s.q_world_body * UnitQuaternion::from_scaled_axis(s.omega_body * dt);
        let d = (FreeState::of(&s2).tilt_deg - FreeState::of(&s).tilt_deg).to_radians() / dt;
        assert!((FreeState::of(&s).tilt_rate_radps - d).abs() < 1e-4);
        // Upright: the size of the roll/pitch rate.
        s.q_world_body = UnitQuaternion::identity();
        assert!((FreeState::of(&s).tilt_rate_radps - 2.5).abs() < 1e-12);
    }

    #[test]
    fn the_slowest_touchdown_follows_constant_acceleration() {
        let g = fcr_sim::GRAVITY;
        // Free fall from rest: sqrt(2 g h).
        assert!((slowest_touchdown(1.0, 0.0, -g) - (2.0 * g).sqrt()).abs() < 1e-12);
        // Thrust to spare stops a slow descent before the ground, and holds one going up.
        assert_eq!(slowest_touchdown(1.0, -1.0, 0.71), 0.0);
        assert_eq!(slowest_touchdown(0.2, 2.0, 0.71), 0.0);
        // Too fast to stop within the height: v^2 - 2 a h.
        let v = slowest_touchdown(0.5, -3.0, 0.71);
        assert!((v - (9.0 - 0.71_f64).sqrt()).abs() < 1e-12, "{v}");
        // Going up without the thrust to hold the weight: up, then down from the apex.
        let v = slowest_touchdown(1.0, 1.0, -1.0);
        assert!((v - 3.0_f64.sqrt()).abs() < 1e-12, "{v}");
        // On the ground already.
        assert_eq!(slowest_touchdown(-0.01, -0.5, 0.71), 0.5);
    }

    #[test]
    fn upright_and_still_the_tilt_loop_never_touches_down() {
        for g in gain_grid() {
            assert_eq!(tilt_loop_touchdown(&PLANT, &g, (0.0, 0.0), (1.0, 0.0)), 0.0);
        }
    }

    #[test]
    fn upside_down_with_no_torque_it_falls_freely() {
        // No torque, the thrust axis below the horizon: a free fall from 1 m.
        let plant = TiltPlant {
            alpha: 0.0,
            ..PLANT
        };
        let v = tilt_loop_touchdown(
            &plant,
            &TiltGains {
                kp: 100.0,
                kd: 10.0,
            },
            (3.0, 0.0),
            (1.0, 0.0),
        );
        let free = (2.0 * fcr_sim::GRAVITY).sqrt();
        assert!((v - free).abs() < 0.01, "{v} against {free}");
    }

    #[test]
    fn a_faster_tumble_lands_harder_and_more_thrust_softer() {
        // The lag costs time: from the same tilt and height, a tumble away from upright lands
        // harder than none, and a faster one harder still.
        let at = |rate: f64, plant: &TiltPlant| best_touchdown(plant, (0.5, rate), (0.6, -0.5));
        let (calm, slow, fast) = (at(0.0, &PLANT), at(10.0, &PLANT), at(30.0, &PLANT));
        assert!(calm < slow && slow < fast, "{calm} {slow} {fast}");
        // Three rotors' thrust lands that tumble softer than two's.
        let three = TiltPlant {
            thrust: 0.426,
            ..PLANT
        };
        assert!(at(30.0, &three) < fast);
        // Two rotors' thrust holds 0.284 N against 0.265 N: from upright and falling slowly
        // at 1 m, it lands softly.
        assert!(best_touchdown(&PLANT, (0.0, 0.0), (1.0, -0.5)) < 0.5);
    }
}
