//! [`Stack`]: the robot's software as one [`Autonomy`]: the perception, estimator and controller
//! processes' own tasks (`perception::task`, `estimator::task`, `controller::task`), fed the
//! messages their processes receive, with delay lines standing in for the shared-memory hops.
//!
//! What stands in for the rest of the process set, and why it is faithful:
//! - Acquisition: each simulator sample becomes the message the acquisition process publishes for
//!   it (the same fields, the sample's time as the header's acquisition time). The simulator's
//!   devices already model the sensors' own delays (the laser's telegram, the frame grabber, the
//!   tilt sensor's serial word).
//! - The hops: a sensor message reaches its task at once; a perception result reaches the estimator
//!   and the controller `delays.*` later (its compute time); estimates and commands flow at once.
//! - The supervisor: the estimator is active from the start (it is activated once configured and
//!   converges while the controller waits); the controller is activated at the first OK estimate,
//!   as the supervisor's rule activates it once the estimator is healthy.
//! - The actuator gate: the newest command is the drives' set-point until the next (zero-order
//!   hold); a command that is not ACTIVE is zero speed.

use std::cell::RefCell;

use controller::Controller;
use controller::task::{ControllerTask, ln_ratio};
use estimator::AttitudeFilter;
use estimator::task::EstimatorTask;
use perception::task::PerceptionTask;
use serde::Serialize;
use shm_types::{ControlMode, EstimatorStatus, Header, Message, SourceId};
use stair_config::robot::RobotModel;
use stairsim::sensors::camera::Frame;
use stairsim::sensors::gyro::GyroSample;
use stairsim::sensors::laser::Scan;
use stairsim::sensors::tilt::TiltSample;
use stairsim::{Autonomy, TrackFeedback};

use crate::delay::DelayLine;
use crate::params::{DelayParams, EvalParams, WiringParams};
use crate::run::Profile;
use crate::sim_io;

/// Counts of what went through the pipeline in one climb.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PipelineStats {
    pub scans: u64,
    pub laser_observations: u64,
    pub frames: u64,
    pub vision_observations: u64,
    /// Headings and tilts fused by the estimator, and refused by it (gate, range, age).
    pub headings_fused: u64,
    pub headings_refused: u64,
    pub headings_fused_late: u64,
    pub tilts_fused: u64,
    pub tilts_refused: u64,
    /// Samples a task refused (malformed, faulty), over all tasks.
    pub samples_refused: u64,
    /// Inputs the controller refused (attitude, centre, wall ahead), over all steps.
    pub controller_rejections: u64,
    /// Track commands the controller published.
    pub commands: u64,
}

/// A message on its way from one task to the next.
#[derive(Debug, Clone, Copy)]
enum Hop {
    Tilt(shm_types::TiltSample, Header),
    Walls(shm_types::LaserWalls, Header),
    Edges(shm_types::VisionEdges, Header),
}

/// The robot's software in the simulator's fast mode.
#[derive(Debug)]
pub struct Stack {
    wiring: WiringParams,
    delays: DelayParams,
    /// In a cell: the simulator asks whether a frame is wanted (the vision rate's decision) before
    /// it renders one, through `&self`.
    perception: RefCell<PerceptionTask>,
    estimator: EstimatorTask,
    controller: ControllerTask,
    /// The camera message is 300 KB: one, reused.
    frame: Box<shm_types::CameraFrame>,
    pending: DelayLine<Hop>,
    seq: u64,
    /// The newest track command: the drives' set-point.
    tracks: shm_types::TrackCommand,
    stats: PipelineStats,
    log: Option<Vec<LogEntry>>,
}

/// One line of the optional event log (for diagnosis and plots; off by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LogEntry {
    /// A perception result handed over at `t`, taken at `measured_s`.
    Laser {
        t: f64,
        measured_s: f64,
        heading_rad: f64,
        ln_ratio: Option<f64>,
    },
    Vision {
        t: f64,
        measured_s: f64,
        heading_rad: f64,
        ln_ratio: Option<f64>,
    },
    /// A controller step: the estimate it acted on and what it commanded.
    Step {
        t: f64,
        heading_rad: Option<f64>,
        yaw_rate_rad_s: Option<f64>,
        left_m_s: f64,
        right_m_s: f64,
    },
}

fn ns(s: f64) -> u64 {
    (s.max(0.0) * 1e9).round() as u64
}

