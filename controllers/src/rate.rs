//! Multi-rate scheduling from one tick counter (the `RATE_DO_EXECUTE` idiom of the Crazyflie).

/// True when a task running at `rate_hz` is due on `tick` of a loop running at `loop_hz`.
///
/// The divisor is rounded; configuration validation guarantees that rates divide the loop rate.
pub fn due(tick: u64, loop_hz: f64, rate_hz: f64) -> bool {
    let div = (loop_hz / rate_hz).round().max(1.0) as u64;
    tick.is_multiple_of(div)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn divides_the_loop_rate() {
        let n = (0..1000).filter(|&k| due(k, 1000.0, 100.0)).count();
        assert_eq!(n, 100);
        assert!(due(0, 1000.0, 500.0) && !due(1, 1000.0, 500.0) && due(2, 1000.0, 500.0));
    }
}
