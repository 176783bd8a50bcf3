//! [`ControllerTask`]: the controller process's whole behaviour as plain code, between the messages
//! it receives and the track commands it publishes.
//!
//! It steps on new attitude estimates, decimated to the control rate, so a command is computed as
//! soon as the estimate it depends on exists and carries that estimate's origin (the gyro sample's):
//! the actuator gate measures sensor-to-command latency from it. Only an active controller's
//! commands are marked ACTIVE; otherwise it publishes zero speeds the gate will not forward. When the
//! attitude falls silent the shell calls [`ControllerTask::on_attitude_silent`], and the library
//! holds, then stops the tracks.
//!
//! The process (`main.rs`), the simulator's fast mode (`tools/stair_eval`) and `stairctl replay run`
//! call these same methods on the same messages, so the figures scored in simulation come from the
//! controller that drives the robot. Time is the messages' header times (CLOCK_MONOTONIC ns) and the
//! `now_ns` passed in.

use shm_types::{
    AttitudeEstimate, ControlMode, EstimatorStatus, Header, HeldInputs, LaserWalls, Message,
    ObservationStatus, Tally, TrackCommand, VisionEdges,
};
use stair_config::robot::RobotModel;

use crate::{
    Algorithm, Attitude, CentreObservation, Command, CommandStatus, Controller, ControllerParams,
    DesignError, Inputs, Phase, WallAhead,
};

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// A command to publish.
#[derive(Debug, Clone, Copy)]
pub struct Publish {
    pub command: TrackCommand,
    /// The estimate's header it was computed from; `None`: computed without one (the attitude fell
    /// silent), stamped as a fresh sample at the step's time.
    pub derived_from: Option<Header>,
    /// In operation: an active controller stepping on a healthy (OK) estimate. The control period's
    /// jitter is measured only between such steps; a forced or coasting step is a fault of its own.
    pub operating: bool,
    /// The library's input fault at this step, if any (counted under this name).
    pub fault: Option<&'static str>,
    /// The step's time (`now_ns`): the command's header carries it as its acquisition time, so a
    /// recording holds the time each command was computed for and a replay steps at it.
    pub at_ns: u64,
}

impl Publish {
    /// The start of the command's data chain: the estimate's origin (its gyro sample), or the
    /// step itself for a command computed without one.
    pub fn origin_ns(&self) -> u64 {
        self.derived_from.map_or(self.at_ns, |h| h.origin_ns)
    }
}

/// An observation held until it is due.
#[derive(Debug, Clone, Copy)]
enum Held {
    Laser(LaserWalls),
    Vision(VisionEdges),
}

/// Room for the observations of one alignment lag and then some.
const HELD_OBSERVATIONS: usize = 16;

/// The controller process between its ports.
#[derive(Debug, Clone)]
pub struct ControllerTask {
    control: Controller,
    algorithm: Algorithm,
    period_s: f64,
    gyro_period_s: f64,
    active: bool,
    last_step_s: Option<f64>,
    attitude: Option<(AttitudeEstimate, Header)>,
    /// The newest usable value of each observation, held with its header until a newer one comes:
    /// a frame or scan that saw nothing does not erase the last good one, the library's age limits
    /// decide when it is too old. ln(d_L/d_R) from the laser and from vision, vision's heading (the
    /// baseline steers on it), the laser's wall ahead.
    laser_centre: Option<(f64, Header)>,
    vision_centre: Option<(f64, Header)>,
    vision_heading: Option<(f64, Header)>,
    wall_ahead: Option<(f64, Header)>,
    /// Beyond this age the laser's centre gives way to vision's (controller.toml
    /// `centering.max_age_s`).
    centre_max_age_s: f64,
    /// Observations waiting for the step they are due at (`shm_types::align`).
    held: HeldInputs<Held, HELD_OBSERVATIONS>,
    not_held: Tally,
}

impl ControllerTask {
    /// Fails only if the heading controller's design fails (poles not placeable).
    pub fn new(robot: &RobotModel, params: &ControllerParams) -> Result<Self, DesignError> {
        let control = Controller::new(robot, params)?;
        Ok(Self {
            period_s: control.period_s(),
            control,
            algorithm: params.algorithm,
            gyro_period_s: 1.0 / robot.sensors.gyro.rate_hz,
            active: false,
            last_step_s: None,
            attitude: None,
            laser_centre: None,
            vision_centre: None,
            vision_heading: None,
            wall_ahead: None,
            centre_max_age_s: params.centering.max_age_s,
            held: HeldInputs::new((params.inputs.align_observations_s * 1e9).round() as u64),
            not_held: Tally::default(),
        })
    }

