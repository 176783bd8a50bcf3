//! The estimator's accuracy in a climb: its heading and gyro bias estimates against what only the
//! simulator knows (issue 6: heading error RMS <= 0.5 deg during the ascent, bias estimates that
//! converge).
//!
//! What is compared, and why it is like with like:
//! - Heading. The controller and both heading sensors use the body-plane heading (the staircase's
//!   y axis seen in the body's x-y plane, [`body_plane_heading`]); the filter's
//!   `heading_rad` is instead the ZYX yaw of the same attitude, which on the 34 deg flight is
//!   `atan(tan(theta) / cos(pitch))`, about 20 % larger. The truth's `Truth::heading` is the
//!   simulator's support-plane yaw theta; with `R_SB = Ry(-slope) Rz(theta) Rx(roll)` the
//!   body-plane heading is exactly `atan2(sin(theta), cos(theta) cos(roll))`, theta to second order
//!   in the roll. So the error is the estimate's body-plane heading minus the TRUE body-plane
//!   heading computed from the simulator's orientation (the quantity the estimate claims to be);
//!   the ZYX yaw error against `Truth::yaw_zyx` is reported beside it as a check.
//! - Time. Each comparison is at an instant when the estimate is stamped with the simulator's
//!   current time (every gyro sample, as the gyro reaches the software at once), against the truth
//!   of that instant. No interpolation, no lag is hidden.
//! - Ascent interval. As `stairsim::metrics`: from the first physics step with O at or past the
//!   foot of the first riser to the first at or past the last nosing.
//! - Pitch and roll. The estimate's ZYX pitch and roll against `Truth::pitch`/`roll` (both the
//!   angles of the up direction seen in the body, `stairsim::sensors::pitch_roll`), at the same
//!   instants as the heading.
//! - Biases. The estimate (rad/s) against `GyroModel::bias_deg_s`, the simulator's true random-walk
//!   bias, per axis in deg/s. The scale error (0.5 %) is not part of the bias, so at high rates the
//!   estimate may legitimately absorb a little of it.

use std::collections::VecDeque;

use estimator::AttitudeEstimate;
use estimator::quat::wrap_angle;
use serde::Serialize;
use stairsim::Simulator;

use crate::stack::{LogEntry, Stack};

/// The bias estimate against the truth at one instant, deg/s, axes body x, y, z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BiasSample {
    pub t: f64,
    pub estimate_deg_s: [f64; 3],
    pub truth_deg_s: [f64; 3],
    /// The filter's own 1-sigma of each bias.
    pub sigma_deg_s: [f64; 3],
}

impl BiasSample {
    /// Estimate minus truth, deg/s.
    pub fn error_deg_s(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| self.estimate_deg_s[k] - self.truth_deg_s[k])
    }
}

/// One climb's estimator accuracy. All `None` when the climb had no filter (baseline) or the
/// filter never initialised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatorAccuracy {
    /// RMS of (estimated - true) body-plane heading over the ascent interval, deg.
    pub heading_rms_deg: Option<f64>,
    pub heading_max_abs_deg: Option<f64>,
    /// Mean (estimated - true) body-plane heading over the ascent, deg: a bias would show here.
    pub heading_mean_deg: Option<f64>,
    /// The same for the ZYX yaw (`AttitudeEstimate::heading_rad` against `Truth::yaw_zyx`), deg.
    pub yaw_zyx_rms_deg: Option<f64>,
    /// RMS of (estimated - true) pitch and roll over the ascent interval, deg: the tilt the
    /// controller's gravity model and the climb sequence act on. Both are the ZYX angles of the
    /// up direction seen in the body (the estimator's `pitch_rad`/`roll_rad` and `Truth::pitch`/
    /// `roll`, the same convention), compared at the same instants as the heading.
    pub pitch_rms_deg: Option<f64>,
    pub roll_rms_deg: Option<f64>,
    pub pitch_max_abs_deg: Option<f64>,
    pub roll_max_abs_deg: Option<f64>,
    /// RMS of each laser scan's and each camera frame's heading against the true body-plane
    /// heading at its capture time, over the ascent interval, deg: perception in motion (rocking,
    /// blur-free but noisy), what the filter is fed; from the stack's log (`None` with it off).
    pub laser_heading_rms_deg: Option<f64>,
    pub vision_heading_rms_deg: Option<f64>,
    /// Comparisons made during the ascent (one per gyro sample).
    pub ascent_comparisons: u64,
    /// The true biases when the gyros were switched on: the error of knowing nothing, deg/s.
    pub power_on_bias_deg_s: [f64; 3],
    /// When the filter produced its first estimate, s.
    pub initialised_s: Option<f64>,
    /// The bias estimates against the truth every `bias_period_s`, from the first estimate to the
    /// end of the climb.
    pub bias: Vec<BiasSample>,
    pub bias_period_s: f64,
}

