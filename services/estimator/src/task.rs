//! [`EstimatorTask`]: the estimator process's whole behaviour as plain code, between the messages it
//! receives and the ones it publishes.
//!
//! The process (`main.rs`) only opens the ports, hands each received sample with its header to the
//! method of its topic, publishes what comes back and counts what is refused. The simulator's fast
//! mode (`tools/stair_eval`) and `stairctl replay run` call the same methods on the same messages,
//! so the estimate they score is the one the robot flies on. Time is the samples' own header times
//! (CLOCK_MONOTONIC ns), or `now_ns` where the task needs the present (resuming, coasting).

use shm_types::{
    EstimatorCheckpoint, EstimatorStatus, GyroSample, Header, HeldInputs, LaserWalls, MotorFeedback, Tally,
    TiltSample, VisionEdges,
};
use stair_config::robot::{GRAVITY, RobotModel};

use crate::params::FuseAt;
use crate::update::predicted_heading;
use crate::{
    AttitudeEstimate, AttitudeFilter, EstimatorParams, FilterSettings, HeadingMeasurement, HeadingModel,
    HeadingSource, JplQuat, MotionSettings, Rejection, SensorLimits, Status, TrackMotion,
};

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Why a sample was not used: the name it is counted under in the heartbeat.
pub type Refused = &'static str;

/// What one gyro sample produced.
#[derive(Debug, Clone, Copy)]
pub struct GyroOutput {
    /// The filter's state to checkpoint (every propagated sample, active or not, so a restarted
    /// estimator resumes warm).
    pub checkpoint: EstimatorCheckpoint,
    /// The estimate to publish, derived from the gyro sample: only while the supervisor has the
    /// estimator active.
    pub attitude: Option<shm_types::AttitudeEstimate>,
}

/// How the task was started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// From the checkpoint of the previous instance (its age at start, s).
    Resumed { age_s: f64 },
    /// From the first tilt and heading.
    Cold,
}

/// The estimator process between its ports.
#[derive(Debug, Clone)]
pub struct EstimatorTask {
    filter: AttitudeFilter,
    motion: TrackMotion,
    tilt_var_rad2: f64,
    fuse_headings_at: FuseAt,
    last_rates: [f64; 3],
    active: bool,
    generation: u64,
    start: Start,
    /// Inputs waiting for the gyro sample they are due at (`shm_types::align`).
    held: HeldInputs<Held, HELD_INPUTS>,
    refused: Tally,
    not_held: Tally,
    /// Gyro samples taken, and the first one's publish time (inputs published before it are
    /// dropped).
    gyro_samples: u64,
    first_gyro_published_ns: Option<u64>,
}

/// What an input published before the first gyro sample is counted under.
pub const BEFORE_START: &str = "input_before_start";

/// Room for the inputs of one alignment margin and then some: a drive report, a tilt
/// and a heading or two are held at a time.
const HELD_INPUTS: usize = 32;

/// An input held until it is due.
#[derive(Debug, Clone, Copy)]
enum Held {
    Tilt(TiltSample),
    Motor(MotorFeedback),
    Laser(LaserWalls),
    Vision(VisionEdges),
}

impl EstimatorTask {
    /// The task for `params` on `robot`, resumed from `checkpoint` when it is at most
    /// `process.resume_max_age_s` old at `now_ns` and usable, cold otherwise.
    pub fn new(
        params: &EstimatorParams,
        robot: &RobotModel,
        checkpoint: Option<&EstimatorCheckpoint>,
        now_ns: u64,
    ) -> Self {
        let settings = FilterSettings::new(params, SensorLimits::from_robot(robot));
        let resumed = checkpoint.and_then(|c| resume(c, settings, params.process.resume_max_age_s, now_ns));
        let start = match resumed {
            Some((_, age_s)) => Start::Resumed { age_s },
            None => Start::Cold,
        };
        Self {
            filter: resumed.map_or_else(|| AttitudeFilter::new(settings), |(f, _)| f),
            motion: TrackMotion::new(MotionSettings::new(params, robot)),
            tilt_var_rad2: params.process.tilt_sigma_deg.to_radians().powi(2),
            fuse_headings_at: params.process.fuse_headings_at,
            last_rates: [0.0; 3],
            active: false,
            generation: checkpoint.map_or(0, |c| c.generation),
            start,
            held: HeldInputs::new((params.process.align_inputs_s * 1e9).round() as u64),
            refused: Tally::default(),
            not_held: Tally::default(),
            gyro_samples: 0,
            first_gyro_published_ns: None,
        }
    }