    /// The supervisor's ACTIVATE and DEACTIVATE.
    pub fn set_active(&mut self, active: bool) {
        self.active = active;
    }

    pub fn active(&self) -> bool {
        self.active
    }

    /// The supervisor's RESET: the climb sequence and the integrator start over.
    pub fn reset(&mut self) {
        self.control.reset();
    }

    /// The library, for what the messages do not carry (counters, the phase's detail).
    pub fn controller(&self) -> &Controller {
        &self.control
    }

    /// An attitude estimate, kept as the newest; `false` when it is INVALID or INITIALISING and
    /// so not used (the shell counts it as `attitude_unusable`).
    pub fn on_attitude(&mut self, a: &AttitudeEstimate, header: &Header) -> bool {
        if a.status == EstimatorStatus::INVALID || a.status == EstimatorStatus::INITIALISING {
            return false;
        }
        self.attitude = Some((*a, *header));
        true
    }

    /// A step on the newest estimate, when a control period has passed since the last one (half a
    /// gyro period of slack for the gyro's own jitter), so the control period stays a whole number
    /// of gyro periods. Called after each batch of estimates, so a late batch steps once, on the
    /// freshest.
    pub fn step_if_due(&mut self, now_ns: u64) -> Option<Publish> {
        let (a, header) = self.attitude?;
        let t = secs(header.acquired_ns);
        if self
            .last_step_s
            .is_some_and(|last| t - last < self.period_s - 0.5 * self.gyro_period_s)
        {
            return None;
        }
        self.last_step_s = Some(t);
        self.apply_due(now_ns);
        let inputs = self.inputs(now_ns, true);
        let cmd = self.control.step(&inputs);
        Some(Publish {
            command: track_command(&cmd, self.active),
            derived_from: Some(header),
            operating: self.active && a.status == EstimatorStatus::OK,
            fault: cmd.fault.map(|f| f.name()),
            at_ns: now_ns,
        })
    }

    /// No estimate for longer than the controller accepts: step without one (the library holds the
    /// last command briefly, then stops), so the tracks never run on stale data.
    pub fn on_attitude_silent(&mut self, now_ns: u64) -> Publish {
        self.apply_due(now_ns);
        let inputs = self.inputs(now_ns, false);
        let cmd = self.control.step(&inputs);
        Publish {
            command: track_command(&cmd, self.active),
            derived_from: None,
            operating: false,
            fault: cmd.fault.map(|f| f.name()),
            at_ns: now_ns,
        }
    }

    /// Laser walls, seen from the first step they are due at.
    pub fn on_laser(&mut self, w: &LaserWalls, header: &Header) {
        self.take(Held::Laser(*w), header);
    }

    /// Vision edges, seen from the first step they are due at.
    pub fn on_vision(&mut self, e: &VisionEdges, header: &Header) {
        self.take(Held::Vision(*e), header);
    }

    /// Observations that could not be held since the last call (`input_late`,
    /// `input_hold_full`): taken at arrival, where a replay may take them elsewhere.
    pub fn drain_not_held(&mut self) -> impl Iterator<Item = (&'static str, u64)> + use<> {
        self.not_held.drain()
    }

    fn take(&mut self, held: Held, header: &Header) {
        if let Err(why) = self.held.hold(held, header) {
            self.not_held.add(why.name());
            self.apply(held, header);
        }
    }

    fn apply_due(&mut self, now_ns: u64) {
        while let Some((held, header)) = self.held.take_due(now_ns) {
            self.apply(held, &header);
        }
    }

    fn apply(&mut self, held: Held, header: &Header) {
        match held {
            Held::Laser(w) => self.apply_laser(&w, header),
            Held::Vision(e) => self.apply_vision(&e, header),
        }
    }

