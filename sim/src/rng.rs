//! Seeded random streams, one per consumer, so that adding a consumer changes no other stream.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod ziggurat;
pub use ziggurat::{standard_normal, uniform01};

/// The consumers of randomness in a run. Each gets its own ChaCha stream of the run's seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// IMU noise and bias walks.
    Imu = 1,
    /// Motion-capture noise and dropouts.
    Mocap = 2,
    /// Wind and gusts.
    Disturbance = 3,
    /// Monte Carlo parameter sampling.
    MonteCarlo = 4,
    /// Airframe vibration seen by the IMU.
    Vibration = 5,
}

/// The random generator of one consumer in a run with `seed`.
pub fn stream(seed: u64, which: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(which as u64);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, Stream::Imu).random();
        let b: u64 = stream(7, Stream::Imu).random();
        let c: u64 = stream(7, Stream::Mocap).random();
        let d: u64 = stream(8, Stream::Imu).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
