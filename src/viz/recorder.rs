//! The observer that writes a run into a Rerun recording.

use fcr_sim::World;
use nalgebra::{UnitQuaternion, Vector3};
use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, Horizontal, Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::{RecordingStream, TimeColumn};

use super::sink::{FILE_FLUSH_TIMEOUT, GRPC_FLUSH_TIMEOUT, RerunSink, with_panels_collapsed};
use crate::closed_loop::{Observer, TickView};
use crate::config::Scenario;
use crate::outcome::Outcome;

mod events;

/// Options of the Rerun layer.
#[derive(Debug, Clone, Copy)]
pub struct VizOptions {
    /// Rate of the 3D visuals (Hz); time series are always at the physics rate.
    pub visual_hz: f64,
    /// Index of the run (0 for a single run).
    pub run_index: u64,
}

impl Default for VizOptions {
    fn default() -> Self {
        Self {
            visual_hz: 100.0,
            run_index: 0,
        }
    }
}

/// Time series buffered between `send_columns` calls.
#[derive(Default)]
struct Series {
    t: Vec<f64>,
    /// (entity, values per row, flat values)
    columns: Vec<(&'static str, usize, Vec<f64>)>,
}

impl Series {
    fn push(&mut self, i: usize, values: &[f64]) {
        self.columns[i].2.extend_from_slice(values);
    }
}

/// Send buffered scalar columns and clear the buffer.
fn send_scalars(rec: &RecordingStream, series: &mut Series) -> rerun::RecordingStreamResult<()> {
    if series.t.is_empty() {
        return Ok(());
    }
    let times = std::mem::take(&mut series.t);
    let rows = times.len();
    for (entity, width, values) in &mut series.columns {
        let flat = std::mem::take(values);
        rec.send_columns(
            *entity,
            [TimeColumn::new_duration_secs(
                "sim_time",
                times.iter().copied(),
            )],
            rerun::Scalars::new(flat).columns(std::iter::repeat_n(*width, rows))?,
        )?;
    }
    Ok(())
}

/// 3D visuals buffered between `send_columns` calls, one row per visual frame.
#[derive(Default)]
struct Visuals {
    t: Vec<f64>,
    translation: Vec<[f32; 3]>,
    rotation: Vec<rerun::Quaternion>,
    /// Four thrust vectors per row (body frame).
    thrust: Vec<[f32; 3]>,
    setpoint: Vec<[f32; 3]>,
}

/// Rows buffered before the time series are sent (10 s at 1 kHz).
const FLUSH_ROWS: usize = 10_000;

pub(super) const ORANGE: [u8; 3] = [255, 140, 0];
pub(super) const STEEL: [u8; 3] = [120, 130, 150];
pub(super) const RED: [u8; 3] = [230, 40, 40];
pub(super) const XYZ: [[u8; 3]; 3] = [[230, 60, 60], [60, 180, 60], [60, 110, 230]];
pub(super) const XYZ_LIGHT: [[u8; 3]; 3] = [[245, 170, 170], [170, 225, 170], [170, 195, 245]];
pub(super) const ROTORS: [[u8; 3]; 4] =
    [[230, 60, 60], [60, 180, 60], [60, 110, 230], [200, 160, 40]];
pub(super) const ROTORS_LIGHT: [[u8; 3]; 4] = [
    [245, 170, 170],
    [170, 225, 170],
    [170, 195, 245],
    [235, 215, 150],
];

pub(super) fn f3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

pub(super) fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn rpy_deg(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = q.euler_angles();
    [r.to_degrees(), p.to_degrees(), y.to_degrees()]
}

/// Writes one run into a recording.
pub struct RerunRecorder {
    rec: RecordingStream,
    sink: RerunSink,
    visual_every: u64,
    series: Series,
    /// IMU telemetry as the ground computer receives it, with the thrust command.
    telemetry: Series,
    /// The detector's statistics against its thresholds.
    detector: Series,
    visuals: Visuals,
    trajectory: Vec<[f32; 3]>,
    contacts_logged: usize,
    breaks_logged: usize,
    fault_logged: Option<f64>,
    detections_logged: usize,
    phase: Option<fcr_controllers::recovery::Phase>,
    rho0: f64,
    rotor_hubs: Vec<[f32; 3]>,
    thrust_scale: f64,
    velocity_vehicle: bool,
    obstacle_names: Vec<String>,
    error: Option<String>,
}

/// The default layout: the 3D scene large on the left, time series and events on the right.
pub fn blueprint(velocity_vehicle: bool) -> Blueprint {
    let middle = if velocity_vehicle {
        TimeSeriesView::new("Velocity (m/s): actual vs command").with_origin("plots/velocity")
    } else {
        TimeSeriesView::new("Attitude (deg): actual vs target").with_origin("plots/attitude")
    };
    with_panels_collapsed(
        Blueprint::new(
            Horizontal::new([
                Spatial3DView::new("Scene").with_origin("world").into(),
                Vertical::new([
                    TimeSeriesView::new("Position (m): actual vs setpoint")
                        .with_origin("plots/position")
                        .into(),
                    middle.into(),
                    TimeSeriesView::new("Rotor thrust (N): command vs delivered")
                        .with_origin("plots/rotors")
                        .into(),
                    TimeSeriesView::new("Contact force (N) and recovery phase")
                        .with_origin("plots/contact")
                        .into(),
                    Tabs::new([
                        TimeSeriesView::new("Detector: statistic vs threshold (m/s²)")
                            .with_origin("plots/detector")
                            .into(),
                        TimeSeriesView::new("IMU at the ground computer (m/s², rad/s)")
                            .with_origin("plots/imu")
                            .into(),
                    ])
                    .into(),
                    TextLogView::new("Events").with_origin("events").into(),
                ])
                .into(),
            ])
            .with_column_shares([0.6, 0.4]),
        ),
        // Follow the latest data: a saved file opens at the end of the run, where a crash ends it.
        TimePanel::new()
            .with_timeline("sim_time")
            .with_state(PanelState::Collapsed)
            .with_play_state(PlayState::Following),
    )
}

impl RerunRecorder {
    /// Open a recording for a run of `sc` with `seed` on `sink`.
    pub fn open(
        sink: &RerunSink,
        sc: &Scenario,
        seed: u64,
        opts: VizOptions,
    ) -> Result<Self, String> {
        let velocity_vehicle = sc.vehicle.params.interface == fcr_sim::params::Interface::Velocity;
        let id = format!("{}-run{}-seed{}", sc.name, opts.run_index, seed);
        let name = format!("{} run {} seed {}", sc.name, opts.run_index, seed);
        let rec = super::sink::open_stream(sink, &id, &name, blueprint(velocity_vehicle))?;
        let visual_every = (sc.physics_hz / opts.visual_hz.clamp(1.0, sc.physics_hz))
            .round()
            .max(1.0) as u64;
        let mut columns = vec![
            ("plots/position/actual", 3, vec![]),
            ("plots/position/setpoint", 3, vec![]),
        ];
        if velocity_vehicle {
            columns.push(("plots/velocity/actual", 3, vec![]));
            columns.push(("plots/velocity/command", 3, vec![]));
        } else {
            columns.push(("plots/attitude/actual", 3, vec![]));
            columns.push(("plots/attitude/target", 3, vec![]));
        }
        columns.push(("plots/rotors/command", 4, vec![]));
        columns.push(("plots/rotors/delivered", 4, vec![]));
        columns.push(("plots/contact/force", 1, vec![]));
        columns.push(("plots/contact/recovery_phase", 1, vec![]));
        let rows = (sc.steps() as usize).min(FLUSH_ROWS);
        for (_, width, values) in &mut columns {
            values.reserve(rows * *width);
        }
        let p = &sc.vehicle.params;
        Ok(Self {
            rec,
            sink: sink.clone(),
            visual_every,
            series: Series {
                t: Vec::with_capacity(rows),
                columns,
            },
            telemetry: Series {
                t: Vec::new(),
                columns: vec![
                    ("plots/imu/accel", 3, vec![]),
                    ("plots/imu/gyro", 3, vec![]),
                    ("plots/imu/thrust_command", 1, vec![]),
                ],
            },
            detector: Series {
                t: Vec::new(),
                columns: vec![
                    ("plots/detector/statistic", 2, vec![]),
                    ("plots/detector/threshold", 2, vec![]),
                ],
            },
            visuals: Visuals::default(),
            trajectory: Vec::new(),
            contacts_logged: 0,
            breaks_logged: 0,
            fault_logged: None,
            detections_logged: 0,
            phase: None,
            rho0: sc.vehicle.recovery.rho0_m,
            rotor_hubs: p
                .rotors
                .positions_m
                .iter()
                .map(|h| h.map(|x| x as f32))
                .collect(),
            thrust_scale: 0.05 / p.hover_thrust_per_rotor(),
            velocity_vehicle,
            obstacle_names: Vec::new(),
            error: None,
        })
    }

