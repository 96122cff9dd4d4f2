//! Stages 1 and 3 to 6 of a flight's tick: the sensors due, the radio link, the vehicle's own
//! loops, motors and the wrench on the body (rapier steps between 5 and its continuation), and
//! the ground truth. Stage 2, the ground computer, is in `ground.rs`.

use fcr_controllers::messages::LinkCommand;
use fcr_sim::Lockstep;
use fcr_sim::vehicle::PartKind;
use nalgebra::Vector3;
use rand_distr::{Distribution, StandardNormal};

use super::{Flight, OnVehicle, Pending, ResponseState, Uplink, imu_msg};

impl Flight {
    /// Stage 1: Sensor samples that are due: the IMU to the flight computer (and every n-th down
    /// the telemetry link), the telemetry that reaches the ground now.
    pub(super) fn sensors(&mut self) {
        let k = self.k;
        self.imu_batch.clear();
        while let Some(r) = self.imu.deliver(k) {
            if let OnVehicle::LowLevel(onboard) = &mut self.on_vehicle {
                onboard.on_imu(&imu_msg(&r));
            }
            if self.imu_count.is_multiple_of(self.telemetry_every) {
                self.downlink.push(k, r);
            }
            self.imu_count += 1;
            self.imu_batch.push(r);
        }
        self.ground_batch.clear();
        while let Some(r) = self.downlink.pop_due(k) {
            self.ground_batch.push(r);
        }
    }

    /// Stage 3: The radio link delivers what is due to the vehicle.
    pub(super) fn link(&mut self, t: f64) {
        while let Some(msg) = self.uplink.pop_due(self.k) {
            match (&mut self.on_vehicle, msg) {
                (OnVehicle::LowLevel(onboard), Uplink::Pose(m)) => onboard.on_mocap(&m),
                (OnVehicle::LowLevel(onboard), Uplink::Command(cmd)) => {
                    match cmd {
                        LinkCommand::Attitude(a) => {
                            onboard.on_command(&a);
                            self.last_attitude_target = Some(a);
                        }
                        LinkCommand::Stop => {
                            onboard.on_stop();
                            if let Some(a) = &mut self.last_attitude_target {
                                a.thrust_acc = 0.0;
                            }
                        }
                        // A low-level vehicle takes no velocity command.
                        LinkCommand::Velocity(_) => {}
                    }
                    if let Some(thrust) = cmd.thrust_acc()
                        && let Some(det) =
                            self.detector.as_mut().filter(|_| self.sc.detector_onboard)
                    {
                        det.on_thrust_command(t, thrust);
                    }
                }
                (
                    OnVehicle::Velocity { target, .. },
                    Uplink::Command(LinkCommand::Velocity(vt)),
                ) => *target = vt,
                _ => {}
            }
        }
    }

    /// Stage 4: The vehicle's own loops at their rates: attitude and rate loops and mixer, or the
    /// internal velocity controller.
    pub(super) fn vehicle_loops(&mut self, t: f64) {
        let (k, every) = (self.k, self.every);
        match &mut self.on_vehicle {
            OnVehicle::LowLevel(onboard) => {
                if every.attitude.due(k) {
                    onboard.attitude_step();
                }
                if every.rate.due(k) {
                    if self.sc.fault_oracle
                        && let Some(b) = self.world.rotor_breaks().first()
                        && t >= b.t + self.sc.fault_oracle_delay_s - 1e-9
                    {
                        onboard.respond_to_lost_rotor(b.rotor, t);
                    }
                    self.motors.command(&onboard.rate_step(t).0);
                    if self.response_state.is_none() && onboard.fault_response_began().is_some() {
                        let s = self.world.state();
                        let tilt = fcr_controllers::attitude::tilt(&s.q_world_body);
                        self.response_state = Some(ResponseState {
                            height_m: s.pos_world.z,
                            vz_mps: s.vel_world.z,
                            tilt_deg: tilt.to_degrees(),
                            yaw_rate_radps: s.omega_body.z,
                        });
                    }
                }
            }
            OnVehicle::Velocity { internal, target } => {
                let rate = internal.rate_hz();
                if every.rate.due(k) {
                    let cmd = internal.update(
                        &target.vel_world,
                        target.yaw_rate,
                        self.world.state(),
                        1.0 / rate,
                    );
                    self.motors.command(&cmd);
                }
            }
        }
    }

