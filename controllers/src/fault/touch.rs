//! The quiet path's accelerometer record (see the parent module): the mean body-xy specific
//! force over a sliding window, and the thrust's shortfall on body z.

use nalgebra::{Vector2, Vector3};

/// The quiet path's accelerometer record: the mean body-xy specific force over a sliding
/// window (a touch's), and the body-z specific force the modelled rotor thrusts give less the
/// one felt (a lost rotor's shortfall).
#[derive(Debug, Clone)]
pub(super) struct TouchTest {
    pub(super) window: f64,
    /// How long the record reaches back (s).
    history_s: f64,
    /// How long the window means are kept (s).
    keep: f64,
    /// The times of the samples of the last `history_s` (s), apart from what was felt at them
    /// (`felt`): the record is walked from its oldest end at every sample, and times alone
    /// are four to a cache line where whole records are one.
    times: std::collections::VecDeque<f64>,
    /// (body-xy velocity change since the first sample, integral of the thrust's shortfall
    /// since then) at each of `times`.
    felt: std::collections::VecDeque<(Vector2<f64>, f64)>,
    velocity: Vector2<f64>,
    /// Integral of the body-z specific force the modelled rotor thrusts give, less the one
    /// felt (m/s).
    shortfall: f64,
    /// The modelled rotor thrusts' specific force (m/s², the last rate step's).
    pub(super) modelled: Option<f64>,
    /// (t, size of the mean body-xy specific force over the window ending at t) of the last
    /// `keep` seconds, where it reached `floor`.
    means: std::collections::VecDeque<(f64, f64)>,
    /// The smallest bound the means are held to (m/s²): smaller ones are not kept.
    floor: f64,
    /// Index in `times` of the window's start: the last record at or before `t - window`.
    lag: usize,
    /// Whether a whole window has been felt.
    windowed: bool,
}

impl TouchTest {
    /// A record over windows of `window` reaching `history_s` back, keeping the means of
    /// the last `keep` seconds that reach `floor` (m/s²).
    pub(super) fn new(window: f64, history_s: f64, keep: f64, floor: f64) -> Self {
        Self {
            window,
            history_s: history_s.max(window),
            keep,
            times: std::collections::VecDeque::new(),
            felt: std::collections::VecDeque::new(),
            velocity: Vector2::zeros(),
            shortfall: 0.0,
            modelled: None,
            means: std::collections::VecDeque::new(),
            floor,
            lag: 0,
            windowed: false,
        }
    }

    /// The record of the last sample at or before `t` (the first one if none).
    fn at(&self, t: f64) -> (f64, Vector2<f64>, f64) {
        let i = self
            .times
            .partition_point(|&s| s <= t + 1e-9)
            .saturating_sub(1);
        let (v, s) = self.felt[i];
        (self.times[i], v, s)
    }

    /// The size of the mean body-xy specific force from `a` to `b` (m/s²).
    pub(super) fn mean_push(&self, a: f64, b: f64) -> f64 {
        if self.times.is_empty() {
            return f64::INFINITY;
        }
        let (x, y) = (self.at(a), self.at(b));
        if y.0 > x.0 {
            (y.1 - x.1).norm() / (y.0 - x.0)
        } else {
            f64::INFINITY
        }
    }

    /// The thrust's mean shortfall (m/s²) from `a` to `b`, less its mean over the `baseline`
    /// seconds before `a`: what the rotors stopped giving.
    pub(super) fn shortfall_rise(&self, a: f64, b: f64, baseline: f64) -> f64 {
        if self.times.is_empty() {
            return 0.0;
        }
        let mean = |x: (f64, Vector2<f64>, f64), y: (f64, Vector2<f64>, f64)| {
            if y.0 > x.0 {
                (y.2 - x.2) / (y.0 - x.0)
            } else {
                0.0
            }
        };
        let (a0, a1, b1) = (self.at(a - baseline), self.at(a), self.at(b));
        mean(a1, b1) - mean(a0, a1)
    }

    /// One accelerometer sample at `t` (specific force, body frame).
    pub(super) fn on_sample(&mut self, t: f64, f: &Vector3<f64>) {
        let Some(modelled) = self.modelled else {
            return;
        };
        if let Some(&t0) = self.times.back() {
            if t <= t0 {
                return;
            }
            self.velocity += Vector2::new(f.x, f.y) * (t - t0);
            self.shortfall += (modelled - f.z) * (t - t0);
        }
        self.times.push_back(t);
        self.felt.push_back((self.velocity, self.shortfall));
        while self
            .times
            .get(1)
            .is_some_and(|&s| t - s >= self.history_s - 1e-9)
        {
            self.times.pop_front();
            self.felt.pop_front();
            self.lag = self.lag.saturating_sub(1);
        }
        // The window's start, as `at(t - window)` finds it.
        let start = t - self.window + 1e-9;
        while self.times.get(self.lag + 1).is_some_and(|&s| s <= start) {
            self.lag += 1;
        }
        let (t0, v0) = (self.times[self.lag], self.felt[self.lag].0);
        if t - t0 < self.window - 1e-9 {
            return;
        }
        self.windowed = true;
        let (d, span) = (self.velocity - v0, t - t0);
        if d.norm_squared() >= (self.floor * span).powi(2) {
            self.means.push_back((t, d.norm() / span));
        }
        while self.means.front().is_some_and(|c| t - c.0 > self.keep) {
            self.means.pop_front();
        }
        self.prefetch_next();
    }

    /// The records the next sample reads first, written a window and a history ago: the
    /// history's second time, the window's next start and what was felt there.
    fn prefetch_next(&self) {
        for r in [self.times.get(2), self.times.get(self.lag + 1)]
            .into_iter()
            .flatten()
        {
            crate::hint::prefetch(r);
        }
        if let Some(r) = self.felt.get(self.lag + 1) {
            crate::hint::prefetch(r);
        }
    }

    /// Whether every window's mean body-xy specific force from `from` to `now` stayed under
    /// `bound` (m/s²), with samples coming in.
    pub(super) fn quiet(&self, from: f64, now: f64, bound: f64) -> bool {
        // The horizon may reach back before the flight began, when nothing was touched.
        let running = self.windowed && self.times.back().is_some_and(|&s| now - s <= self.window);
        running
            && self
                .means
                .iter()
                .all(|&(t, c)| t < from - 1e-9 || c < bound)
    }
}
