//! Flight and recovery stack of fly-crash-recover.
//!
//! Plain math on [`nalgebra`], no physics engine: this crate could run on a flight computer. It
//! sees timestamped sensor samples ([`messages`]) and returns commands, nothing else; no ground
//! truth and no rapier type ever enters it.
//!
//! The parts, in the order a sample flows through them (compare the Crazyflie stabilizer loop):
//! - [`mission`]: go-to-goal through waypoints at a cruise speed, as a [`messages::Setpoint`].
//! - [`position`]: position PID -> collective thrust and attitude target (100 Hz, off board).
//! - [`estimator`]: on-board attitude estimate from the gyro, corrected by mocap attitude.
//! - [`attitude`]: attitude P -> body-rate PID -> torque (500 Hz / 1 kHz, on board).
//! - [`mixer`]: collective thrust and torques -> four rotor thrusts, with saturation handling.
//! - [`fault`]: which rotor lost its thrust, from the gyro and the rotor commands (on board).
//! - [`stack`]: the two stacks that wire these together, one for low-level vehicles
//!   (rotor commands) and one for velocity-command vehicles such as the Tello.
//!
//! Frames: world is Z up, body is FLU; `q_world_body` rotates body vectors into the world frame.

pub mod apf;
pub mod attitude;
pub mod config;
pub mod detector;
pub mod estimator;
pub mod fault;
pub mod hint;
pub mod messages;
pub mod mission;
pub mod mixer;
pub mod pid;
pub mod poc;
pub mod position;
pub mod rate;
pub mod recovery;
pub mod spin;
pub mod stack;

pub use config::StackConfig;
pub use messages::*;

/// Standard gravity used by the stack (m/s²).
pub const GRAVITY: f64 = 9.81;
