//! Judging a step's fits: the candidate carried on, withdrawn or replaced, its declaration on
//! the slow, quiet or reaction path, and its confirmation (see the parent module).

use super::{
    FaultDetector, HOLD_COS, MAX_LOSS, ReactionConfig, RotorFault, Streak, WITHDRAW_AFTER_S,
};

impl FaultDetector {
    /// The reaction path's streak of rotor `i`, the candidate since `since`, once it has held
    /// its persistence at `t`: the reaction path's config and (the streak's start, the rotor's
    /// mean modelled thrust over its steps). Every conclusive step of the rotor's since the
    /// start felt no motor's reaction.
    fn no_reaction(&self, i: usize, since: f64, t: f64) -> Option<(ReactionConfig, (f64, f64))> {
        let least = self.reaction.map_or(f64::INFINITY, |r| r.0);
        let unloaded_since = self
            .unloaded
            .filter(|u| u.rotor == i && u.since >= since && u.mean_loss() >= least - 1e-12)
            .map(|u| (u.since, u.mean_thrust()));
        self.cfg
            .reaction
            .zip(unloaded_since)
            .filter(|(r, (s, _))| t - s >= r.persistence_s - 1e-9)
    }

    /// Declare the candidate at `t` where its reaction path's streak has held (every
    /// conclusive step of its since the streak began felt no motor's reaction) and its
    /// conclusive steps span a residual window at least (one window's worth of evidence, not
    /// one step's carried over the steps that say nothing); nothing once a rotor is declared.
    fn declare_if_unloaded(&mut self, t: f64) {
        if let Some((i, since, ..)) = self.candidate
            && let Some((_, (start, _))) = self.no_reaction(i, since, t)
            && self
                .unloaded
                .is_some_and(|u| u.last - start >= self.cfg.window_s - 1e-9)
        {
            self.declare(t);
        }
    }

    /// Declare the candidate at `t`, with its mean loss; nothing once a rotor is declared.
    fn declare(&mut self, t: f64) {
        if let (None, Some((rotor, _, sum, k, _))) = (self.fault, self.candidate) {
            self.fault = Some(RotorFault {
                rotor,
                t,
                loss: sum / f64::from(k),
            });
        }
    }

    /// Whether a rotor's fit (loss, cosine) explains the residual.
    pub(super) fn explains(&self, (loss, cos): (f64, f64)) -> bool {
        cos >= self.cos_max && loss >= self.cfg.min_loss && loss <= MAX_LOSS
    }

    /// Whether a fit (loss, cosine) at `t` points at its rotor (within `max_angle_deg`) with
    /// more missing than a rotor can give (`MAX_LOSS`), while the accelerometer feels no push
    /// (the mean body-xy specific force over the quiet path's touch window under its
    /// `contact_mps2`): a contact pressing on the airframe could give that torque, a rotor
    /// delivering could not. Never without the quiet path.
    fn more_than_it_gives(&self, t: f64, (loss, cos): (f64, f64)) -> bool {
        loss > MAX_LOSS
            && cos >= self.cos_max
            && self
                .cfg
                .quiet
                .zip(self.touch.as_ref())
                .is_some_and(|(q, tt)| tt.mean_push(t - tt.window, t) < q.contact_mps2)
    }

    /// Whether the candidate's fit (loss, cosine) can keep it the candidate: the loss as for
    /// naming it, the residual within the wider of [`HOLD_COS`] and `max_angle_deg`.
    fn holds(&self, (loss, cos): (f64, f64)) -> bool {
        cos >= HOLD_COS.min(self.cos_max) && loss >= self.cfg.min_loss && loss <= MAX_LOSS
    }

