//! Multi-rate scheduling from one tick counter (the `RATE_DO_EXECUTE` idiom of the Crazyflie).

/// A task's schedule in ticks: due on every `n`-th tick of the loop, counted from tick 0.
///
/// The divisor is rounded; configuration validation guarantees that rates divide the loop rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Every(u64);

impl Every {
    /// A task running at `rate_hz` in a loop running at `loop_hz` (at least every tick).
    pub fn new(loop_hz: f64, rate_hz: f64) -> Self {
        Self((loop_hz / rate_hz).round().max(1.0) as u64)
    }

    /// Whether the task is due on `tick`.
    #[inline]
    pub fn due(self, tick: u64) -> bool {
        tick.is_multiple_of(self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn divides_the_loop_rate() {
        let n = (0..1000)
            .filter(|&k| Every::new(1000.0, 100.0).due(k))
            .count();
        assert_eq!(n, 100);
        let half = Every::new(1000.0, 500.0);
        assert!(half.due(0) && !half.due(1) && half.due(2));
        let every = Every::new(1000.0, 333.0);
        assert!((0..30).all(|k| every.due(k) == (k % 3 == 0)));
        assert!((0..5).all(|k| Every::new(1000.0, 4000.0).due(k)));
    }
}
