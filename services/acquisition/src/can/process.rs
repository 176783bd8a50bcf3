//! The CAN-owning process (`acq-can`): gyro board frames to `sensors/gyro`, the CANopen master of
//! the drives, the actuator gate between `control/tracks` and the drives, `sensors/motor_feedback`.
//!
//! The gate is evaluated whenever something it depends on changes (a command arrives, the permit
//! changes, the command stream misses its deadline) and on every CAN cycle, so a command that stops
//! coming is replaced by zero within the deadline plus one cycle, and a revoked permit at once.

use shm_types::{LatencyKind, MotorFeedback, ProcessState, topics};
use stair_config::robot::RobotModel;
use stair_protocols::can::CanFrame;
use stair_runtime::{Flow, HistogramId, Input, Publisher, Runtime, Stamp, Wake, clock};
use tracing::{info, warn};

use super::bus::{CanBus, Received};
use super::drive_link::LinkParams;
use super::filters::ReceiveFilter;
use super::gyro::GyroDecoder;
use super::link::Backoff;
use super::master::{CanMaster, MasterParams, Track};
use crate::config::{AcquisitionConfig, CanParams};
use crate::gate::{
    AccelLimiter, CommandSeen, GateDecision, GateInputs, GateLimits, HoldReason, PermitSeen, decide,
};

const MS: u64 = 1_000_000;
/// Frames taken off the bus per wake-up at most, so frames that pass the filter faster than they
/// can be handled (a flood on one of the robot's own ids) cannot keep the CAN cycle from running;
/// the rest wait in the socket's queue and wake the loop again at once.
const MAX_FRAMES_PER_DRAIN: usize = 256;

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

/// The ids the CAN owner consumes (the drives' of the master, the gyro board's), for the bus's
/// receive filter.
pub fn receive_filter(cfg: &AcquisitionConfig, robot: &RobotModel) -> anyhow::Result<ReceiveFilter> {
    let g = &robot.sensors.gyro;
    let format = stair_protocols::can::GyroFrameFormat::new(g.can_node_id, g.resolution_deg_s)?;
    Ok(ReceiveFilter::for_can_owner(
        &master_params(&cfg.can, robot),
        format.cob_id(),
    ))
}

/// The socketcan reopen backoff of `[can]`.
pub fn reopen_backoff(can: &CanParams) -> Backoff {
    Backoff {
        min_ns: can.reopen_backoff_min_ms * MS,
        max_ns: can.reopen_backoff_max_ms * MS,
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
    drive_bad_frames: u64,
    link_downs: u64,
    link_down_ms: u64,
    tx_dropped: u64,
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
    /// When the link came back after being down, until the drives are ready again (for the
    /// recovery time in the log).
    link_back_ns: Option<u64>,
    link_was_up: bool,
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
        gyro: GyroDecoder::new(g.can_node_id, g.resolution_deg_s)?.with_max_gap(cfg.can.gyro_max_gap),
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
        link_back_ns: None,
        link_was_up: bus.link_up(),
    };
    rt.set_state(ProcessState::STARTING);
    let bus_input = bus.input();
    let inputs: [&dyn Input; 3] = [bus_input, &tracks, &permits];
    let timers = [cfg.gate.can_cycle()];
    info!(process = rt.name(), "CAN master and actuator gate running");
    rt.run(&inputs, &timers, |wake| {
        let now = clock::monotonic_ns();
        match wake {
            Wake::Data(i) if i.is(&tracks) => {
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
            Wake::Data(i) if i.is(&permits) => {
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
            Wake::Data(i) if i.is(bus_input) => p.drain_bus()?,
            // Only the track command has a deadline: its silence stops the tracks.
            Wake::Deadline(i) if i.is(&tracks) => p.actuate(now)?,
            Wake::Data(_) | Wake::Deadline(_) => return Err(wake.unrouted()),
            Wake::Timer(_) => p.cycle(now)?,
        }
        Ok(Flow::Continue)
    })?;
    Ok(())
}

impl CanProcess<'_> {
    fn drain_bus(&mut self) -> anyhow::Result<()> {
        for _ in 0..MAX_FRAMES_PER_DRAIN {
            let Some(received) = self.bus.receive()? else {
                break;
            };
            let (frame, rx_ns) = match received {
                Received::Frame(f, at) => (f, at),
                Received::Error(e) => {
                    let mut t = self.rt.telemetry();
                    for name in e.counters() {
                        t.count(name, 1);
                    }
                    drop(t);
                    if e.is_bus_off() {
                        warn!(
                            process = self.rt.name(),
                            "CAN controller bus-off ({})",
                            e.describe()
                        );
                    } else {
                        tracing::debug!(process = self.rt.name(), "CAN error frame: {}", e.describe());
                    }
                    continue;
                }
                Received::Foreign => {
                    self.rt.telemetry().reject("can_unknown_id");
                    continue;
                }
            };
            if self.master.on_frame(&frame, rx_ns) {
                continue;
            }
            match self.gyro.decode(&frame) {
                Some(Ok(sample)) => self.gyro_pub.send(Stamp::sensor(rx_ns), &sample)?,
                Some(Err(e)) => self.rt.telemetry().reject(e.counter()),
                // Passed the filter but is no frame of ours (the filter and the decoders
                // disagree, or the simulator's bus delivered it): counted, never published.
                None => self.rt.telemetry().reject("can_unknown_id"),
            }
        }
        Ok(())
    }

    /// Both drives enabled and the link carrying frames: the only state the gate may forward in.
    fn drives_ready(&self) -> bool {
        self.master.drives_ready() && self.bus.link_up()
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
            drives_ready: self.drives_ready(),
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
        self.bus.maintain(now);
        self.master.poll(now, &mut self.out);
        self.flush()?;
        self.actuate(now)?;
        let link_up = self.bus.link_up();
        if link_up && !self.link_was_up && self.ever_ready {
            self.link_back_ns = Some(now);
        }
        self.link_was_up = link_up;
        let ready = self.drives_ready();
        if ready && !self.ever_ready {
            info!(process = self.rt.name(), "both drives enabled");
        }
        if ready && let Some(back) = self.link_back_ns.take() {
            info!(
                process = self.rt.name(),
                "both drives enabled again {} ms after the CAN link came back",
                now.saturating_sub(back) / MS
            );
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
        let link = self.bus.link_counts();
        let mut t = self.rt.telemetry();
        let m = &mut self.mirrored;
        for (name, value, last) in [
            ("gyro_lost", self.gyro.lost, &mut m.gyro_lost),
            ("drive_silent", c.silent, &mut m.silent),
            ("drive_faults", c.faults, &mut m.faults),
            ("sdo_timeouts", c.sdo_timeouts, &mut m.sdo_timeouts),
            ("can_link_down", link.downs, &mut m.link_downs),
            ("can_link_down_ms", link.down_ns / MS, &mut m.link_down_ms),
            ("can_tx_dropped", link.tx_dropped, &mut m.tx_dropped),
        ] {
            if value > *last {
                if name == "drive_silent" {
                    warn!("a drive fell silent: holding zero");
                }
                t.count(name, value - *last);
                *last = value;
            }
        }
        // Frames of a drive's ids that did not decode are rejected inputs, like the gyro's.
        if c.bad_frames > m.drive_bad_frames {
            for _ in m.drive_bad_frames..c.bad_frames {
                t.reject("drive_bad_frame");
            }
            m.drive_bad_frames = c.bad_frames;
        }
    }
}
