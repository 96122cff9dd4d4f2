//! fly-crash-recover: a physics testbed for quadrotor collision detection and recovery.
//!
//! This crate is the orchestration around the two engines: it reads scenario and vehicle files
//! ([`config`]), runs the closed loop of [`fcr_sim`] (the physical world) and
//! [`fcr_controllers`] (the flight stack) ([`closed_loop`]), and reports outcomes
//! ([`outcome`]) and benchmarks ([`bench`]). The `fcr` binary is its command line.

pub mod bench;
pub mod calibration;
pub mod calibration_report;
pub mod closed_loop;
pub mod config;
pub mod error;
pub mod files;
pub mod flight;
pub mod flight_log;
pub mod outcome;
pub mod print;
pub mod reach;
pub mod reconstruct;
pub mod replay;
pub mod reproduce;
pub mod sweep;
pub mod viz;

pub use closed_loop::{NoObserver, Observer, TickView, run};
pub use config::{Scenario, load_scenario};
pub use error::InputError;
pub use flight::{ExternalCommand, Flight, Flights, Observation};
pub use outcome::Outcome;
