//! The paper's climb metrics (Table 1), computed from ground truth.
//!
//! Definitions (exact):
//! - Ascent interval: from the first physics step at which O (the centre of rotation) is at or past
//!   the foot of the first riser (x >= 0) to the first step at which it is at or past the last nosing
//!   (x >= x_last). O never jumps, so these are well defined; both are found at physics resolution.
//! - Flight length: the straight line from the foot of the first riser to the last nosing,
//!   hypot(x_last, n rise), a property of the building. V_eff = flight length / ascent time, in cm/s
//!   (the paper: "the length of the staircase divided by the time of ascent").
//! - theta_RMS: time-weighted RMS of the heading (support-plane yaw, see `Truth::heading`) over the
//!   ascent interval, in degrees.
//! - RMS ln(d_L/d_R): time-weighted RMS over the ascent interval.
//! - Wall contacts: separate contacts with any wall over the whole run (see `ContactCounter`).
//! - Landing speed: ground speed at the first step in phase `Landing` (tilt levelled out beyond the
//!   last nosing); the paper notes the landing is abrupt because this is not reduced.

use serde::Serialize;

use crate::truth::Truth;
use crate::vehicle::Phase;

/// How a climb ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Outcome {
    /// On the landing and stopped.
    ReachedTop,
    /// Pitch or roll beyond the scenario's limits.
    Tipped,
    /// No forward progress for `stuck_time_s`.
    Stuck,
    /// Turned sideways on the flight beyond `max_heading_deg`, or slid back off the stairs.
    LeftFlight,
    TimedOut,
    /// Realtime only: stopped by SIGINT or SIGTERM before any other outcome.
    Interrupted,
}

/// Result of one climb.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClimbReport {
    pub outcome: Outcome,
    pub seed: u64,
    /// Simulated time at the end, s.
    pub duration_s: f64,
    pub ascent_time_s: Option<f64>,
    pub flight_length_m: f64,
    pub v_eff_cm_s: Option<f64>,
    pub theta_rms_deg: Option<f64>,
    pub ln_dl_dr_rms: Option<f64>,
    pub max_abs_heading_deg: f64,
    pub wall_contacts: u32,
    pub landing_speed_m_s: Option<f64>,
    /// Decimated truth (every `run.truth_period_s`); not part of the report's JSON (the truth
    /// CSV carries it).
    #[serde(skip)]
    pub truth: Vec<Truth>,
}

/// Accumulates the metrics step by step.
#[derive(Debug, Clone, Default)]
pub struct MetricAccumulator {
    last_nosing_x: f64,
    ascent_start: Option<f64>,
    ascent_end: Option<f64>,
    weight: f64,
    theta_sq: f64,
    ln_sq: f64,
    max_abs_heading: f64,
    landing_speed: Option<f64>,
}

impl MetricAccumulator {
    pub fn new(last_nosing_x: f64) -> Self {
        Self {
            last_nosing_x,
            ..Default::default()
        }
    }

    /// Add the truth of one physics step of length `dt`.
    pub fn add(&mut self, t: &Truth, dt: f64) {
        if self.ascent_start.is_none() && t.x >= 0.0 {
            self.ascent_start = Some(t.t);
        }
        if self.ascent_start.is_some() && self.ascent_end.is_none() {
            if t.x >= self.last_nosing_x {
                self.ascent_end = Some(t.t);
            } else {
                self.weight += dt;
                self.theta_sq += t.heading * t.heading * dt;
                let l = t.ln_dl_dr();
                self.ln_sq += l * l * dt;
                self.max_abs_heading = self.max_abs_heading.max(t.heading.abs());
            }
        }
        if self.landing_speed.is_none() && t.phase == Phase::Landing {
            self.landing_speed = Some(t.speed);
        }
    }

    pub fn ascent_time(&self) -> Option<f64> {
        Some(self.ascent_end? - self.ascent_start?)
    }

    pub fn landing_speed(&self) -> Option<f64> {
        self.landing_speed
    }

    /// Fill the metric fields of a report.
    pub fn report(&self, outcome: Outcome, seed: u64, duration_s: f64, flight_length_m: f64) -> ClimbReport {
        let ascent = self.ascent_time();
        let rms = |sq: f64| (self.weight > 0.0).then(|| (sq / self.weight).sqrt());
        ClimbReport {
            outcome,
            seed,
            duration_s,
            ascent_time_s: ascent,
            flight_length_m,
            v_eff_cm_s: ascent.filter(|&a| a > 0.0).map(|a| 100.0 * flight_length_m / a),
            theta_rms_deg: rms(self.theta_sq).map(f64::to_degrees),
            ln_dl_dr_rms: rms(self.ln_sq),
            max_abs_heading_deg: self.max_abs_heading.to_degrees(),
            wall_contacts: 0,
            landing_speed_m_s: self.landing_speed,
            truth: Vec::new(),
        }
    }
}
