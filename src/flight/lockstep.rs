//! Flights stepped in lockstep: one rapier pipeline integrates all their bodies.

use fcr_sim::Lockstep;

use super::{Flight, Pending};

/// Flights stepped together, a tick at a time: their bodies are integrated by one rapier
/// pipeline ([`Lockstep`]), which shares its fixed cost per step among them. Every flight flies
/// as it would alone, bit for bit (tested); one stepped at another dt than the first flight's
/// is stepped alone.
pub struct Flights {
    lockstep: Option<Lockstep>,
    flights: Vec<Flight>,
    pending: Vec<Option<Pending>>,
}

impl Default for Flights {
    fn default() -> Self {
        Self::new()
    }
}

impl Flights {
    /// No flights yet.
    pub fn new() -> Self {
        Self {
            lockstep: None,
            flights: Vec::new(),
            pending: Vec::new(),
        }
    }

    /// Add a flight (it has not been stepped by anyone else, or is stepped alone from now on).
    pub fn push(&mut self, mut flight: Flight) {
        let lockstep = self
            .lockstep
            .get_or_insert_with(|| Lockstep::new(flight.dt));
        lockstep.join(&mut flight.world);
        self.flights.push(flight);
        self.pending.push(None);
    }

    /// The flights, in the order they were added (less those removed).
    pub fn flights(&self) -> &[Flight] {
        &self.flights
    }

    /// Flight `i`, to command or interrupt between ticks.
    pub fn get_mut(&mut self, i: usize) -> Option<&mut Flight> {
        self.flights.get_mut(i)
    }

    /// Number of flights.
    pub fn len(&self) -> usize {
        self.flights.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.flights.is_empty()
    }

    /// Advance every flight that is not finished one tick.
    pub fn step(&mut self) {
        self.step_where(|_| true);
    }

    /// Advance the flights `i` with `selected(i)` that are not finished one tick; the others
    /// stay where they are.
    pub fn step_where(&mut self, selected: impl Fn(usize) -> bool) {
        let Some(lockstep) = self.lockstep.as_mut() else {
            return;
        };
        for (i, (f, p)) in self.flights.iter_mut().zip(&mut self.pending).enumerate() {
            *p = if selected(i) {
                f.begin_tick(Some(lockstep))
            } else {
                None
            };
            match p {
                // Left out, or finished: its body stays where it is.
                None => lockstep.park(&mut f.world),
                Some(_) if !f.world.in_lockstep() => f.world.integrate(),
                Some(_) => {}
            }
        }
        lockstep.step();
        for (f, p) in self.flights.iter_mut().zip(&mut self.pending) {
            match p.take() {
                Some(p) => f.end_tick(p, Some(lockstep)),
                // A finished flight stays parked until it leaves.
                None if !f.finished() => lockstep.unpark(&mut f.world),
                None => {}
            }
        }
    }

    /// Put `flight` in the place of flight `i` (an episode's reset); returns the one it
    /// replaces, which can be stepped alone again.
    ///
    /// # Panics
    /// If there is no flight `i`.
    pub fn replace(&mut self, i: usize, mut flight: Flight) -> Flight {
        let lockstep = self
            .lockstep
            .get_or_insert_with(|| Lockstep::new(flight.dt));
        let mut old = std::mem::replace(&mut self.flights[i], {
            lockstep.join(&mut flight.world);
            flight
        });
        self.pending[i] = None;
        if old.world.in_lockstep() {
            lockstep.leave(&mut old.world);
        }
        old
    }

    /// Take out flight `i` (the last one takes its place); it can be stepped alone again.
    pub fn swap_remove(&mut self, i: usize) -> Flight {
        let mut f = self.flights.swap_remove(i);
        self.pending.swap_remove(i);
        if f.world.in_lockstep()
            && let Some(l) = self.lockstep.as_mut()
        {
            l.leave(&mut f.world);
        }
        f
    }
}
