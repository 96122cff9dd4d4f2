//! Contact physics against analytic cases: two propellers on a wall as one layer, a drop's
//! bounce at the pair's restitution with no step adding energy, a stop held to e times the
//! speed it catches, a guard's joint as one layer,
//! how far below its center the Crazyflie reaches, and the stiffest layer a scenario accepts.

mod common;

use std::path::Path;

use common::physics::{STEEL, crazyflie, level_world, steel_pole};
use fcr::config::load_vehicle;
use fcr_sim::params::VehicleParams;
use fcr_sim::vehicle::PartKind;
use fcr_sim::{GRAVITY, ObstacleKind, ObstacleSpec, World};
use nalgebra::{UnitQuaternion, Vector3};

/// The Crazyflie without blade strikes and with its rotor plane at the center of mass: a pure
/// translation impact for the contact-physics checks.
fn flat_crazyflie() -> VehicleParams {
    let mut p = crazyflie();
    p.rotors.prop_inertia_kgm2 = 0.0;
    for h in &mut p.rotors.positions_m {
        h[2] = 0.0;
    }
    p
}

/// Fly `p` at heading `yaw` and speed `v0` along +x into a wall whose face is 0.05 m ahead of
/// the leading part; hover thrust (gravity balanced). Returns the x velocity change over the
/// contact, its duration, and the number of parts that touched.
fn wall_impact(p: &VehicleParams, yaw: f64, v0: f64) -> (f64, f64, usize) {
    let dt = 1e-4;
    let wall = ObstacleSpec {
        name: "wall".into(),
        kind: ObstacleKind::Wall {
            center: [0.2 + 0.05 + 0.5, 0.0, 1.0],
            size: [1.0, 2.0, 2.0],
            yaw: 0.0,
        },
        material: STEEL,
    };
    // The leading edge: the front hubs' x plus a propeller radius, 0.2 m behind the wall face.
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    let lead = p
        .rotors
        .positions_m
        .iter()
        .map(|h| (q * Vector3::from(*h)).x)
        .fold(f64::MIN, f64::max)
        + p.rotors.radius_m;
    let start = Vector3::new(0.2 - lead, 0.0, 1.0);
    let mut w = World::new(p, STEEL, &[wall], start, q, Vector3::new(v0, 0.0, 0.0), dt);
    let hover = [p.hover_thrust_per_rotor(); 4];
    let mut v_before = None;
    for _ in 0..200_000 {
        let v = w.state().vel_world.x;
        w.step(&hover, &Vector3::zeros());
        if v_before.is_none() && !w.contacts().is_empty() {
            v_before = Some(v);
        }
        if !w.contacts().is_empty() && w.contacts().iter().all(|c| c.t_end.is_some()) {
            break;
        }
    }
    let c = w.contacts();
    let t0 = c.iter().map(|c| c.t_start).fold(f64::MAX, f64::min);
    let t1 = c.iter().filter_map(|c| c.t_end).fold(f64::MIN, f64::max);
    (w.state().vel_world.x - v_before.unwrap(), t1 - t0, c.len())
}

#[test]
fn two_propellers_on_a_wall_act_as_one_contact_of_their_combined_stiffness() {
    let p = flat_crazyflie();
    let e = p.contact.rotor.restitution * STEEL.restitution;
    let mut stiff = p.clone();
    stiff.contact.stiffness *= 2.0;
    // 0.5 m/s: the compliant layers alone (7 mm of 35); 4 m/s: they bottom out, rigid stops.
    for v0 in [0.5, 4.0] {
        // Heading 0: both front propellers at once; heading 45 deg: the front-right alone, with
        // twice the stiffness.
        let (dv_two, t_two, n_two) = wall_impact(&p, 0.0, v0);
        let (dv_one, t_one, n_one) = wall_impact(&stiff, std::f64::consts::FRAC_PI_4, v0);
        assert_eq!((n_two, n_one), (2, 1), "parts touching at {v0} m/s");
        assert!(
            (dv_two / dv_one - 1.0).abs() < 0.02,
            "{v0} m/s: two contacts {dv_two} m/s, one of twice the stiffness {dv_one} m/s"
        );
        // Both bounce back at the pair's restitution: no impulse counted twice.
        assert!(
            (-dv_two / ((1.0 + e) * v0) - 1.0).abs() < 0.05,
            "{v0} m/s: velocity change {dv_two} m/s, (1 + e) v = {} m/s",
            (1.0 + e) * v0
        );
        if v0 < 1.0 {
            assert!(
                (t_two / t_one - 1.0).abs() < 0.05,
                "{v0} m/s: contact {t_two} s against {t_one} s"
            );
        }
    }
}

