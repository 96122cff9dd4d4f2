//! Transport delay: items come out a fixed number of ticks after they went in.

use std::collections::VecDeque;

/// A FIFO that releases each item `delay_ticks` ticks after it was pushed.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    delay_ticks: u64,
    queue: VecDeque<(u64, T)>,
    /// The tick the front item is due at (`u64::MAX` when empty): the check made every tick
    /// reads this, not the queue's buffer.
    front_due: u64,
}

impl<T> DelayLine<T> {
    /// A delay line of `delay_ticks` ticks (0 releases on the same tick).
    pub fn new(delay_ticks: u64) -> Self {
        Self {
            delay_ticks,
            queue: VecDeque::new(),
            front_due: u64::MAX,
        }
    }

    /// Put `item` in at `tick`.
    pub fn push(&mut self, tick: u64, item: T) {
        let due = tick + self.delay_ticks;
        if self.queue.is_empty() {
            self.front_due = due;
        }
        self.queue.push_back((due, item));
    }

    /// Take the next item due at or before `tick`, if any (call until `None`).
    pub fn pop_due(&mut self, tick: u64) -> Option<T> {
        if self.front_due > tick {
            return None;
        }
        let (_, x) = self.queue.pop_front()?;
        self.front_due = self.queue.front().map_or(u64::MAX, |(due, _)| *due);
        Some(x)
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
        assert_eq!(d.pop_due(100), None);
    }

    #[test]
    fn items_due_together_come_out_in_order_and_refilling_works() {
        let mut d = DelayLine::new(0);
        d.push(5, 1);
        d.push(5, 2);
        d.push(7, 3);
        assert_eq!(d.pop_due(4), None);
        assert_eq!(d.pop_due(6), Some(1));
        assert_eq!(d.pop_due(6), Some(2));
        assert_eq!(d.pop_due(6), None);
        assert_eq!(d.pop_due(7), Some(3));
        assert_eq!(d.pop_due(7), None);
        d.push(9, 4);
        assert_eq!(d.pop_due(8), None);
        assert_eq!(d.pop_due(9), Some(4));
    }
}
