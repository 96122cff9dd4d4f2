//! The airframe: its parts as collider primitives, and the forces that act on it in flight.

use nalgebra::{Matrix3, Vector3};
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::prelude::{Pose, SharedShape};

use crate::params::{Material, Protection, VehicleParams};

/// Which part of the vehicle a collider belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PartKind {
    /// The central body.
    Body,
    /// Exposed propeller disk of rotor `i`.
    Rotor(usize),
    /// Guard ring of rotor `i`.
    Guard(usize),
}

impl PartKind {
    /// Short name, e.g. `body`, `rotor2`, `guard0`.
    pub fn name(&self) -> String {
        match self {
            PartKind::Body => "body".into(),
            PartKind::Rotor(i) => format!("rotor{i}"),
            PartKind::Guard(i) => format!("guard{i}"),
        }
    }
}

/// A convex primitive of a part, posed in the body frame.
#[derive(Clone)]
pub struct Primitive {
    /// Pose in the body frame.
    pub pose_body: Pose,
    /// The shape.
    pub shape: SharedShape,
    /// What the shape is, for visualization.
    pub geometry: Geometry,
}

/// Plain description of a primitive's geometry, in the primitive's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geometry {
    /// Box with half extents (m).
    Cuboid {
        /// Half extents (m).
        half_extents: [f64; 3],
    },
    /// Cylinder along the primitive's local z axis (m).
    Disk {
        /// Radius (m).
        radius: f64,
        /// Thickness (m).
        thickness: f64,
    },
    /// Capsule between two body-frame points (the primitive's pose is the identity).
    Capsule {
        /// First end (m, body frame).
        a: [f64; 3],
        /// Second end (m, body frame).
        b: [f64; 3],
        /// Radius (m).
        radius: f64,
    },
}

/// One part of the vehicle: its kind, its material and its primitives.
#[derive(Clone)]
pub struct Part {
    /// Which part.
    pub kind: PartKind,
    /// Surface properties.
    pub material: Material,
    /// Convex primitives.
    pub primitives: Vec<Primitive>,
}

/// Number of capsule segments that make up one guard ring.
pub const GUARD_SEGMENTS: usize = 12;

/// The parts of a vehicle: central body, then one disk or guard per rotor.
pub fn build_parts(p: &VehicleParams) -> Vec<Part> {
    let he = p.body.half_extents_m;
    let mut parts = vec![Part {
        kind: PartKind::Body,
        material: p.contact.body,
        primitives: vec![Primitive {
            pose_body: Pose::IDENTITY,
            shape: SharedShape::cuboid(he[0] as f32, he[1] as f32, he[2] as f32),
            geometry: Geometry::Cuboid { half_extents: he },
        }],
    }];
    let r = &p.rotors;
    for (i, hub) in r.positions_m.iter().enumerate() {
        let c = Vec3::new(hub[0] as f32, hub[1] as f32, hub[2] as f32);
        match r.protection {
            Protection::Exposed => parts.push(Part {
                kind: PartKind::Rotor(i),
                material: p.contact.rotor,
                primitives: vec![Primitive {
                    // parry cylinders run along local +Y: turn them onto body z.
                    pose_body: Pose::from_parts(
                        c,
                        Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
                    ),
                    shape: SharedShape::cylinder(
                        (r.disk_thickness_m / 2.0) as f32,
                        r.radius_m as f32,
                    ),
                    geometry: Geometry::Disk {
                        radius: r.radius_m,
                        thickness: r.disk_thickness_m,
                    },
                }],
            }),
            Protection::Guard => {
                let center = Vector3::new(hub[0], hub[1], hub[2] + r.guard_height_m);
                let mut prims = Vec::with_capacity(GUARD_SEGMENTS);
                for k in 0..GUARD_SEGMENTS {
                    let a0 = std::f64::consts::TAU * k as f64 / GUARD_SEGMENTS as f64;
                    let a1 = std::f64::consts::TAU * (k + 1) as f64 / GUARD_SEGMENTS as f64;
                    let pa = center + r.guard_radius_m * Vector3::new(a0.cos(), a0.sin(), 0.0);
                    let pb = center + r.guard_radius_m * Vector3::new(a1.cos(), a1.sin(), 0.0);
                    prims.push(Primitive {
                        pose_body: Pose::IDENTITY,
                        shape: SharedShape::capsule(
                            to_vec3(&pa),
                            to_vec3(&pb),
                            r.guard_tube_radius_m as f32,
                        ),
                        geometry: Geometry::Capsule {
                            a: pa.into(),
                            b: pb.into(),
                            radius: r.guard_tube_radius_m,
                        },
                    });
                }
                parts.push(Part {
                    kind: PartKind::Guard(i),
                    material: p.contact.rotor,
                    primitives: prims,
                });
            }
        }
    }
    parts
}

