//! Transport delay: items come out a fixed number of ticks after they went in.

use std::collections::VecDeque;

/// A FIFO that releases each item `delay_ticks` ticks after it was pushed.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    delay_ticks: u64,
    queue: VecDeque<(u64, T)>,
}

impl<T> DelayLine<T> {
    /// A delay line of `delay_ticks` ticks (0 releases on the same tick).
    pub fn new(delay_ticks: u64) -> Self {
        Self {
            delay_ticks,
            queue: VecDeque::new(),
        }
    }

    /// Put `item` in at `tick`.
    pub fn push(&mut self, tick: u64, item: T) {
        self.queue.push_back((tick + self.delay_ticks, item));
    }

    /// Take the next item due at or before `tick`, if any (call until `None`).
    pub fn pop_due(&mut self, tick: u64) -> Option<T> {
        if self.queue.front().is_some_and(|(due, _)| *due <= tick) {
            self.queue.pop_front().map(|(_, x)| x)
        } else {
            None
        }
    }

    /// The delay in ticks.
    pub fn delay_ticks(&self) -> u64 {
        self.delay_ticks
    }
}

/// Ticks of a delay in seconds at physics step `dt`, rounded to the nearest tick.
pub fn ticks(delay_s: f64, dt: f64) -> u64 {
    (delay_s / dt).round().max(0.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn releases_after_the_delay() {
        let mut d = DelayLine::new(3);
        d.push(10, 'a');
        d.push(11, 'b');
        assert_eq!(d.pop_due(12), None);
        assert_eq!(d.pop_due(13), Some('a'));
        assert_eq!(d.pop_due(13), None);
        assert_eq!(d.pop_due(14), Some('b'));
    }
}
