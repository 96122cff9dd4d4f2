//! The recording's events and markers: detections, broken rotors and the fault, contacts, and
//! the end of the run.

use nalgebra::Vector3;
use rerun::RecordingStream;

use super::{RED, RerunRecorder, f3};
use crate::closed_loop::TickView;
use crate::outcome::Outcome;

/// A marker at a rotor's hub and its line in the events.
struct RotorMark {
    entity: String,
    at: [f32; 3],
    radius: f32,
    color: [u8; 3],
    label: String,
    event: String,
    level: &'static str,
}

fn mark_rotor(rec: &RecordingStream, m: &RotorMark) -> rerun::RecordingStreamResult<()> {
    rec.log(
        m.entity.as_str(),
        &rerun::Points3D::new([m.at])
            .with_radii([m.radius])
            .with_colors([m.color])
            .with_labels([m.label.as_str()]),
    )?;
    rec.log(
        "events",
        &rerun::TextLog::new(m.event.as_str()).with_level(m.level),
    )
}

impl RerunRecorder {
    /// The detector's statistics and its detections, with their points of collision.
    pub(super) fn log_detections(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        let s = v.state;
        if let Some((r, (th_xy, th_z))) = v.detector {
            self.detector.t.push(s.t);
            self.detector.push(0, &[r.xy, r.z.abs()]);
            self.detector.push(1, &[th_xy, th_z]);
        }
        for d in v.detections {
            self.rec.set_duration_secs("sim_time", d.t);
            let k = self.detections_logged;
            self.detections_logged += 1;
            if let Some(p) = d.poc {
                self.rec.log(
                    format!("world/poc/{k}"),
                    &rerun::Points3D::new([f3(&p)])
                        .with_radii([0.008])
                        .with_colors([[40u8, 120, 255]])
                        .with_labels([format!("POC {k}")]),
                )?;
                // The repulsive field of eq. (9)-(10) reaches rho0 around the point.
                let ring: Vec<[f32; 3]> = (0..=48)
                    .map(|i| {
                        let a = std::f64::consts::TAU * i as f64 / 48.0;
                        f3(&(p + Vector3::new(a.cos(), a.sin(), 0.0) * self.rho0))
                    })
                    .collect();
                self.rec.log(
                    format!("world/poc/{k}/repulsive_field"),
                    &rerun::LineStrips3D::new([ring])
                        .with_radii([0.002])
                        .with_colors([[40u8, 120, 255]]),
                )?;
            }
            self.rec.log(
                "events",
                &rerun::TextLog::new(format!(
                    "t={:.3} s DETECTION ({}): {:.1} > {:.1}",
                    d.t, d.test, d.residual, d.threshold
                ))
                .with_level(rerun::TextLogLevel::WARN),
            )?;
        }
        Ok(())
    }

    /// Broken rotors and the fault detector's verdict, marked at the rotor's hub.
    pub(super) fn log_damage(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        let s = v.state;
        let hub_world = |rotor: usize| {
            let h = self.rotor_hubs.get(rotor).copied().unwrap_or([0.0; 3]);
            let p = s.pos_world
                + s.q_world_body * Vector3::new(f64::from(h[0]), f64::from(h[1]), f64::from(h[2]));
            f3(&p)
        };
        for b in v.rotor_breaks.iter().skip(self.breaks_logged) {
            self.rec.set_duration_secs("sim_time", b.t);
            let why = match b.cause {
                fcr_sim::world::BreakCause::Strike { normal_speed, .. } => {
                    format!("propeller broke on a strike at {normal_speed:.2} m/s")
                }
                fcr_sim::world::BreakCause::Failure => "motor failed".to_string(),
                fcr_sim::world::BreakCause::Broken => "propeller broken".to_string(),
            };
            mark_rotor(
                &self.rec,
                &RotorMark {
                    entity: format!("world/damage/M{}", b.rotor + 1),
                    at: hub_world(b.rotor),
                    radius: 0.01,
                    color: [0, 0, 0],
                    label: format!("M{} broken", b.rotor + 1),
                    event: format!(
                        "t={:.3} s ROTOR M{}: {why}, {:.0} % of its thrust left",
                        b.t,
                        b.rotor + 1,
                        100.0 * b.thrust_fraction
                    ),
                    level: rerun::TextLogLevel::ERROR,
                },
            )?;
        }
        self.breaks_logged = v.rotor_breaks.len();
        if let Some(f) = v.rotor_fault
            && self.fault_logged != Some(f.t)
        {
            self.fault_logged = Some(f.t);
            self.rec.set_duration_secs("sim_time", f.t);
            mark_rotor(
                &self.rec,
                &RotorMark {
                    entity: format!("world/fault/M{}", f.rotor + 1),
                    at: hub_world(f.rotor),
                    radius: 0.012,
                    color: [255, 140, 0],
                    label: format!("fault M{}", f.rotor + 1),
                    event: format!(
                        "t={:.3} s FAULT DETECTED: rotor M{}, {:.0} % of its thrust missing",
                        f.t,
                        f.rotor + 1,
                        100.0 * f.loss
                    ),
                    level: rerun::TextLogLevel::WARN,
                },
            )?;
        }
        Ok(())
    }