    /// Laser walls: the centre when the scan saw both walls at real distances, the wall ahead
    /// when it saw one.
    fn apply_laser(&mut self, w: &LaserWalls, header: &Header) {
        if w.status == ObservationStatus::OK
            && let Some(r) = ln_ratio(w.d_left_m / w.d_right_m)
        {
            self.laser_centre = Some((r, *header));
        }
        if w.status.has_heading() && w.wall_ahead_m > 0.0 {
            self.wall_ahead = Some((w.wall_ahead_m, *header));
        }
    }

    /// Vision edges: the heading when the frame had one, the centre when it saw both walls'
    /// contacts.
    fn apply_vision(&mut self, e: &VisionEdges, header: &Header) {
        if e.status.has_heading() {
            self.vision_heading = Some((e.heading_rad, *header));
        }
        if e.status == ObservationStatus::OK
            && let Some(r) = ln_ratio(e.d_ratio)
        {
            self.vision_centre = Some((r, *header));
        }
    }

    /// The library's inputs at `now_ns`. The paper's algorithm steers on the fused estimate; the
    /// baseline (paper's reference \[3\]) on the vision heading alone, with pitch (for the climb
    /// sequence) and yaw rate still from the estimate. `with_attitude`: the newest estimate is
    /// current (false when it fell silent).
    fn inputs(&self, now_ns: u64, with_attitude: bool) -> Inputs {
        let age = |h: &Header| secs(now_ns.saturating_sub(h.acquired_ns));
        let estimate = self
            .attitude
            .as_ref()
            .filter(|_| with_attitude)
            .map(|(a, h)| Attitude {
                pitch_rad: a.pitch_rad,
                heading_rad: a.heading_rad,
                yaw_rate_rad_s: a.rates_rad_s[2],
                age_s: age(h),
            });
        let centre_at = |&(ln_ratio, h): &(f64, Header)| CentreObservation {
            ln_ratio,
            age_s: age(&h),
        };
        let (attitude, centre) = match self.algorithm {
            // The laser's centre while it is fresh enough to steer on, else vision's.
            Algorithm::ModelBased => {
                let laser = self
                    .laser_centre
                    .as_ref()
                    .filter(|(_, h)| age(h) <= self.centre_max_age_s);
                (estimate, laser.or(self.vision_centre.as_ref()).map(centre_at))
            }
            Algorithm::Baseline => {
                // The newest frame's heading, held between frames (the library updates its law at
                // its own 4 Hz): a step between two frames is not a step without an attitude.
                let attitude = self
                    .vision_heading
                    .as_ref()
                    .zip(estimate)
                    .map(|(&(heading_rad, h), est)| Attitude {
                        heading_rad,
                        age_s: age(&h),
                        ..est
                    });
                (attitude, self.vision_centre.as_ref().map(centre_at))
            }
        };
        let wall_ahead = self.wall_ahead.as_ref().map(|&(distance_m, h)| WallAhead {
            distance_m,
            age_s: age(&h),
        });
        Inputs {
            time_s: secs(now_ns),
            attitude,
            centre,
            wall_ahead,
        }
    }
}

/// ln of a centre ratio d_L/d_R, when it is a usable one (finite and positive: both walls seen at
/// real distances). The one rule for what the controller steers on, and what tools log as its centre.
pub fn ln_ratio(ratio: f64) -> Option<f64> {
    (ratio.is_finite() && ratio > 0.0).then(|| ratio.ln())
}

/// The message for `cmd`: marked ACTIVE only while the supervisor has activated the controller and
/// the library computed (or briefly holds) a command; otherwise zero speeds.
pub fn track_command(cmd: &Command, active: bool) -> TrackCommand {
    let mut m = TrackCommand::zeroed();
    m.arm_angle_rad = cmd.arm_angle_deg.to_radians();
    m.phase = phase_code(cmd.phase);
    m.mode = match (active, cmd.status) {
        (false, _) => ControlMode::INACTIVE,
        (true, CommandStatus::Stopped) => ControlMode::STOPPING,
        (true, _) => ControlMode::ACTIVE,
    };
    if m.mode == ControlMode::ACTIVE {
        m.left_m_s = cmd.left_m_s;
        m.right_m_s = cmd.right_m_s;
    }
    m
}

/// The phase as one byte for the message (and the tools).
pub fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Approach => 0,
        Phase::Mount => 1,
        Phase::Climb => 2,
        Phase::Levelling => 3,
        Phase::Done => 4,
        Phase::Aborted(_) => 5,
    }
}