    fn check<T, E: std::fmt::Display>(&mut self, r: Result<T, E>) {
        if let Err(e) = r {
            self.error.get_or_insert_with(|| e.to_string());
        }
    }

    fn send_visuals(&mut self) -> rerun::RecordingStreamResult<()> {
        let v = std::mem::take(&mut self.visuals);
        if v.t.is_empty() {
            return Ok(());
        }
        let rows = v.t.len();
        let time = || {
            [TimeColumn::new_duration_secs(
                "sim_time",
                v.t.iter().copied(),
            )]
        };
        self.rec.send_columns(
            "world/vehicle",
            time(),
            rerun::Transform3D::update_fields()
                .with_many_translation(v.translation)
                .with_many_quaternion(v.rotation)
                .columns_of_unit_batches()?,
        )?;
        let origins: Vec<[f32; 3]> = (0..rows)
            .flat_map(|_| self.rotor_hubs.iter().copied())
            .collect();
        self.rec.send_columns(
            "world/vehicle/thrust",
            time(),
            rerun::Arrows3D::update_fields()
                .with_vectors(v.thrust)
                .with_origins(origins)
                .columns(std::iter::repeat_n(4, rows))?,
        )?;
        self.rec.send_columns(
            "world/setpoint",
            time(),
            rerun::Points3D::update_fields()
                .with_positions(v.setpoint)
                .columns_of_unit_batches()?,
        )?;
        Ok(())
    }

