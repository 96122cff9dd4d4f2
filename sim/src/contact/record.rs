//! The contact record: each contact of a vehicle part with an obstacle, opened at its first
//! touch and closed once it has been apart for [`END_HOLD_S`] (see the parent module).

use super::{
    Active, BodyState, ContactModel, ContactRecord, END_HOLD_S, FirstTouch, MIN_APPROACH_SPEED,
};
use crate::vehicle::PartKind;

impl ContactModel {
    /// Carry the contact of part `ip` with obstacle `io` over a step at `t` (of `dt`):
    /// `touching` now, first touching at `first_touch` where it began this step, with the
    /// step's normal `force` (N) and deepest `depth` (m).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn update_record(
        &mut self,
        t: f64,
        dt: f64,
        ip: usize,
        io: usize,
        kind: PartKind,
        body: &BodyState,
        touching: bool,
        first_touch: Option<FirstTouch>,
        force: f64,
        depth: f64,
    ) {
        let slot = &mut self.active[ip][io];
        match (slot.as_mut(), touching) {
            (Some(a), true) => {
                a.last_touch = t;
                let r = &mut self.records[a.record];
                r.peak_force = r.peak_force.max(force);
                r.impulse += force * dt;
                r.max_penetration = r.max_penetration.max(depth);
            }
            (Some(a), false) => {
                if t - a.last_touch >= END_HOLD_S {
                    self.records[a.record].t_end = Some(a.last_touch);
                    *slot = None;
                    self.n_active -= 1;
                }
            }
            (None, true) => {
                let (point, normal, v_n) = first_touch.expect("touching implies a contact point");
                self.records.push(ContactRecord {
                    obstacle: io,
                    part: kind,
                    t_start: t,
                    t_end: None,
                    point: point.into(),
                    normal: normal.into(),
                    speed: body.vel.norm(),
                    normal_speed: v_n,
                    peak_force: force,
                    impulse: force * dt,
                    max_penetration: depth,
                });
                *slot = Some(Active {
                    record: self.records.len() - 1,
                    v_in: v_n.max(MIN_APPROACH_SPEED),
                    last_touch: t,
                    compressing: true,
                });
                self.n_active += 1;
            }
            (None, false) => {}
        }
    }
}
