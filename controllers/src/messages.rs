//! Typed messages: the only things that cross between the simulated world and the stack.
//!
//! All vectors are `f64`. Frames are in the names: `_world` is the Z-up world frame, `_body` the
//! FLU body frame; `q_world_body` rotates body vectors into the world frame.

use nalgebra::{UnitQuaternion, Vector3};

/// One IMU sample as the flight computer receives it (after filtering, sampling and latency).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time the sample was taken on the vehicle (s).
    pub t: f64,
    /// Specific force in the body frame (m/s²); +9.81 on z when level at rest.
    pub accel_body: Vector3<f64>,
    /// Angular rate in the body frame (rad/s).
    pub gyro_body: Vector3<f64>,
}

/// One motion-capture sample (pose and velocity), as delivered after its latency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// Time the pose was measured (s).
    pub t: f64,
    /// Position of the vehicle's center of mass in the world frame (m).
    pub pos_world: Vector3<f64>,
    /// Velocity in the world frame (m/s).
    pub vel_world: Vector3<f64>,
    /// Attitude, body to world.
    pub q_world_body: UnitQuaternion<f64>,
}

/// Where the mission wants the vehicle now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Target position, world frame (m).
    pub pos_world: Vector3<f64>,
    /// Feed-forward velocity, world frame (m/s).
    pub vel_world: Vector3<f64>,
    /// Feed-forward acceleration, world frame (m/s²).
    pub acc_world: Vector3<f64>,
    /// Target yaw (rad).
    pub yaw: f64,
}

/// What the off-board stack sends over the radio link to a low-level vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeTarget {
    /// Collective thrust per unit mass along body z (m/s²).
    pub thrust_acc: f64,
    /// Desired attitude, body to world.
    pub q_world_body: UnitQuaternion<f64>,
}

/// What the off-board stack sends over the radio link to a velocity-command vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityTarget {
    /// Desired velocity, world frame (m/s).
    pub vel_world: Vector3<f64>,
    /// Desired yaw rate (rad/s).
    pub yaw_rate: f64,
}

/// A command crossing the radio link, off board to on board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkCommand {
    /// Thrust and attitude, for a low-level vehicle (Crazyflie).
    Attitude(AttitudeTarget),
    /// Velocity, for a vehicle with a closed internal controller (Tello).
    Velocity(VelocityTarget),
    /// Motors off, for a low-level vehicle: the Crazyflie's stop setpoint (cflib's
    /// `Commander.send_stop_setpoint`). The flight computer stops the motors and resets its
    /// loops until the next attitude command, whatever the attitude error (a zero thrust in an
    /// attitude command is not a stop: the mixer still serves roll and pitch with it).
    Stop,
}

impl LinkCommand {
    /// The collective thrust per unit mass it commands (m/s²): an attitude command's, none for
    /// a stop (0), nothing for a velocity command.
    pub fn thrust_acc(&self) -> Option<f64> {
        match self {
            Self::Attitude(a) => Some(a.thrust_acc),
            Self::Stop => Some(0.0),
            Self::Velocity(_) => None,
        }
    }
}

/// Thrust command per rotor (N), from the on-board mixer to the motors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorCommand(pub [f64; 4]);
