//! The CAN-owning process (`acq-can`): gyro board frames to `sensors/gyro`, the CANopen master of
//! the drives, the actuator gate between `control/tracks` and the drives, `sensors/motor_feedback`.
//!
//! The gate is evaluated whenever something it depends on changes (a command arrives, the permit
//! changes, the command stream misses its deadline) and on every CAN cycle, so a command that stops
//! coming is replaced by zero within the deadline plus one cycle, and a revoked permit at once.

use std::time::Duration;

use shm_types::{LatencyKind, MotorFeedback, ProcessState, topics};
use stair_config::robot::RobotModel;
use stair_protocols::can::CanFrame;
use stair_runtime::{Flow, HistogramId, Input, Publisher, Runtime, Stamp, Wake, clock};
use tracing::{info, warn};

use super::bus::CanBus;
use super::drive_link::LinkParams;
use super::gyro::GyroDecoder;
use super::master::{CanMaster, MasterParams, Track};
use crate::config::{AcquisitionConfig, CanParams};
use crate::gate::{
    AccelLimiter, CommandSeen, GateDecision, GateInputs, GateLimits, HoldReason, PermitSeen, decide,
};

const MS: u64 = 1_000_000;

/// The master's parameters from the two configuration files.
pub fn master_params(can: &CanParams, robot: &RobotModel) -> MasterParams {
    MasterParams {
        link: LinkParams {
            master_node_id: can.master_node_id,
            drive_heartbeat_ms: can.drive_heartbeat_ms,
            drive_consumer_timeout_ms: can.drive_consumer_timeout_ms,
            silent_ns: can.drive_silent_ms * MS,
            sdo_timeout_ns: can.sdo_timeout_ms * MS,
            sdo_retries: can.sdo_retries,
        },
        master_heartbeat_ns: can.master_heartbeat_ms * MS,
        nodes: [robot.drives.left_node_id, robot.drives.right_node_id],
        counts_per_m_s: robot.drive_counts_per_m_s(),
    }
}

/// The newest command and whether it has reached the drives yet (its loop latency is recorded at
/// its first write).
#[derive(Debug, Clone, Copy)]
struct Command {
    seen: CommandSeen,
    origin_ns: u64,
    written: bool,
}

/// Cumulative counters of the libraries, mirrored into the runtime's named counters as deltas.
#[derive(Debug, Default)]
struct Mirrored {
    gyro_lost: u64,
    silent: u64,
    faults: u64,
    sdo_timeouts: u64,
}

/// The state of the CAN process between wake-ups.
struct CanProcess<'a> {
    rt: &'a Runtime,
    bus: &'a dyn CanBus,
    gyro_pub: Publisher<shm_types::GyroSample>,
    feedback_pub: Publisher<MotorFeedback>,
    master: CanMaster,
    gyro: GyroDecoder,
    limits: GateLimits,
    limiter: AccelLimiter,
    command: Option<Command>,
    permit: Option<PermitSeen>,
    last_hold: Option<HoldReason>,
    loop_latency: HistogramId,
    out: Vec<CanFrame>,
    mirrored: Mirrored,
    ever_ready: bool,
}