#[test]
fn a_drop_bounces_at_the_pair_restitution_and_no_step_adds_energy() {
    let p = flat_crazyflie();
    let e = p.contact.body.restitution * STEEL.restitution;
    let dt = 1e-4;
    // The body's 5 mm layer bottoms out at each of these speeds: the first rigid stop aims the
    // whole touch at e, the layer's extension counted; within 2 % from 1 m/s (aimed at e times
    // the speed at the stop, with the layer's energy on top, a drop falling from 1 cm at 1 m/s
    // left at 1.09 e, 1.5 m/s at 1.04 e, 2 m/s at 1.02 e). Slower, its 60 N/m hold 0.3 N at the
    // bottom, about the weight, and the body cannot climb out against gravity in the time that
    // bounce would take: the stop then aims as before, and the bounce is faster than e (1.23 e
    // at 0.67 m/s, 1.15 e at 0.8; held only to leave the ground below 1.3 e).
    for v0 in [0.67, 0.8, 1.0, 1.5, 2.0, 3.0] {
        // Level, the body's underside 1 cm above the ground, falling at v0, motors off.
        let z0 = p.body.half_extents_m[2] + 0.01;
        let mut w = level_world(
            &p,
            &[],
            Vector3::new(0.0, 0.0, z0),
            Vector3::new(0.0, 0.0, -v0),
            dt,
        );
        // Kinetic, potential and the layer's elastic energy: the body alone touches, level, so
        // its layer is compressed by exactly how far its underside is below the ground's face.
        let (k, n) = (p.contact.stiffness, p.contact.exponent);
        let energy = |w: &World| {
            let s = w.state();
            let i = w.inertia_body();
            let delta = (p.body.half_extents_m[2] - s.pos_world.z).max(0.0);
            0.5 * p.body.mass_kg * s.vel_world.norm_squared()
                + 0.5 * s.omega_body.dot(&(i * s.omega_body))
                + p.body.mass_kg * GRAVITY * s.pos_world.z
                + k * delta.powf(n + 1.0) / (n + 1.0)
        };
        let mut v_in = None;
        let mut e_prev = energy(&w);
        // No contact step may gain energy beyond the rounding of rapier's f32 velocity in the
        // kinetic energy (m v² 2^-23). (An explicit force held at its value at the step's start
        // lets the layer's energy move k Δz² / 2 past the work done on the body over a
        // compression or an extension of Δz; the damping must take more than that away.)
        let mut worst: f64 = f64::NEG_INFINITY;
        for _ in 0..100_000 {
            let v = w.state().vel_world.z;
            w.step(&[0.0; 4], &Vector3::zeros());
            let e_now = energy(&w);
            if !w.contact_wrench().touching.is_empty() {
                assert!(
                    w.contact_wrench()
                        .touching
                        .iter()
                        .all(|(part, _)| *part == PartKind::Body)
                );
                let z = w.state().pos_world.z;
                let rounding = f64::from(f32::EPSILON)
                    * (p.body.mass_kg * v * v
                        + (p.body.mass_kg * GRAVITY
                            + k * p.contact.body_max_compression_m.unwrap())
                            * z);
                worst = worst.max(e_now - e_prev - rounding);
            }
            e_prev = e_now;
            if v_in.is_none() && !w.contacts().is_empty() {
                v_in = Some(-v);
            }
            if w.contacts().first().is_some_and(|c| c.t_end.is_some()) {
                break;
            }
        }
        let c = &w.contacts()[0];
        // Out speed, less what gravity took since the touch began (the contact's end is known
        // once it has been over for a while; the velocity is read then).
        let since = w.state().t - c.t_start;
        let v_out = w.state().vel_world.z + GRAVITY * since;
        let measured = v_out / v_in.unwrap();
        if v0 >= 1.0 {
            assert!(
                (measured / e - 1.0).abs() < 0.02,
                "{v0} m/s: restitution {measured}, the pair's e = {e}"
            );
        } else {
            assert!(
                measured > 0.5 * e && measured < 1.3 * e,
                "{v0} m/s: restitution {measured}, the pair's e = {e}"
            );
        }
        assert!(
            worst <= 0.0,
            "{v0} m/s: a contact step added {worst} J beyond rounding"
        );
    }
}

