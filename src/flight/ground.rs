//! Stage 2 of a flight's tick: the ground computer (the collision detector, the mocap samples,
//! the off-board stack and the commands it sends up the link).

use fcr_controllers::messages::{ImuSample, LinkCommand, Setpoint};
use fcr_controllers::poc::estimate_poc;
use nalgebra::Vector3;

use super::{ExternalCommand, Flight, GroundDetection, OnVehicle, Uplink, imu_msg, mocap_msg};

impl Flight {
    /// Stage 2: The ground computer: the collision detector (on the telemetry it receives, or on
    /// board on the full-rate IMU with its detections sent down the telemetry link), the mocap
    /// samples due, and the off-board stack at its rate.
    pub(super) fn ground_computer(&mut self, t: f64) {
        self.detect(t);
        let k = self.k;
        while let Some(r) = self.mocap.deliver(k) {
            let m = mocap_msg(&r);
            self.offboard.on_mocap(&m);
            self.ground_mocap = Some(m);
            if matches!(self.on_vehicle, OnVehicle::LowLevel(_)) {
                self.uplink.push(k, Uplink::Pose(m));
            }
        }
        if self.every.offboard.due(k)
            && let Some(cmd) = self.offboard_command()
        {
            if let Some(thrust) = cmd.thrust_acc() {
                self.thrust_acc_command = Some(thrust);
                if let Some(det) = self.detector.as_mut().filter(|_| !self.sc.detector_onboard) {
                    det.on_thrust_command(t, thrust);
                }
            }
            if let LinkCommand::Velocity(v) = &cmd {
                self.last_velocity_command = Some(*v);
            }
            self.uplink.push(k, Uplink::Command(cmd));
        }
    }

    /// The collision detector on the data it sees, its detections with their points of
    /// collision to the supervisor.
    fn detect(&mut self, t: f64) {
        let k = self.k;
        let before = self.detections.len();
        self.detector_view = None;
        if let Some(r) = self.ground_batch.last() {
            self.last_telemetry = Some(ImuSample {
                t,
                accel_body: r.accel_body,
                gyro_body: r.gyro_body,
            });
        }
        if let Some(det) = self.detector.as_mut() {
            for r in &self.ground_batch {
                self.offboard.on_telemetry(&imu_msg(r));
            }
            if self.sc.detector_onboard {
                for r in &self.imu_batch {
                    if let Some(d) = det.on_imu(&imu_msg(r)) {
                        self.detection_downlink.push(k, d);
                    }
                    self.detector_view = Some((det.residuals(), det.thresholds()));
                }
                while let Some(d) = self.detection_downlink.pop_due(k) {
                    self.fired.push(d);
                }
            } else {
                for r in &self.ground_batch {
                    let s = ImuSample {
                        t,
                        accel_body: r.accel_body,
                        gyro_body: r.gyro_body,
                    };
                    self.fired.extend(det.on_imu(&s));
                    self.detector_view = Some((det.residuals(), det.thresholds()));
                }
            }
            for d in self.fired.drain(..) {
                let v_cmd = self
                    .offboard
                    .setpoint()
                    .map_or(Vector3::zeros(), |sp| sp.vel_world);
                let poc = self.ground_mocap.as_ref().and_then(|m| {
                    estimate_poc(
                        &m.pos_world,
                        &m.q_world_body,
                        &v_cmd,
                        &Vector3::from(d.accel_body),
                        self.epsilon,
                    )
                });
                if self.sc.recovery {
                    self.offboard.on_detection(poc);
                }
                self.detections.push(GroundDetection {
                    t: d.t,
                    test: d.test.name(),
                    residual: d.residual,
                    threshold: d.threshold,
                    poc,
                    from: self.ground_mocap.as_ref().map(|m| m.pos_world),
                });
            }
        }
        self.new_detections = self.detections.len() - before;
    }

    /// The off-board stack's command, or the outside command in its place.
    fn offboard_command(&mut self) -> Option<LinkCommand> {
        match self.external {
            None => self.offboard.step(),
            Some(ExternalCommand::Velocity { vel_world, yaw }) => {
                let pos = self.ground_mocap?.pos_world;
                self.offboard.step_to(Setpoint {
                    pos_world: pos + vel_world * 0.2,
                    vel_world,
                    acc_world: Vector3::zeros(),
                    yaw,
                })
            }
            Some(ExternalCommand::Attitude(a)) => match self.on_vehicle {
                OnVehicle::LowLevel(_) => Some(LinkCommand::Attitude(a)),
                // A velocity-command vehicle takes no attitude: it keeps its last command.
                OnVehicle::Velocity { .. } => None,
            },
            Some(ExternalCommand::Stop) => match self.on_vehicle {
                OnVehicle::LowLevel(_) => Some(LinkCommand::Stop),
                OnVehicle::Velocity { .. } => None,
            },
        }
    }
}