    pub fn start(&self) -> Start {
        self.start
    }

    /// The supervisor's ACTIVATE and DEACTIVATE: the filter runs either way, estimates are
    /// published only while active.
    pub fn set_active(&mut self, active: bool) {
        self.active = active;
    }

    pub fn active(&self) -> bool {
        self.active
    }

    /// The supervisor's RESET: converge again from the next tilt and heading.
    pub fn reset(&mut self) {
        self.filter.reset();
    }

    /// The filter itself, for what the messages do not carry (counters, diagnostics).
    pub fn filter(&self) -> &AttitudeFilter {
        &self.filter
    }

    /// A gyro sample: propagate to its time, apply every held input due by then (tilt, drive
    /// reports, headings, in due order), checkpoint, and the estimate at its time.
    ///
    /// Inputs are applied at the first gyro sample acquired at or after their publish time plus
    /// `process.align_inputs_s`, not when they arrive (`shm_types::align`): so the process, the
    /// simulator's fast mode and a replay of a recording give the same estimate for each sample.
    pub fn on_gyro(&mut self, sample: &GyroSample, header: &Header) -> Result<Option<GyroOutput>, Refused> {
        self.gyro_samples += 1;
        self.first_gyro_published_ns.get_or_insert(header.published_ns);
        let propagated = if sample.flags & GyroSample::BOARD_FAULT != 0 {
            Err("gyro_board_fault")
        } else {
            self.filter
                .propagate(secs(header.acquired_ns), sample.rates_rad_s)
                .map(|_| ())
                .map_err(Rejection::name)
        };
        if propagated.is_ok() {
            self.last_rates = sample.rates_rad_s;
        }
        // Due inputs are applied at a refused sample too: their time has come either way.
        self.apply_due(header.acquired_ns);
        propagated?;
        let Some(estimate) = self.filter.estimate() else {
            return Ok(None);
        };
        self.generation += 1;
        Ok(Some(GyroOutput {
            checkpoint: checkpoint(&estimate, header.acquired_ns, self.generation),
            attitude: self.active.then(|| {
                let mut m = message(&estimate, &sample.rates_rad_s);
                m.gyro_samples = self.gyro_samples;
                m
            }),
        }))
    }

    /// The gyros fell silent past their deadline: coast (the covariance grows honestly), and the
    /// DEGRADED estimate to publish if active.
    pub fn on_gyro_silent(&mut self, now_ns: u64) -> Option<shm_types::AttitudeEstimate> {
        self.filter.coast(secs(now_ns));
        self.apply_due(now_ns);
        let estimate = self.filter.estimate().filter(|_| self.active)?;
        let mut msg = message(&estimate, &[0.0; 3]);
        msg.status = EstimatorStatus::DEGRADED;
        msg.gyro_samples = self.gyro_samples;
        Some(msg)
    }

    /// An inclinometer reading, applied when due (see [`EstimatorTask::on_gyro`]): the tracks'
    /// acceleration taken out, fused at its time.
    pub fn on_tilt(&mut self, s: &TiltSample, header: &Header) {
        self.take(Held::Tilt(*s), header);
    }

    /// A drive report, applied when due: the tracks' speeds, for the acceleration taken out of the
    /// tilt.
    pub fn on_motor_feedback(&mut self, fb: &MotorFeedback, header: &Header) {
        self.take(Held::Motor(*fb), header);
    }