    fn send_series(&mut self) -> rerun::RecordingStreamResult<()> {
        self.send_visuals()?;
        send_scalars(&self.rec, &mut self.series)?;
        send_scalars(&self.rec, &mut self.telemetry)?;
        send_scalars(&self.rec, &mut self.detector)
    }

    fn log_tick(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        self.log_series(v)?;
        self.log_detections(v)?;
        self.log_damage(v)?;
        self.log_contacts(v)?;
        self.log_visuals(v)?;
        Ok(())
    }

    /// The full-rate time series, the phase changes and the telemetry.
    fn log_series(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        let s = v.state;
        self.series.t.push(s.t);
        self.series.push(0, s.pos_world.as_slice());
        let sp = v.setpoint.map_or(s.pos_world, |sp| sp.pos_world);
        self.series.push(1, sp.as_slice());
        if self.velocity_vehicle {
            self.series.push(2, s.vel_world.as_slice());
            let cmd = v.velocity_target.map_or(Vector3::zeros(), |t| t.vel_world);
            self.series.push(3, cmd.as_slice());
        } else {
            self.series.push(2, &rpy_deg(&s.q_world_body));
            let target = v.attitude_target.map_or(s.q_world_body, |a| a.q_world_body);
            self.series.push(3, &rpy_deg(&target));
        }
        self.series.push(4, &v.rotor_commands);
        self.series.push(5, &v.rotor_thrusts);
        self.series.push(6, &[v.contact.force.norm()]);
        self.series.push(7, &[v.phase as u8 as f64]);
        if self.phase != Some(v.phase) {
            if self.phase.is_some() {
                self.rec.set_duration_secs("sim_time", s.t);
                self.rec.log(
                    "events",
                    &rerun::TextLog::new(format!(
                        "t={:.3} s recovery phase: {}",
                        s.t,
                        v.phase.name()
                    ))
                    .with_level(rerun::TextLogLevel::INFO),
                )?;
            }
            self.phase = Some(v.phase);
        }
        for r in v.telemetry {
            self.telemetry.t.push(s.t);
            self.telemetry.push(0, r.accel_body.as_slice());
            self.telemetry.push(1, r.gyro_body.as_slice());
            self.telemetry
                .push(2, &[v.thrust_acc_command.unwrap_or(f64::NAN)]);
        }
        if self.series.t.len() >= FLUSH_ROWS {
            self.send_series()?;
        }
        Ok(())
    }