    /// Stage 5: Motors, wind, and their wrench and the contacts' applied to the body; rapier
    /// steps next.
    pub(super) fn motors_and_apply(&mut self, t: f64, lockstep: Option<&mut Lockstep>) -> Pending {
        if let Some(f) = self.sc.motor_failure
            && !self.motor_failed
            && t >= f.at_s - 1e-9
        {
            self.world.fail_rotor(f.rotor, f.thrust_fraction);
            self.motor_failed = true;
        }
        let thrusts = self.motors.step(t + self.dt);
        let gust_std = self.sc.gust.0;
        if gust_std > 0.0 {
            // First-order Gauss-Markov gust: exact discretization, stationary std gust_std.
            let n: Vector3<f64> =
                Vector3::from_fn(|_, _| StandardNormal.sample(&mut self.gust_rng));
            let a = self.gust_a;
            self.gust = self.gust * a + n * (gust_std * (1.0 - a * a).sqrt());
        }
        let before = self.world.state().pos_world;
        self.world
            .apply(lockstep, &thrusts, &(self.sc.wind + self.gust));
        Pending { t, thrusts, before }
    }

    /// Stage 5 (continued), once the body has moved: struck rotors, and the sensors sense the
    /// new state. Whether the vehicle touched the ground.
    pub(super) fn after_physics(&mut self, pending: &Pending) -> bool {
        let Pending { t, thrusts, .. } = *pending;
        self.k += 1;
        let mut on_ground = false;
        for (part, obstacle) in &self.world.contact_wrench().touching {
            if let PartKind::Rotor(i) = part
                && !self.blade_strikes
            {
                self.motors.strike(*i, t);
            }
            on_ground |= *obstacle == 0;
        }
        // The sensors sense the new state.
        let state = self.world.state();
        self.imu.sense(
            self.k,
            state,
            thrusts.iter().sum::<f64>() / self.hover_total,
        );
        self.mocap.sense(self.k, state);
        on_ground
    }

    /// Stage 6: Ground truth: crash and goal, tunnelling, recovery and Table I statistics.
    pub(super) fn ground_truth(&mut self, before: &Vector3<f64>, on_ground: bool) {
        self.state = *self.world.state();
        if let Some(b) = self.world.rotor_breaks().first()
            && self.state.t <= b.t + crate::reach::FREE_RECORD_S + 1e-9
        {
            self.after_break
                .push(crate::reach::FreeState::of(&self.state));
        }
        let state = &self.state;
        self.monitor.update(state, self.world.contacts(), on_ground);
        if self.monitor.crash.is_none() && !self.world.wrench_finite() {
            self.monitor.crash = Some((
                "diverged: a non-finite force or torque on the body (wind, drag or contact overflowed)"
                    .into(),
                state.t,
            ));
        }
        if self.monitor.crash.is_none() {
            // Tunnelling: the center of mass went through an obstacle (the contact model
            // should never let it; when it does, the run is not physical any more).
            if let Some(o) = (1..self.world.obstacle_count())
                .map(|i| self.world.obstacle(i))
                .find(|o| o.crossed_by(before, &state.pos_world))
            {
                self.monitor.crash =
                    Some((format!("diverged: tunnelled into `{}`", o.name), state.t));
            }
        }
        self.recovery
            .update(state, self.world.contacts(), on_ground);
        self.table_i
            .update(state, self.world.contacts(), &self.ground_batch);
    }
}