impl Stack {
    /// The stack for `profile` on `robot`; fails only if the controller's design fails.
    pub fn new(
        profile: &Profile,
        robot: &RobotModel,
        eval: &EvalParams,
    ) -> Result<Self, controller::DesignError> {
        let mut estimator = EstimatorTask::new(&profile.estimator, robot, None, 0);
        estimator.set_active(true);
        Ok(Self {
            perception: RefCell::new(PerceptionTask::new(robot, &profile.perception)),
            estimator,
            controller: ControllerTask::new(robot, &profile.controller)?,
            frame: Box::new(shm_types::CameraFrame::zeroed()),
            wiring: eval.wiring.clone(),
            delays: eval.delays.clone(),
            pending: DelayLine::default(),
            seq: 0,
            tracks: shm_types::TrackCommand::zeroed(),
            stats: PipelineStats::default(),
            log: None,
        })
    }

    /// Record every perception result and controller step from now on (see [`LogEntry`]).
    pub fn enable_log(&mut self) {
        self.log.get_or_insert_with(Vec::new);
    }

    pub fn log(&self) -> &[LogEntry] {
        self.log.as_deref().unwrap_or(&[])
    }

    fn record(&mut self, e: LogEntry) {
        if let Some(l) = &mut self.log {
            l.push(e);
        }
    }

    pub fn stats(&self) -> PipelineStats {
        let mut s = self.stats;
        s.controller_rejections = self.controller.controller().rejections().total();
        let c = self.estimator.filter().counters();
        s.headings_fused = c.laser_heading.accepted + c.vision_heading.accepted;
        s.headings_refused = c.laser_heading.rejected.total() + c.vision_heading.rejected.total();
        s.headings_fused_late = c.laser_heading.fused_late + c.vision_heading.fused_late;
        s.tilts_fused = c.tilt.accepted;
        s.tilts_refused = c.tilt.rejected.total();
        s
    }

    pub fn controller(&self) -> &Controller {
        self.controller.controller()
    }

    pub fn filter(&self) -> Option<&AttitudeFilter> {
        Some(self.estimator.filter())
    }

    /// The newest track command.
    pub fn last_command(&self) -> &shm_types::TrackCommand {
        &self.tracks
    }

    /// A header for a sample acquired at `acquired_s` and published at `published_s`.
    fn header(&mut self, acquired_s: f64, published_s: f64) -> Header {
        self.seq += 1;
        Header {
            seq: self.seq,
            acquired_ns: ns(acquired_s),
            published_ns: ns(published_s),
            origin_ns: ns(acquired_s),
            source: SourceId::default(),
            flags: 0,
        }
    }

    /// Hand every message due by `now_s` to the tasks that subscribe to it.
    fn release(&mut self, now_s: f64) {
        while let Some(hop) = self.pending.pop_due(now_s) {
            match hop {
                Hop::Tilt(s, h) => self.estimator.on_tilt(&s, &h),
                Hop::Walls(w, h) => {
                    self.controller.on_laser(&w, &h);
                    self.estimator.on_laser(&w, &h);
                }
                Hop::Edges(e, h) => {
                    self.controller.on_vision(&e, &h);
                    self.estimator.on_vision(&e, &h);
                }
            }
        }
    }

    /// The estimator's refusals of held inputs, applied at its last gyro sample.
    fn count_refused(&mut self) {
        self.stats.samples_refused += self.estimator.drain_refused().map(|(_, n)| n).sum::<u64>();
    }

    /// An estimate reaches the controller: activated at the first OK one, and a step if due.
    fn on_estimate(&mut self, a: &shm_types::AttitudeEstimate, header: &Header, now_s: f64) {
        if a.status == EstimatorStatus::OK {
            self.controller.set_active(true);
        }
        if !self.controller.on_attitude(a, header) {
            return;
        }
        let Some(p) = self.controller.step_if_due(ns(now_s)) else {
            return;
        };
        self.stats.commands += 1;
        self.tracks = p.command;
        self.record(LogEntry::Step {
            t: now_s,
            heading_rad: Some(a.heading_rad),
            yaw_rate_rad_s: Some(a.rates_rad_s[2]),
            left_m_s: p.command.left_m_s,
            right_m_s: p.command.right_m_s,
        });
    }
}

impl Autonomy for Stack {
    /// Commands follow estimates (the controller steps on them); the drives are asked at every
    /// physics step and hold the newest.
    fn command_period_s(&self) -> Option<f64> {
        None
    }

    fn track_feedback_period_s(&self) -> Option<f64> {
        Some(self.wiring.motor_feedback_period_s)
    }