    /// The vehicle's pose, thrusts and setpoint at the visual rate.
    fn log_visuals(&mut self, v: &TickView<'_>) -> rerun::RecordingStreamResult<()> {
        let s = v.state;
        if v.tick.is_multiple_of(self.visual_every) {
            let vis = &mut self.visuals;
            vis.t.push(s.t);
            vis.translation.push(f3(&s.pos_world));
            vis.rotation.push(quat(&s.q_world_body));
            vis.thrust.extend(
                v.rotor_thrusts
                    .iter()
                    .map(|t| [0.0, 0.0, (t * self.thrust_scale) as f32]),
            );
            vis.setpoint
                .push(f3(&v.setpoint.map_or(s.pos_world, |sp| sp.pos_world)));
            self.trajectory.push(f3(&s.pos_world));
        }
        Ok(())
    }

    /// Whether something listens at the host and port of a `rerun+http://HOST:PORT/...` URL.
    fn server_answers(url: &str) -> bool {
        use std::net::ToSocketAddrs;
        let Some(host_port) = super::sink::grpc_authority(url) else {
            return false;
        };
        host_port
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .is_some_and(|addr| {
                std::net::TcpStream::connect_timeout(&addr, std::time::Duration::from_secs(1))
                    .is_ok()
            })
    }

    /// Deliver everything and close the recording (writes the file footer). A gRPC sink gets at
    /// most a few seconds; an error here is a warning for the caller, the run stands.
    pub fn finish(mut self) -> Result<(), String> {
        let flush = match &self.sink {
            RerunSink::File(path) => self
                .rec
                .flush_with_timeout(FILE_FLUSH_TIMEOUT)
                .map_err(|e| format!("writing the recording {}: {e}", path.display())),
            RerunSink::Shared(_) => self
                .rec
                .flush_with_timeout(FILE_FLUSH_TIMEOUT)
                .map_err(|e| e.to_string()),
            RerunSink::Grpc(url) => self
                .rec
                .flush_with_timeout(GRPC_FLUSH_TIMEOUT)
                .map_err(|e| format!("could not deliver the recording to {url} within {GRPC_FLUSH_TIMEOUT:?}: {e}")),
            RerunSink::Spawn => self
                .rec
                .flush_with_timeout(GRPC_FLUSH_TIMEOUT)
                .map_err(|e| format!("could not deliver the recording to the viewer: {e}")),
        };
        drop(self.rec);
        // The gRPC client drops what it cannot send once a server goes away, and its flush
        // then reports nothing: ask the server itself whether it is still there.
        let flush = match (&self.sink, flush) {
            (RerunSink::Grpc(url), Ok(())) if !Self::server_answers(url) => Err(format!(
                "the Rerun server at {url} stopped answering during the run: it keeps what it received before, the rest of the recording is lost (the outcome is unaffected)"
            )),
            (_, f) => f,
        };
        match (self.error.take(), flush) {
            (Some(e), _) => Err(format!("Rerun logging failed: {e}")),
            (None, Err(e)) => Err(e),
            (None, Ok(())) => Ok(()),
        }
    }
}

impl Observer for RerunRecorder {
    fn on_start(&mut self, sc: &Scenario, world: &World, _seed: u64) {
        self.obstacle_names = (0..world.obstacle_count())
            .map(|i| world.obstacle(i).name.clone())
            .collect();
        let r = super::scene::log_static_scene(&self.rec, sc, world, self.velocity_vehicle);
        self.check(r);
    }

    fn on_tick(&mut self, v: &TickView<'_>) {
        if self.error.is_none() {
            let r = self.log_tick(v);
            self.check(r);
        }
    }

    fn on_end(&mut self, o: &Outcome) {
        let r = self.log_end(o);
        self.check(r);
    }
}