#[test]
fn a_stop_never_leaves_faster_than_e_times_the_speed_it_catches() {
    // Level, falling at 1 m/s onto the ground with the rotors pulling up at 1.5 times the
    // weight: the thrust slows the body in its layer, and the first stop's aim at the whole
    // touch's e (which counts what the thrust added since the first touch) would throw it off
    // faster than e times the speed it catches there; the stop is held to that.
    let p = flat_crazyflie();
    let e = p.contact.body.restitution * STEEL.restitution;
    let dt = 1e-4;
    let z0 = p.body.half_extents_m[2] + 0.01;
    let mut w = level_world(
        &p,
        &[],
        Vector3::new(0.0, 0.0, z0),
        Vector3::new(0.0, 0.0, -1.0),
        dt,
    );
    let thrust = [1.5 * p.body.mass_kg * GRAVITY / 4.0; 4];
    // What anything but a stop can change the vertical speed by in one step: the layer at its
    // bottom, gravity and the thrust, and the same again for the rounding of rapier's f32.
    let layer = p.contact.stiffness * p.contact.body_max_compression_m.unwrap();
    let one_step = 2.0 * (layer / p.body.mass_kg + 2.5 * GRAVITY) * dt;
    let mut stops = 0;
    for _ in 0..20_000 {
        let before = w.state().vel_world.z;
        w.step(&thrust, &Vector3::zeros());
        let after = w.state().vel_world.z;
        if before < 0.0 && after - before > one_step {
            stops += 1;
            assert!(
                after <= e * -before + one_step,
                "a stop caught the body at {} m/s and left it at {after} (e = {e})",
                -before
            );
        }
        if w.contacts().first().is_some_and(|c| c.t_end.is_some()) {
            break;
        }
    }
    assert!(stops >= 1, "the body's layer never bottomed out");
}

#[test]
fn a_guard_touched_where_two_of_its_segments_meet_is_one_layer() {
    // The Tello's guard ring is 12 capsules; a pole pressed 2 mm into the ring right at the
    // joint of two of them (angle 0 of the front-right ring) meets one compliant layer, k δ,
    // not one per capsule.
    let mut p = load_vehicle(Path::new("vehicles/tello.toml"))
        .unwrap()
        .params;
    p.drag.linear_n_per_mps = [0.0; 3];
    p.drag.quadratic_n_per_mps2 = [0.0; 3];
    p.drag.rotor_kg_per_rad = [0.0; 3];
    let r = &p.rotors;
    let hub = Vector3::from(r.positions_m[0]);
    let (r_pole, depth) = (0.03, 0.002);
    let com = Vector3::new(0.0, 0.0, 1.0);
    let x_pole = com.x + hub.x + r.guard_radius_m + r.guard_tube_radius_m + r_pole - depth;
    let pole = steel_pole([x_pole, com.y + hub.y], r_pole);
    let mut w = level_world(&p, &[pole], com, Vector3::zeros(), 1e-3);
    w.step(&[p.hover_thrust_per_rotor(); 4], &Vector3::zeros());
    let recs = w.contacts();
    assert_eq!(recs.len(), 1, "{recs:?}");
    let f = recs[0].peak_force;
    let k_delta = p.contact.stiffness * recs[0].max_penetration;
    assert!(
        (f / k_delta - 1.0).abs() < 0.05,
        "normal force {f} N at the joint, k δ = {k_delta} N"
    );
}