    /// The laser's heading, applied when due and fused at the time its scan was taken (the
    /// processing delay is absorbed by the filter's history).
    pub fn on_laser(&mut self, w: &LaserWalls, header: &Header) {
        self.take(Held::Laser(*w), header);
    }

    /// The vision heading, as the laser's.
    pub fn on_vision(&mut self, e: &VisionEdges, header: &Header) {
        self.take(Held::Vision(*e), header);
    }

    /// What was refused when applied since the last call, by the name each is counted under (the
    /// shell adds them to the heartbeat's rejections after each wake-up).
    pub fn drain_refused(&mut self) -> impl Iterator<Item = (Refused, u64)> + use<> {
        self.refused.drain()
    }

    /// Inputs that could not be held since the last call (`input_late`, `input_hold_full`:
    /// applied at arrival, where a replay may apply them elsewhere), and those dropped as
    /// published before the first gyro sample ([`BEFORE_START`]).
    pub fn drain_not_held(&mut self) -> impl Iterator<Item = (&'static str, u64)> + use<> {
        self.not_held.drain()
    }

    /// Inputs held for a later gyro sample.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Hold an input for the gyro sample it is due at; one that is already late (or finds the
    /// buffer full) is applied now, and counted.
    fn take(&mut self, input: Held, header: &Header) {
        // Published before the first gyro sample: the filter had not started, and which of these
        // a process received depends on when it subscribed. Dropped by the stamp, so a replay
        // drops the same ones.
        if self
            .first_gyro_published_ns
            .is_none_or(|first| header.published_ns < first)
        {
            self.not_held.add(BEFORE_START);
            return;
        }
        if let Err(why) = self.held.hold(input, header) {
            self.not_held.add(why.name());
            self.apply(input, header);
        }
    }

    /// Every held input due by `now_ns`, in due order.
    fn apply_due(&mut self, now_ns: u64) {
        while let Some((input, header)) = self.held.take_due(now_ns) {
            self.apply(input, &header);
        }
    }

    fn apply(&mut self, input: Held, header: &Header) {
        let outcome = match input {
            Held::Tilt(s) => self.apply_tilt(&s, header),
            Held::Motor(fb) => self.apply_motor_feedback(&fb, header),
            // A scan or frame that saw no wall carries no heading and is not fused.
            Held::Laser(w) if w.status.has_heading() => {
                self.fuse_heading(header, w.heading_rad, w.heading_var_rad2, HeadingSource::Laser)
            }
            Held::Vision(e) if e.status.has_heading() => {
                self.fuse_heading(header, e.heading_rad, e.heading_var_rad2, HeadingSource::Vision)
            }
            Held::Laser(_) | Held::Vision(_) => Ok(()),
        };
        if let Err(why) = outcome {
            self.refused.add(why);
        }
    }

    fn apply_tilt(&mut self, s: &TiltSample, header: &Header) -> Result<(), Refused> {
        if s.valid == 0 {
            // E002 (out of range, the angles pinned at the limit) is a saturated inclinometer;
            // any other flagged fault leaves the angles unusable too.
            let r = if s.error_code == 2 {
                Rejection::Saturated
            } else {
                Rejection::OutOfRange
            };
            self.filter.refuse_tilt(r);
            return Err(r.name());
        }
        let t = secs(header.acquired_ns);
        let (m, _) =
            self.motion
                .inclinometer_measurement(t, t, s.pitch_rad, s.roll_rad, self.tilt_var_rad2, GRAVITY);
        self.filter.update_tilt(&m).map(|_| ()).map_err(Rejection::name)
    }

    /// A silent drive's speed is not known, so its report is not used (and not counted as refused).
    fn apply_motor_feedback(&mut self, fb: &MotorFeedback, header: &Header) -> Result<(), Refused> {
        if fb.faults & (MotorFeedback::LEFT_SILENT | MotorFeedback::RIGHT_SILENT) != 0 {
            return Ok(());
        }
        let bias = self.filter.estimate().map(|e| e.gyro_bias_rad_s);
        self.motion
            .push_report(
                secs(header.acquired_ns),
                fb.left_m_s,
                fb.right_m_s,
                self.last_rates,
                bias,
            )
            .map_err(Rejection::name)
    }