    fn on_tracks(&mut self, t: f64, s: &TrackFeedback) {
        self.release(t);
        let mut fb = shm_types::MotorFeedback::zeroed();
        (fb.left_m_s, fb.right_m_s) = (s.left_m_s, s.right_m_s);
        (fb.commanded_left_m_s, fb.commanded_right_m_s) = (self.tracks.left_m_s, self.tracks.right_m_s);
        let h = self.header(s.measured_s, t);
        self.estimator.on_motor_feedback(&fb, &h);
    }

    fn on_gyro(&mut self, t: f64, s: &GyroSample) {
        self.release(t);
        let mut g = shm_types::GyroSample::zeroed();
        g.rates_rad_s = s.rate_rad_s;
        for (axis, &saturated) in s.saturated.iter().enumerate() {
            if saturated {
                g.flags |= shm_types::GyroSample::SATURATED_X << axis;
            }
        }
        let h = self.header(s.measured_s, t);
        let out = self.estimator.on_gyro(&g, &h);
        self.count_refused();
        match out {
            Ok(Some(out)) => {
                if let Some(a) = out.attitude {
                    // The estimate derives from the gyro sample: its header's times are the gyro's.
                    self.on_estimate(&a, &h, t);
                }
            }
            Ok(None) => {}
            Err(_) => self.stats.samples_refused += 1,
        }
    }

    fn on_tilt(&mut self, t: f64, s: &TiltSample) {
        let mut m = shm_types::TiltSample::zeroed();
        (m.pitch_rad, m.roll_rad) = (s.pitch_rad, s.roll_rad);
        // The TCM2's E002: the angles pinned at the range.
        (m.valid, m.error_code) = if s.out_of_range { (0, 2) } else { (1, 0) };
        let h = self.header(s.measured_s, t + self.delays.tilt_s);
        self.pending.push(t + self.delays.tilt_s, Hop::Tilt(m, h));
        self.release(t);
    }

    fn on_scan(&mut self, t: f64, scan: &Scan) {
        let msg = sim_io::scan_message(scan);
        // The scan's sequence number seeds the extractor's sampling (the process: the header's).
        let seq = self.stats.scans + 1;
        let o = match self.perception.get_mut().on_scan(&msg, seq) {
            Ok(Some(o)) => {
                self.stats.scans = seq;
                o
            }
            Ok(None) => return,
            Err(_) => {
                self.stats.samples_refused += 1;
                return;
            }
        };
        let walls = o.message;
        self.stats.laser_observations += u64::from(o.nothing_seen.is_none());
        let arrives = t + self.delays.laser_s;
        if o.nothing_seen.is_none() {
            self.record(LogEntry::Laser {
                t: arrives,
                measured_s: scan.measured_s,
                heading_rad: walls.heading_rad,
                ln_ratio: ln_ratio(walls.d_left_m / walls.d_right_m)
                    .filter(|_| walls.status == shm_types::ObservationStatus::OK),
            });
        }
        // Taken at the scan's time, published when its result is ready: the estimator fuses it at
        // either (estimator.toml `process.fuse_headings_at`).
        let h = self.header(scan.measured_s, arrives);
        self.pending.push(arrives, Hop::Walls(walls, h));
        self.release(t);
    }

    fn wants_frame(&self, t: f64) -> bool {
        self.perception.borrow_mut().frame_due(ns(t))
    }

    fn on_frame(&mut self, t: f64, frame: &Frame) {
        self.stats.frames += 1;
        if !sim_io::fill_frame(frame, &mut self.frame) {
            self.stats.samples_refused += 1;
            return;
        }
        // Found due by `wants_frame` before the simulator rendered it.
        let o = self.perception.get_mut().observe_frame(&self.frame);
        self.stats.vision_observations += u64::from(o.nothing_seen.is_none());
        let edges = o.message;
        let arrives = t + self.delays.vision_s;
        if o.nothing_seen.is_none() {
            self.record(LogEntry::Vision {
                t: arrives,
                measured_s: frame.captured_s,
                heading_rad: edges.heading_rad,
                ln_ratio: ln_ratio(edges.d_ratio)
                    .filter(|_| edges.status == shm_types::ObservationStatus::OK),
            });
        }
        let h = self.header(frame.captured_s, arrives);
        self.pending.push(arrives, Hop::Edges(edges, h));
        self.release(t);
    }

    fn command(&mut self, t: f64) -> stairsim::Command {
        self.release(t);
        let c = &self.tracks;
        let moving = c.mode == ControlMode::ACTIVE;
        stairsim::Command {
            left_m_s: if moving { c.left_m_s } else { 0.0 },
            right_m_s: if moving { c.right_m_s } else { 0.0 },
            arm_rad: c.arm_angle_rad,
        }
    }
}
