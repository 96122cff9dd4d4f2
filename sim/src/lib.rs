//! The physical world of fly-crash-recover, on rapier3d and parry3d.
//!
//! What goes in: vehicle and world parameters ([`params`], [`world::ObstacleSpec`]), rotor
//! thrust commands, and velocity commands for vehicles with a closed internal controller.
//! What comes out: true state, ground-truth contacts ([`contact`]), and sensor samples
//! ([`sensors`]) as the typed messages the stack consumes.
//!
//! - [`params`]: vehicle parameters with units (one TOML file per vehicle).
//! - [`world`]: the rapier world: ground, poles, walls, one vehicle; one call per physics step.
//! - [`vehicle`]: the airframe as a rigid body and its parts as colliders; rotor wrench, drag.
//! - [`motor`]: first-order motor lag, thrust limits, prop-strike thrust loss.
//! - [`contact`]: compliant (Hunt-Crossley) contact forces and ground-truth contact records.
//! - [`sensors`]: IMU and motion capture.
//! - [`internal`]: the closed internal velocity controller of velocity-command vehicles.
//! - [`delay`]: transport delay lines; [`rng`]: seeded random streams split per consumer.
//!
//! Conventions: world Z up, body FLU, quaternions rotate body to world, SI units. Simulation
//! time is the tick count times dt.

pub mod contact;
pub mod delay;
pub mod internal;
pub mod motor;
pub mod params;
pub mod rng;
pub mod sensors;
pub mod strict;
pub mod vehicle;
pub mod world;

pub use params::VehicleParams;
pub use world::{Lockstep, ObstacleKind, ObstacleSpec, World};

/// Standard gravity (m/s²).
pub const GRAVITY: f64 = 9.81;