#[test]
fn the_crazyflie_reaches_below_its_center_by_its_body_level_and_by_its_rotors_inverted() {
    let p = crazyflie();
    let level = fcr_sim::vehicle::depth_below_center(&p, &UnitQuaternion::identity());
    // Level: the body box's half height (10 mm); the rotor disks sit above the center.
    assert!((level - p.body.half_extents_m[2]).abs() < 1e-6, "{level}");
    // Upside down: the rotor disks are lowest, hub height plus half the disk.
    let inverted = fcr_sim::vehicle::depth_below_center(
        &p,
        &UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let disks = p.rotors.positions_m[0][2] + p.rotors.disk_thickness_m / 2.0;
    assert!(disks > p.body.half_extents_m[2]);
    assert!((inverted - disks).abs() < 1e-6, "{inverted} vs {disks}");
}

/// Kinetic energy of `w`'s body after flying `p` at `v0` and heading `yaw` into a wall at
/// physics step `dt` with hover thrust, over the first `t` seconds (J; infinite once the state
/// is no longer finite), and its kinetic energy at the start.
fn wall_energy(p: &VehicleParams, yaw: f64, v0: f64, dt: f64, t: f64) -> (f64, f64) {
    let wall = ObstacleSpec {
        name: "wall".into(),
        kind: ObstacleKind::Wall {
            center: [0.2 + 0.5, 0.0, 1.0],
            size: [1.0, 2.0, 2.0],
            yaw: 0.0,
        },
        material: STEEL,
    };
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    let mut w = World::new(
        p,
        STEEL,
        &[wall],
        Vector3::new(0.0, 0.0, 1.0),
        q,
        Vector3::new(v0, 0.0, 0.0),
        dt,
    );
    let kinetic = |w: &World| {
        let s = w.state();
        0.5 * p.body.mass_kg * s.vel_world.norm_squared()
            + 0.5 * s.omega_body.dot(&(w.inertia_body() * s.omega_body))
    };
    let start = kinetic(&w);
    let hover = [p.hover_thrust_per_rotor(); 4];
    let mut most: f64 = 0.0;
    for _ in 0..(t / dt).round() as usize {
        w.step(&hover, &Vector3::zeros());
        let e = kinetic(&w);
        if !e.is_finite() {
            return (f64::INFINITY, start);
        }
        most = most.max(e);
    }
    (most, start)
}

/// The layer's damping grows as 1/e (Flores et al.): at a small restitution it would take more
/// than the approach's momentum within a step and throw the airframe back. Bounded by what
/// stops the point, no restitution in the accepted range gives an impact energy.
#[test]
fn a_small_restitution_never_gives_the_airframe_energy() {
    for e in [0.001, 0.01, 0.1] {
        let mut p = flat_crazyflie();
        p.contact.body.restitution = e;
        p.contact.rotor.restitution = e;
        for yaw in [0.0, 0.8] {
            for v0 in [0.5, 2.0] {
                let (most, start) = wall_energy(&p, yaw, v0, 1e-3, 1.0);
                assert!(
                    most <= start * (1.0 + 1e-9),
                    "e = {e}, {v0} m/s at yaw {yaw}: the airframe reached {most} J from {start} J"
                );
            }
        }
    }
}

/// A scenario refuses a contact layer whose fastest period at the lightest contact spans
/// fewer than 2π physics steps (`ω dt > 1`; `contact_layer_omega`). At that bound an impact
/// never gives the airframe energy, head on (two propellers) or at a slant (one); ten times
/// stiffer, past the explicit step's limit of `ω dt = 2`, a head-on impact gives it several
/// times what it came with.
#[test]
fn the_stiffest_layer_a_scenario_accepts_is_stable_at_its_step() {
    let p = flat_crazyflie();
    let dt = 1e-3;
    let at = |scale: f64| {
        let mut q = p.clone();
        let omega = fcr_sim::vehicle::contact_layer_omega(&q);
        q.contact.stiffness *= scale / (omega * dt).powi(2);
        q
    };
    let bound = at(1.0);
    for yaw in [0.0, 0.8] {
        for v0 in [0.5, 2.0, 4.0] {
            let (most, start) = wall_energy(&bound, yaw, v0, dt, 1.0);
            assert!(
                most <= start * (1.0 + 1e-9),
                "{v0} m/s at yaw {yaw}: the airframe reached {most} J from {start} J"
            );
        }
    }
    let (most, start) = wall_energy(&at(10.0), 0.0, 2.0, dt, 1.0);
    assert!(
        most > 2.0 * start,
        "ten times the bound: {most} J from {start} J, the step should be unstable"
    );
}