    fn fuse_heading(
        &mut self,
        header: &Header,
        heading_rad: f64,
        variance_rad2: f64,
        source: HeadingSource,
    ) -> Result<(), Refused> {
        // Both measure the heading in the body plane (parallel to the flight on the stairs).
        let at_ns = match self.fuse_headings_at {
            FuseAt::Measurement => header.acquired_ns,
            FuseAt::Arrival => header.published_ns,
        };
        let m = HeadingMeasurement {
            t: secs(at_ns),
            heading_rad,
            variance_rad2,
            source,
            model: HeadingModel::BodyPlane,
        };
        self.filter
            .update_heading(&m)
            .map(|_| ())
            .map_err(Rejection::name)
    }
}

/// The published estimate. Its heading is the one perception and the controller mean: measured in
/// the body plane (parallel to the flight on the stairs), the paper's theta; its rates are the
/// sample's less the estimated bias.
pub fn message(e: &AttitudeEstimate, raw_rates: &[f64; 3]) -> shm_types::AttitudeEstimate {
    use shm_types::Message;
    let mut m = shm_types::AttitudeEstimate::zeroed();
    m.q_jpl = [e.q.v.x, e.q.v.y, e.q.v.z, e.q.w];
    for (i, raw) in raw_rates.iter().enumerate() {
        m.gyro_bias_rad_s[i] = e.gyro_bias_rad_s[i];
        m.rates_rad_s[i] = raw - e.gyro_bias_rad_s[i];
    }
    for r in 0..6 {
        for c in 0..6 {
            m.covariance[r * 6 + c] = e.covariance[(r, c)];
        }
    }
    m.heading_rad = predicted_heading(&e.q, HeadingModel::BodyPlane).unwrap_or(e.heading_rad);
    m.pitch_rad = e.pitch_rad;
    m.roll_rad = e.roll_rad;
    m.status = match e.status {
        Status::Initialising => EstimatorStatus::INITIALISING,
        Status::Ok => EstimatorStatus::OK,
        Status::Degraded(_) => EstimatorStatus::DEGRADED,
    };
    m
}

fn checkpoint(e: &AttitudeEstimate, valid_at_ns: u64, generation: u64) -> EstimatorCheckpoint {
    use shm_types::Message;
    let mut c = EstimatorCheckpoint::zeroed();
    c.valid_at_ns = valid_at_ns;
    c.q_jpl = [e.q.v.x, e.q.v.y, e.q.v.z, e.q.w];
    c.gyro_bias_rad_s = e.gyro_bias_rad_s.into();
    for r in 0..6 {
        for col in 0..6 {
            c.covariance[r * 6 + col] = e.covariance[(r, col)];
        }
    }
    c.generation = generation;
    c
}

/// The filter resumed from `c` with its age at `now_ns`, if it is fresh and usable.
fn resume(
    c: &EstimatorCheckpoint,
    settings: FilterSettings,
    max_age_s: f64,
    now_ns: u64,
) -> Option<(AttitudeFilter, f64)> {
    let age = secs(now_ns.saturating_sub(c.valid_at_ns));
    if c.valid_at_ns == 0 || age > max_age_s {
        return None;
    }
    let q = JplQuat::new(c.q_jpl[0], c.q_jpl[1], c.q_jpl[2], c.q_jpl[3]);
    let (heading, pitch, roll) = q.yaw_pitch_roll();
    let from = AttitudeEstimate {
        t: secs(c.valid_at_ns),
        q,
        heading_rad: heading,
        pitch_rad: pitch,
        roll_rad: roll,
        gyro_bias_rad_s: c.gyro_bias_rad_s.into(),
        covariance: nalgebra::Matrix6::from_row_slice(&c.covariance),
        heading_sigma_rad: 0.0,
        tilt_sigma_rad: 0.0,
        status: Status::Ok,
    };
    Some((AttitudeFilter::resume(settings, &from)?, age))
}