    /// One step's fits (`None`: inconclusive for that rotor) carried into the candidate, the
    /// declaration and the confirmation.
    pub(super) fn judge(
        &mut self,
        t: f64,
        fits: &[Option<(f64, f64)>; 4],
        unloaded: &[bool; 4],
        modelled: &[f64; 4],
    ) {
        // The rotor that explains the residual best, among those that explain it.
        let best = (0..4)
            .filter_map(|i| {
                fits[i]
                    .filter(|f| self.explains(*f))
                    .map(|(l, c)| (i, l, c))
            })
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|b| (b.0, b.1));
        // The candidate's own step, when it is conclusive and still holds it, carries it on;
        // an inconclusive one neither carries it on nor breaks it, unless another rotor
        // explains the residual and the candidate is not declared yet.
        let step = match self.candidate.map(|c| c.0) {
            Some(c) => match fits[c] {
                // Between naming's angle and the hold's, only while no other rotor explains
                // the residual: in a tumble two signatures can lie nearer than 90°.
                Some(f) if self.explains(f) || (self.holds(f) && best.is_none()) => {
                    self.failing_since = None;
                    Some((c, f.0))
                }
                // Pointing at the declared rotor with more missing than it can give, and no
                // push felt: the step does not show it delivering (a stalled neighbour or the
                // model's errors add the rest), so it says nothing of it.
                Some(f) if self.fault.is_some() && self.more_than_it_gives(t, f) => return,
                // A declared rotor is withdrawn once its own steps have not explained the
                // residual for `WITHDRAW_AFTER_S` (steps that say nothing of it between them
                // do not end that).
                Some(_)
                    if self.fault.is_some()
                        && t - *self.failing_since.get_or_insert(t) < WITHDRAW_AFTER_S - 1e-9 =>
                {
                    return;
                }
                Some(_) => {
                    self.withdraw();
                    best
                }
                None if self.fault.is_some() => return,
                None => {
                    if best.is_some() {
                        self.withdraw();
                    } else {
                        // A step that says nothing of the candidate does not break the
                        // reaction path's streak: it is declared once that has held.
                        self.declare_if_unloaded(t);
                    }
                    best
                }
            },
            None => best,
        };
        let Some((i, loss)) = step else {
            return;
        };
        // No motor's reaction felt at any of the candidate's steps since: no motor is driving
        // a stalled propeller of that rotor back.
        self.unloaded = match self.unloaded {
            Some(u) if u.rotor == i && unloaded[i] => Some(Streak {
                last: t,
                steps: u.steps + 1,
                thrust: u.thrust + modelled[i],
                loss: u.loss + loss,
                ..u
            }),
            _ if unloaded[i] => Some(Streak {
                rotor: i,
                since: t,
                last: t,
                steps: 1,
                thrust: modelled[i],
                loss,
            }),
            _ => None,
        };
        let (since, sum, k, thrust) = match self.candidate {
            Some((c, since, sum, k, thrust)) if c == i => {
                (since, sum + loss, k + 1, thrust.min(modelled[i]))
            }
            _ => (t, loss, 1, modelled[i]),
        };
        self.candidate = Some((i, since, sum, k, thrust));
        // No touch felt, from a touch's longest shortfall before the rotor first explained
        // the residual until now, that could have taken the spin it is missing: no touch
        // stalled it.
        let quiet = self.rules_out_a_touch(since, t, thrust);
        let no_reaction = self.no_reaction(i, since, t);
        if quiet || no_reaction.is_some() || t - since >= self.cfg.persistence_s - 1e-9 {
            self.declare(t);
        }
        // No reaction felt, and no more thrust missing on body z over those steps than this
        // rotor's whole thrust (its mean over them, and the model's errors): no stalled
        // propeller is being driven back, this one's or a neighbour's.
        let reaction_confirms = no_reaction.is_some_and(|(r, (s, mean))| {
            r.confirm
                && self
                    .touch
                    .as_ref()
                    .is_some_and(|tt| tt.shortfall_rise(s, t, 0.0) <= MAX_LOSS * mean / self.mass)
        });
        if self.fault.is_some()
            && (quiet || reaction_confirms || t - since >= self.cfg.respond_after_s - 1e-9)
        {
            self.confirmed = Some(t);
        }
    }
}