/// Run the CAN process on `bus` until a termination signal.
pub fn run(
    rt: &Runtime,
    bus: &dyn CanBus,
    cfg: &AcquisitionConfig,
    robot: &RobotModel,
) -> anyhow::Result<()> {
    let deadline = cfg.gate.command_deadline();
    let tracks = rt.subscriber(&topics::TRACK_COMMAND, Some(deadline))?;
    let permits = rt.subscriber(&topics::DRIVE_PERMIT, None)?;
    let now = clock::monotonic_ns();
    let g = &robot.sensors.gyro;
    let mut p = CanProcess {
        rt,
        bus,
        gyro_pub: rt.publisher(&topics::GYRO)?,
        feedback_pub: rt.publisher(&topics::MOTOR_FEEDBACK)?,
        master: CanMaster::new(master_params(&cfg.can, robot), now),
        gyro: GyroDecoder::new(g.can_node_id, g.resolution_deg_s)?,
        limits: GateLimits {
            deadline_ns: deadline.as_nanos() as u64,
            max_speed_m_s: robot.tracks.max_speed_m_s,
            max_accel_m_s2: robot.tracks.max_accel_m_s2,
        },
        limiter: AccelLimiter::new(robot.tracks.max_accel_m_s2, deadline.as_nanos() as u64, now),
        command: None,
        permit: None,
        last_hold: None,
        loop_latency: rt.telemetry().histogram(LatencyKind::LOOP, "loop"),
        out: Vec::new(),
        mirrored: Mirrored::default(),
        ever_ready: false,
    };
    rt.set_state(ProcessState::STARTING);
    let mut inputs: Vec<&dyn Input> = Vec::new();
    let bus_input = bus.input();
    if let Some(i) = bus_input {
        inputs.push(i);
    }
    let tracks_at = inputs.len();
    inputs.push(&tracks);
    inputs.push(&permits);
    let mut timers = vec![cfg.gate.can_cycle()];
    if bus_input.is_none() {
        timers.push(Duration::from_millis(cfg.can.socketcan_poll_ms));
    }
    info!(process = rt.name(), "CAN master and actuator gate running");
    rt.run(&inputs, &timers, |wake| {
        let now = clock::monotonic_ns();
        match wake {
            Wake::Data(i) if i == tracks_at => {
                let mut newest = None;
                while let Some(s) = tracks.receive()? {
                    newest = Some(s);
                }
                if let Some(s) = newest {
                    p.command = Some(Command {
                        seen: CommandSeen {
                            left_m_s: s.left_m_s,
                            right_m_s: s.right_m_s,
                            mode: s.mode,
                            published_ns: s.header().published_ns,
                        },
                        origin_ns: s.header().origin_ns,
                        written: false,
                    });
                    p.actuate(now)?;
                }
            }
            Wake::Data(i) if i == tracks_at + 1 => {
                let mut newest = None;
                while let Some(s) = permits.receive()? {
                    newest = Some(PermitSeen {
                        granted: s.granted == 1,
                        valid_until_ns: s.valid_until_ns,
                    });
                }
                if newest.is_some() {
                    p.permit = newest;
                    p.actuate(now)?;
                }
            }
            Wake::Data(_) => p.drain_bus()?,
            Wake::Deadline(_) => p.actuate(now)?,
            Wake::Timer(0) => p.cycle(now)?,
            Wake::Timer(_) => p.drain_bus()?,
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

impl CanProcess<'_> {
    fn drain_bus(&mut self) -> anyhow::Result<()> {
        while let Some((frame, rx_ns)) = self.bus.receive()? {
            if self.master.on_frame(&frame, rx_ns) {
                continue;
            }
            match self.gyro.decode(&frame) {
                Some(Ok(sample)) => self.gyro_pub.send(Stamp::sensor(rx_ns), &sample)?,
                Some(Err(_)) => self.rt.telemetry().reject("gyro_bad_frame"),
                None => {}
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> anyhow::Result<()> {
        for f in self.out.drain(..) {
            self.bus.send(&f)?;
        }
        Ok(())
    }

    /// The gate's decision now, written to the drives.
    fn actuate(&mut self, now: u64) -> anyhow::Result<()> {
        let input = GateInputs {
            now_ns: now,
            command: self.command.map(|c| c.seen),
            permit: self.permit,
            drives_ready: self.master.drives_ready(),
        };
        let decision = decide(&self.limits, &input);
        let speeds = self.limiter.apply(decision.speeds(), now);
        self.master.rpdos(speeds, &mut self.out);
        self.flush()?;
        match decision {
            GateDecision::Forward { .. } => {
                self.last_hold = None;
                if let Some(c) = self.command.as_mut()
                    && !c.written
                {
                    c.written = true;
                    let written_ns = clock::monotonic_ns();
                    let mut t = self.rt.telemetry();
                    t.record(self.loop_latency, written_ns.saturating_sub(c.origin_ns));
                }
            }
            GateDecision::Hold(reason) => {
                if self.last_hold != Some(reason) {
                    self.last_hold = Some(reason);
                    let mut t = self.rt.telemetry();
                    if reason == HoldReason::NotFinite {
                        t.reject("track_not_finite");
                    } else {
                        t.count(reason.counter(), 1);
                    }
                }
            }
        }
        Ok(())
    }

    /// Every CAN cycle: master heartbeat and SDO steps, RPDO refresh, feedback, counters, state.
    fn cycle(&mut self, now: u64) -> anyhow::Result<()> {
        if self.bus.input().is_none() {
            self.drain_bus()?;
        }
        self.master.poll(now, &mut self.out);
        self.flush()?;
        self.actuate(now)?;
        let ready = self.master.drives_ready();
        if ready && !self.ever_ready {
            info!(process = self.rt.name(), "both drives enabled");
        }
        self.ever_ready |= ready;
        self.rt.set_state(if ready {
            ProcessState::ACTIVE
        } else if self.ever_ready {
            ProcessState::DEGRADED
        } else {
            ProcessState::STARTING
        });
        self.publish_feedback(now)?;
        self.mirror_counters();
        Ok(())
    }

    fn publish_feedback(&mut self, now: u64) -> anyhow::Result<()> {
        let commanded = self.limiter.last();
        let left = self.master.drive(Track::Left);
        let right = self.master.drive(Track::Right);
        let mut faults = 0;
        if left.is_silent() {
            faults |= MotorFeedback::LEFT_SILENT;
        }
        if right.is_silent() {
            faults |= MotorFeedback::RIGHT_SILENT;
        }
        if self.last_hold.is_some() {
            faults |= MotorFeedback::GATE_HOLDING;
        }
        let fb = MotorFeedback {
            left_m_s: self.master.actual_m_s(Track::Left),
            right_m_s: self.master.actual_m_s(Track::Right),
            commanded_left_m_s: commanded[0],
            commanded_right_m_s: commanded[1],
            statusword: [left.statusword(), right.statusword()],
            faults,
        };
        self.feedback_pub.send(Stamp::sensor(now), &fb)?;
        Ok(())
    }

    fn mirror_counters(&mut self) {
        let c = self.master.counters();
        let mut t = self.rt.telemetry();
        let m = &mut self.mirrored;
        for (name, value, last) in [
            ("gyro_lost", self.gyro.lost, &mut m.gyro_lost),
            ("drive_silent", c.silent, &mut m.silent),
            ("drive_faults", c.faults, &mut m.faults),
            ("sdo_timeouts", c.sdo_timeouts, &mut m.sdo_timeouts),
        ] {
            if value > *last {
                if name == "drive_silent" {
                    warn!("a drive fell silent: holding zero");
                }
                t.count(name, value - *last);
                *last = value;
            }
        }
    }
}