impl EstimatorAccuracy {
    /// Bias error (estimate - truth) of the first estimate, deg/s.
    pub fn bias_error_initial_deg_s(&self) -> Option<[f64; 3]> {
        self.bias.first().map(BiasSample::error_deg_s)
    }

    /// Bias error at the end of the climb, deg/s.
    pub fn bias_error_final_deg_s(&self) -> Option<[f64; 3]> {
        self.bias.last().map(BiasSample::error_deg_s)
    }

    /// The time from which the bias error of `axis` (0 x, 1 y, 2 z) stays within `bound_deg_s` to
    /// the end of the climb (the first estimate's time if it always was); `None` if it is not
    /// within the bound at the end, or there is no estimate.
    pub fn bias_settled_s(&self, axis: usize, bound_deg_s: f64) -> Option<f64> {
        let within = |s: &BiasSample| s.error_deg_s()[axis].abs() <= bound_deg_s;
        let last_outside = self.bias.iter().rposition(|s| !within(s));
        match last_outside {
            None => self.bias.first().map(|s| s.t),
            Some(i) => self.bias.get(i + 1).map(|s| s.t),
        }
    }
}

/// Running sums of one quantity's error.
#[derive(Debug, Clone, Copy, Default)]
struct ErrorSums {
    n: u64,
    sum: f64,
    sum_sq: f64,
    max_abs: f64,
}

impl ErrorSums {
    fn add(&mut self, e: f64) {
        self.n += 1;
        self.sum += e;
        self.sum_sq += e * e;
        self.max_abs = self.max_abs.max(e.abs());
    }

    fn rms_deg(&self) -> Option<f64> {
        (self.n > 0).then(|| (self.sum_sq / self.n as f64).sqrt().to_degrees())
    }

    fn mean_deg(&self) -> Option<f64> {
        (self.n > 0).then(|| (self.sum / self.n as f64).to_degrees())
    }

    fn max_abs_deg(&self) -> Option<f64> {
        (self.n > 0).then(|| self.max_abs.to_degrees())
    }
}

/// Where the robot is relative to the ascent interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ascent {
    Before,
    During,
    After,
}

/// Watches a climb step by step (give [`AccuracyTracker::observe`] to
/// `stairsim::run_climb_observed`), then [`AccuracyTracker::finish`] makes the report.
#[derive(Debug, Clone)]
pub struct AccuracyTracker {
    ascent: Ascent,
    heading: ErrorSums,
    yaw_zyx: ErrorSums,
    pitch: ErrorSums,
    roll: ErrorSums,
    laser: ErrorSums,
    vision: ErrorSums,
    /// How many entries of the stack's log have been looked at.
    log_cursor: usize,
    /// The true body-plane heading of the last second's steps (t, rad), for the sensors' capture
    /// times.
    recent_truth: VecDeque<(f64, f64)>,
    power_on_bias_deg_s: Option<[f64; 3]>,
    initialised_s: Option<f64>,
    bias: Vec<BiasSample>,
    bias_period_s: f64,
    next_bias_s: f64,
    /// The latest step's bias sample, appended at the end if the period left it out.
    latest_bias: Option<BiasSample>,
}

/// How far back the tracker keeps the truth: beyond any sensor's capture-to-delivery time.
const TRUTH_MEMORY_S: f64 = 1.0;

/// The body-plane heading of the true orientation: the staircase's y axis seen in the body's x-y
/// plane, `atan2(m_x, m_y)` with `m = R_SB^T e_y` (the estimator's `HeadingModel::BodyPlane`).
pub fn true_body_plane_heading(sim: &Simulator) -> f64 {
    // R_SB^T e_y is R_SB's second row.
    let r = sim.vehicle().orientation();
    let r = r.matrix();
    r[(1, 0)].atan2(r[(1, 1)])
}

impl AccuracyTracker {
    /// A tracker recording the biases every `bias_period_s` (the heading is compared at every
    /// gyro sample, the laser's and vision's headings when the stack's log is on).
    pub fn new(bias_period_s: f64) -> Self {
        Self {
            ascent: Ascent::Before,
            heading: ErrorSums::default(),
            yaw_zyx: ErrorSums::default(),
            pitch: ErrorSums::default(),
            roll: ErrorSums::default(),
            laser: ErrorSums::default(),
            vision: ErrorSums::default(),
            log_cursor: 0,
            recent_truth: VecDeque::new(),
            power_on_bias_deg_s: None,
            initialised_s: None,
            bias: Vec::new(),
            bias_period_s,
            next_bias_s: f64::NEG_INFINITY,
            latest_bias: None,
        }
    }