/// Radius of a sphere about the center of mass that encloses every part (m).
pub fn bounding_radius(p: &VehicleParams) -> f64 {
    let he = Vector3::from(p.body.half_extents_m);
    let outer = match p.rotors.protection {
        Protection::Exposed => p.rotors.radius_m + p.rotors.disk_thickness_m,
        Protection::Guard => {
            p.rotors.guard_radius_m + p.rotors.guard_tube_radius_m + p.rotors.guard_height_m.abs()
        }
    };
    let rotors = p
        .rotors
        .positions_m
        .iter()
        .map(|h| Vector3::from(*h).norm() + outer)
        .fold(0.0, f64::max);
    he.norm().max(rotors)
}

/// The highest angular frequency of the compliant contact layer (rad/s): its steepest slope,
/// `K = k n δ_max^(n-1)` at the largest compression, against the lightest mass a contact can
/// meet, a point at the bounding radius `R` pushed about the smallest principal inertia:
/// `m_eff = 1 / (1/m + R²/I_min)`. The contact force is explicit in the step: a step `dt`
/// turns unstable at `ω dt = 2`.
pub fn contact_layer_omega(p: &VehicleParams) -> f64 {
    let c = &p.contact;
    let stiffest = c.stiffness * c.exponent * c.max_compression_m.powf(c.exponent - 1.0);
    let r = bounding_radius(p);
    let i_min = p
        .body
        .inertia_kgm2
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    (stiffest * (1.0 / p.body.mass_kg + r * r / i_min)).sqrt()
}

/// How far the vehicle reaches below its center of mass at attitude `q` (m): the depth of the
/// lowest point of its parts.
pub fn depth_below_center(p: &VehicleParams, q: &nalgebra::UnitQuaternion<f64>) -> f64 {
    let qf: Quat = q.cast::<f32>().into();
    let at = Pose::from_parts(Vec3::ZERO, qf);
    build_parts(p)
        .iter()
        .flat_map(|part| &part.primitives)
        .map(|prim| -f64::from(prim.shape.compute_aabb(&(at * prim.pose_body)).mins.z))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Force and torque of the rotors on the body, body frame, for delivered thrusts (N).
///
/// Each rotor pushes along body z at its hub; its reaction torque about z is
/// `-spin * k_m * T` (a counter-clockwise propeller turns the body clockwise).
pub fn rotor_wrench(p: &VehicleParams, thrusts: &[f64; 4]) -> (Vector3<f64>, Vector3<f64>) {
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    for ((&t, hub), spin) in thrusts
        .iter()
        .zip(&p.rotors.positions_m)
        .zip(&p.rotors.spin)
    {
        let f = Vector3::new(0.0, 0.0, t);
        force += f;
        torque += Vector3::from(*hub).cross(&f);
        torque.z -= spin.sign() * p.motor.yaw_moment_per_thrust_m * t;
    }
    (force, torque)
}

/// Drag force in the body frame for the body-frame air-relative velocity (m/s), with the rotors
/// turning at `rotor_speed_sum` rad/s together ([`rotor_speed_sum`]).
pub fn drag_body(p: &VehicleParams, v_body: &Vector3<f64>, rotor_speed_sum: f64) -> Vector3<f64> {
    let c1 = Vector3::from(p.drag.linear_n_per_mps);
    let c2 = Vector3::from(p.drag.quadratic_n_per_mps2);
    let kr = Vector3::from(p.drag.rotor_kg_per_rad);
    Vector3::from_fn(|i, _| {
        -((c1[i] + kr[i] * rotor_speed_sum) * v_body[i] + c2[i] * v_body[i].abs() * v_body[i])
    })
}

/// The propellers' summed speed (rad/s) while they deliver `thrusts` (N), from `T = k_f ω²`: a
/// struck propeller turns as slowly as the thrust it is short of says, a broken or stopped one
/// not at all. Zero where the vehicle has no rotor drag (nothing needs the speeds then).
pub fn rotor_speed_sum(p: &VehicleParams, thrusts: &[f64; 4]) -> f64 {
    let kf = p.rotors.thrust_coefficient_n_per_radps2;
    if p.drag.rotor_kg_per_rad == [0.0; 3] || kf <= 0.0 {
        return 0.0;
    }
    thrusts.iter().map(|t| (t.max(0.0) / kf).sqrt()).sum()
}

/// The full inertia tensor about the center of mass, body frame (kg m²).
pub fn inertia_matrix(p: &VehicleParams) -> Matrix3<f64> {
    let [ixx, iyy, izz] = p.body.inertia_kgm2;
    let [ixy, ixz, iyz] = p.body.inertia_products_kgm2;
    Matrix3::new(ixx, -ixy, -ixz, -ixy, iyy, -iyz, -ixz, -iyz, izz)
}

pub(crate) fn to_vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

pub(crate) fn from_vec3(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}