    /// New contacts, at the time they started.
    pub(super) fn log_contacts(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        for (k, c) in v.contacts.iter().enumerate().skip(self.contacts_logged) {
            self.rec.set_duration_secs("sim_time", c.t_start);
            let obstacle = &self.obstacle_names[c.obstacle];
            let label = format!("{} on {}: {:.2} m/s", c.part.name(), obstacle, c.speed);
            if c.obstacle == 0 {
                self.rec.log(
                    "events",
                    &rerun::TextLog::new(format!(
                        "t={:.3} s touchdown: {label} (normal {:.2} m/s)",
                        c.t_start, c.normal_speed
                    ))
                    .with_level(rerun::TextLogLevel::INFO),
                )?;
                continue;
            }
            let p = [c.point[0] as f32, c.point[1] as f32, c.point[2] as f32];
            let n = [
                c.normal[0] as f32 * 0.1,
                c.normal[1] as f32 * 0.1,
                c.normal[2] as f32 * 0.1,
            ];
            // Label the first touch of each obstacle; later touches are points and events only.
            let mut points = rerun::Points3D::new([p])
                .with_radii([0.006])
                .with_colors([RED]);
            if !v.contacts[..k].iter().any(|e| e.obstacle == c.obstacle) {
                points = points.with_labels([format!("{} {:.2} m/s", c.part.name(), c.speed)]);
            }
            self.rec.log(format!("world/contacts/{k}"), &points)?;
            self.rec.log(
                format!("world/contacts/{k}/normal"),
                &rerun::Arrows3D::from_vectors([n])
                    .with_origins([p])
                    .with_colors([RED]),
            )?;
            self.rec.log(
                "events",
                &rerun::TextLog::new(format!(
                    "t={:.3} s collision: {label} (normal {:.2} m/s)",
                    c.t_start, c.normal_speed
                ))
                .with_level(rerun::TextLogLevel::WARN),
            )?;
        }
        self.contacts_logged = v.contacts.len();
        Ok(())
    }

    pub(super) fn log_end(&mut self, o: &Outcome) -> rerun::RecordingStreamResult<()> {
        self.send_series()?;
        let traj = std::mem::take(&mut self.trajectory);
        self.rec.log_static(
            "world/trajectory",
            &rerun::LineStrips3D::new([traj])
                .with_radii([0.003])
                .with_colors([[40u8, 160, 220]]),
        )?;
        if let Some(t) = o.time_to_goal_s {
            self.rec.set_duration_secs("sim_time", t);
            self.rec.log(
                "events",
                &rerun::TextLog::new(format!("t={t:.3} s goal reached")),
            )?;
        }
        self.rec
            .set_duration_secs("sim_time", o.crash_time_s.unwrap_or(o.flight_time_s));
        let text = match &o.crash_reason {
            Some(r) => format!(
                "t={:.3} s CRASH: {r}",
                o.crash_time_s.unwrap_or(o.flight_time_s)
            ),
            None => format!(
                "t={:.3} s end of run: survived, goal {}",
                o.flight_time_s,
                if o.reached_goal {
                    "reached"
                } else {
                    "not reached"
                }
            ),
        };
        let level = if o.crash_reason.is_some() {
            rerun::TextLogLevel::ERROR
        } else {
            rerun::TextLogLevel::INFO
        };
        self.rec
            .log("events", &rerun::TextLog::new(text).with_level(level))?;
        if let Some((f, r)) = o.rotors_broken.first().and_then(|b| b.free.zip(b.reach)) {
            let text = format!(
                "t={:.3} s REACH: {}",
                o.flight_time_s,
                crate::print::reach_line(&f, &r)
            );
            let level = if r.within_two_rotors() && !o.survived {
                rerun::TextLogLevel::WARN
            } else {
                rerun::TextLogLevel::INFO
            };
            self.rec
                .log("events", &rerun::TextLog::new(text).with_level(level))?;
        }
        Ok(())
    }
}