    /// After each physics step (the step's samples delivered to `stack`).
    pub fn observe(&mut self, sim: &Simulator, stack: &Stack) {
        let t = sim.time();
        let truth = sim.truth();
        self.power_on_bias_deg_s.get_or_insert(sim.gyro().bias_deg_s);
        // The ascent interval exactly as the Table 1 metrics define it.
        self.ascent = match self.ascent {
            Ascent::Before if truth.x >= 0.0 => Ascent::During,
            Ascent::During if truth.x >= sim.staircase().last_nosing_x() => Ascent::After,
            a => a,
        };
        self.score_sensors(t, true_body_plane_heading(sim), stack);
        let Some(est) = stack.filter().and_then(|f| f.estimate()) else {
            return;
        };
        self.initialised_s.get_or_insert(est.t);
        let bias = bias_sample(t, &est, sim);
        self.latest_bias = Some(bias);
        if t + 1e-9 >= self.next_bias_s {
            self.bias.push(bias);
            self.next_bias_s = t + self.bias_period_s;
        }
        if self.ascent != Ascent::During || (est.t - t).abs() > 1e-9 {
            return;
        }
        if let Some(h) = body_plane_heading(&est) {
            self.heading.add(wrap_angle(h - true_body_plane_heading(sim)));
        }
        self.yaw_zyx.add(wrap_angle(est.heading_rad - truth.yaw_zyx));
        self.pitch.add(est.pitch_rad - truth.pitch);
        self.roll.add(wrap_angle(est.roll_rad - truth.roll));
    }

    /// Score the laser and vision headings the stack logged since the last step against the
    /// truth at their capture (the log must be on: [`Stack::enable_log`]).
    fn score_sensors(&mut self, t: f64, truth_heading: f64, stack: &Stack) {
        self.recent_truth.push_back((t, truth_heading));
        while self
            .recent_truth
            .front()
            .is_some_and(|&(t0, _)| t - t0 > TRUTH_MEMORY_S)
        {
            self.recent_truth.pop_front();
        }
        let new = &stack.log()[self.log_cursor..];
        self.log_cursor += new.len();
        if self.ascent != Ascent::During {
            return;
        }
        for entry in new {
            let (sums, measured_s, heading_rad) = match *entry {
                LogEntry::Laser {
                    measured_s,
                    heading_rad,
                    ..
                } => (&mut self.laser, measured_s, heading_rad),
                LogEntry::Vision {
                    measured_s,
                    heading_rad,
                    ..
                } => (&mut self.vision, measured_s, heading_rad),
                LogEntry::Step { .. } => continue,
            };
            let at = self
                .recent_truth
                .partition_point(|&(t0, _)| t0 < measured_s - 1e-9);
            let Some(&(t0, truth)) = self.recent_truth.get(at) else {
                continue;
            };
            if (t0 - measured_s).abs() > 1e-3 {
                continue;
            }
            sums.add(wrap_angle(heading_rad - truth));
        }
    }

    /// The report, its bias series ending with the climb's last step.
    pub fn finish(mut self) -> EstimatorAccuracy {
        if let Some(b) = self.latest_bias
            && self.bias.last().is_none_or(|last| last.t < b.t)
        {
            self.bias.push(b);
        }
        EstimatorAccuracy {
            heading_rms_deg: self.heading.rms_deg(),
            heading_max_abs_deg: self.heading.max_abs_deg(),
            heading_mean_deg: self.heading.mean_deg(),
            yaw_zyx_rms_deg: self.yaw_zyx.rms_deg(),
            pitch_rms_deg: self.pitch.rms_deg(),
            roll_rms_deg: self.roll.rms_deg(),
            pitch_max_abs_deg: self.pitch.max_abs_deg(),
            roll_max_abs_deg: self.roll.max_abs_deg(),
            laser_heading_rms_deg: self.laser.rms_deg(),
            vision_heading_rms_deg: self.vision.rms_deg(),
            ascent_comparisons: self.heading.n,
            power_on_bias_deg_s: self.power_on_bias_deg_s.unwrap_or([0.0; 3]),
            initialised_s: self.initialised_s,
            bias: self.bias,
            bias_period_s: self.bias_period_s,
        }
    }
}

/// The heading the controller acts on and both heading sensors measure: the staircase's y axis
/// seen in the body's x-y plane (what `estimator::task` publishes as the estimate's heading).
fn body_plane_heading(est: &AttitudeEstimate) -> Option<f64> {
    estimator::update::predicted_heading(&est.q, estimator::HeadingModel::BodyPlane)
}

fn bias_sample(t: f64, est: &AttitudeEstimate, sim: &Simulator) -> BiasSample {
    let b = est.gyro_bias_rad_s;
    let p = &est.covariance;
    BiasSample {
        t,
        estimate_deg_s: [b.x, b.y, b.z].map(f64::to_degrees),
        truth_deg_s: sim.gyro().bias_deg_s,
        sigma_deg_s: [3, 4, 5].map(|i| p[(i, i)].max(0.0).sqrt().to_degrees()),
    }
}
