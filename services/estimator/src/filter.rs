//! [`AttitudeFilter`]: the estimator as the process (and the simulator, and the replay) uses it.
//!
//! Inputs are checked, counted, and either fused or refused with a [`Rejection`]; the state is only
//! ever changed by events that went through the history, so late and on-time inputs are fused by
//! the same code. No clock is read: every input carries its own time.

use nalgebra::{Matrix3, Vector3};

use crate::gyro_input::GyroInput;
use crate::history::History;
use crate::init::Initialiser;
use crate::measurement::{HeadingMeasurement, HeadingSource, TiltMeasurement, check_heading, check_tilt};
use crate::params::FilterSettings;
use crate::propagation::Matrix6;
use crate::quat::JplQuat;
use crate::state::{CoreState, Event};
use crate::status::{Counters, Degradation, InputCounters, Rejection, Status};
use crate::update::{self, HeadingModel};

/// What became of a gyro sample that was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GyroOutcome {
    /// The interval before it was longer than the allowed gap (propagated blind).
    pub after_gap: bool,
    /// Axes dropped as stuck.
    pub stuck_axes: [bool; 3],
}

/// What became of an absolute measurement that was accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fused {
    /// Kept for initialisation (no estimate yet).
    ForInitialisation,
    /// Fused into the estimate.
    Updated {
        /// `rᵀ S⁻¹ r`, what the gate was checked against.
        mahalanobis_sq: f64,
        /// Fused at its own time in the past, with the later events re-applied.
        late: bool,
        /// Taken ungated after too many consecutive gate rejections.
        gate_overridden: bool,
    },
}

/// The filter's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimate {
    /// Time of the latest event fused, s.
    pub t: f64,
    /// `^B_S q̄` (JPL): staircase (global) to body.
    pub q: JplQuat,
    /// Yaw of the body relative to the staircase's x axis (ZYX, counterclockwise), rad.
    pub heading_rad: f64,
    /// Nose-up positive, rad.
    pub pitch_rad: f64,
    /// Left side up positive, rad.
    pub roll_rad: f64,
    pub gyro_bias_rad_s: Vector3<f64>,
    /// Covariance of `[δθ (body frame); Δb]` (the velocity's, internal to the tilt fusion, is not
    /// part of the estimate).
    pub covariance: Matrix6,
    pub heading_sigma_rad: f64,
    /// 1-σ of the gravity direction (both horizontal axes together), rad.
    pub tilt_sigma_rad: f64,
    pub status: Status,
}

/// The paper's indirect Kalman filter (section 5).
#[derive(Debug, Clone)]
pub struct AttitudeFilter {
    settings: FilterSettings,
    gyro_input: GyroInput,
    init: Initialiser,
    history: Option<History>,
    counters: Counters,
    tilt_gate_streak: u32,
    heading_gate_streak: u32,
    /// The filter's time when an input was last refused as faulty ([`Rejection::is_input_fault`]).
    last_input_fault_t: f64,
}

impl AttitudeFilter {
    pub fn new(settings: FilterSettings) -> Self {
        Self {
            settings,
            gyro_input: GyroInput::default(),
            init: Initialiser::default(),
            history: None,
            counters: Counters::default(),
            tilt_gate_streak: 0,
            heading_gate_streak: 0,
            last_input_fault_t: f64::NEG_INFINITY,
        }
    }

    /// Remember a faulty input at the filter's current time, for the status (the refused sample's
    /// own stamp is not to be trusted).
    fn note_refusal(&mut self, r: Rejection) {
        if r.is_input_fault()
            && let Some(h) = &self.history
        {
            self.last_input_fault_t = h.latest().t;
        }
    }

    /// Start from a previously published estimate (a restarted process resumes instead of
    /// re-converging). Returns `None` if the estimate is not usable (non-finite, or its covariance
    /// is not positive definite).
    pub fn resume(settings: FilterSettings, from: &AttitudeEstimate) -> Option<Self> {
        let state = CoreState::new(
            from.t,
            from.q.normalized(),
            from.gyro_bias_rad_s,
            (from.covariance + from.covariance.transpose()) * 0.5,
            &settings,
        );
        if !state.is_finite() || state.p.cholesky().is_none() {
            return None;
        }
        let mut f = Self::new(settings);
        f.history = Some(History::new(state, &f.settings));
        Some(f)
    }

    /// The covariance of the whole error state `[δθ; Δb; δv]` (the velocity is the tilt fusion's,
    /// see `state`), for monitoring and tests; `None` while initialising.
    pub fn error_covariance(&self) -> Option<crate::propagation::Matrix9> {
        self.history.as_ref().map(|h| h.latest().p)
    }

    /// Forget everything (back to initialising); counters are kept.
    pub fn reset(&mut self) {
        let counters = self.counters;
        *self = Self::new(self.settings);
        self.counters = counters;
    }

    pub fn settings(&self) -> &FilterSettings {
        &self.settings
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    pub fn is_initialised(&self) -> bool {
        self.history.is_some()
    }

    /// Events held for late fusion (for monitoring and tests).
    pub fn history_len(&self) -> usize {
        self.history.as_ref().map_or(0, History::len)
    }

    /// One gyro sample: body rates (rad/s) taken at `t`, covering the interval since the previous one.
    pub fn propagate(&mut self, t: f64, rates_rad_s: [f64; 3]) -> Result<GyroOutcome, Rejection> {
        let step = match self.gyro_input.check(t, rates_rad_s, &self.settings) {
            Ok(checked) => {
                if let Some(span) = checked.rebased {
                    self.rebase(t, span);
                }
                checked.step
            }
            Err(r) => {
                self.counters.gyro.rejected.add(r);
                self.note_refusal(r);
                return Err(r);
            }
        };
        let outcome = GyroOutcome {
            after_gap: step.gap,
            stuck_axes: step.trusted.map(|ok| !ok),
        };
        let result = match &mut self.history {
            None => {
                self.init.add_gyro(t, &step.rate, &self.settings);
                Ok(outcome)
            }
            // Older than anything kept (only possible right after an initialisation stamped at a
            // measurement's time): the filter is already past it.
            Some(h) if t < h.earliest_t() => Err(Rejection::TooOld),
            Some(h) => {
                let before = h.latest().recoveries;
                let inserted = h.insert(Event::Gyro(step), None, &self.settings);
                self.counters.covariance_recoveries += h.latest().recoveries.saturating_sub(before);
                inserted.map(|_| outcome)
            }
        };
        match result {
            Ok(_) => {
                self.counters.gyro.accepted += 1;
                for _ in step.trusted.iter().filter(|ok| !**ok) {
                    self.counters.gyro.rejected.add(Rejection::StuckAxis);
                }
                self.counters.gyro_gaps += u64::from(step.gap);
            }
            Err(r) => {
                self.counters.gyro.rejected.add(r);
                self.note_refusal(r);
            }
        }
        result
    }

    /// The gyro's clock jumped and stayed there: carry the state over to the new time line at `t`.
    /// The rotation over the refused samples (`span` s) and the jump itself was never integrated,
    /// so each attitude axis grows as blind over `span + max_gap_s`, the velocity restarts, and
    /// the status is degraded as after a gap. The history starts anew (nothing in the old time
    /// line can be fused any more).
    fn rebase(&mut self, t: f64, span: f64) {
        self.counters.gyro_rebases += 1;
        let Some(h) = &self.history else {
            // Still initialising: what was collected belongs to the old time line.
            self.init = Initialiser::default();
            return;
        };
        let s = &self.settings;
        let mut st = *h.latest();
        let blind = s.unknown_rate_sigma * (span + s.max_gap_s);
        for i in 0..3 {
            st.p[(i, i)] += blind * blind;
        }
        st.t = t;
        st.last_gap_t = t;
        st.last_tilt_t = f64::NEG_INFINITY;
        st.last_heading_t = st.last_heading_t.min(t);
        st.blind_s = [0.0; 3];
        st.hold_rate = st.bias;
        st.hold_trusted = [true; 3];
        self.last_input_fault_t = t;
        self.history = Some(History::new(st, s));
    }

    /// Called by the shell when the gyro stream has been silent: if the last sample is older than the
    /// allowed gap, the attitude is propagated blind to `t` (zero rate, honestly growing covariance)
    /// and the status becomes degraded. Does nothing otherwise.
    pub fn coast(&mut self, t: f64) {
        let (Some(h), Some(last)) = (&mut self.history, self.gyro_input.last_t()) else {
            return;
        };
        if !t.is_finite() || t <= h.latest().t || t - last <= self.settings.max_gap_s {
            return;
        }
        // The gap itself is counted once, when the gyro returns.
        if h.insert(Event::Coast { t }, None, &self.settings).is_ok() {
            self.gyro_input.coasted_to(t);
        }
    }

    /// A tilt sample (inclinometer angles or accelerometer specific force) taken at `m.t`.
    pub fn update_tilt(&mut self, m: &TiltMeasurement) -> Result<Fused, Rejection> {
        let tilt = match check_tilt(m, &self.settings) {
            Ok(v) => v,
            Err(r) => {
                self.counters.tilt.rejected.add(r);
                self.note_refusal(r);
                return Err(r);
            }
        };
        if self.history.is_none() {
            self.init.add_tilt(m.t, tilt);
            self.try_initialise();
            self.counters.tilt.accepted += 1;
            return Ok(Fused::ForInitialisation);
        }
        let gate = self.settings.tilt_gate_chi2;
        let max_streak = self.settings.tilt_max_consecutive_rejections;
        let mut streak = self.tilt_gate_streak;
        let mut counters = self.counters.tilt;
        let result = self.fuse(
            Event::Tilt { t: m.t, tilt },
            gate,
            max_streak,
            &mut streak,
            &mut counters,
        );
        self.tilt_gate_streak = streak;
        self.counters.tilt = counters;
        result
    }

    /// A tilt sample the sensor itself flagged unusable (the TCM2's E002, inclinometer out of range,
    /// with its angles pinned at the limit: `Saturated`): counted as refused for `r`, and the
    /// status degraded as for any faulty input.
    pub fn refuse_tilt(&mut self, r: Rejection) {
        self.counters.tilt.rejected.add(r);
        self.note_refusal(r);
    }

    /// A heading relative to the staircase taken at `m.t` (laser, vision, or other).
    pub fn update_heading(&mut self, m: &HeadingMeasurement) -> Result<Fused, Rejection> {
        let mut counters = heading_counters(&self.counters, m.source);
        let heading = match check_heading(m) {
            Ok(v) => v,
            Err(r) => {
                counters.rejected.add(r);
                store(&mut self.counters, m.source, counters);
                self.note_refusal(r);
                return Err(r);
            }
        };
        if self.history.is_none() {
            self.init.add_heading(m.t, heading);
            self.try_initialise();
            counters.accepted += 1;
            store(&mut self.counters, m.source, counters);
            return Ok(Fused::ForInitialisation);
        }
        let gate = self.settings.heading_gate_chi2;
        let max_streak = self.settings.heading_max_consecutive_rejections;
        let mut streak = self.heading_gate_streak;
        let result = self.fuse(
            Event::Heading { t: m.t, heading },
            gate,
            max_streak,
            &mut streak,
            &mut counters,
        );
        self.heading_gate_streak = streak;
        store(&mut self.counters, m.source, counters);
        result
    }

    fn try_initialise(&mut self) {
        let now = self.gyro_input.last_t().unwrap_or(f64::NEG_INFINITY);
        if let Some(state) = self.init.try_initialise(now, &self.settings) {
            self.history = Some(History::new(state, &self.settings));
        }
    }

    /// Insert a measurement event at its time, with the gate and its override after a streak.
    fn fuse(
        &mut self,
        event: Event,
        gate_chi2: f64,
        max_streak: u32,
        streak: &mut u32,
        counters: &mut InputCounters,
    ) -> Result<Fused, Rejection> {
        let h = self
            .history
            .as_mut()
            .expect("fuse is only called once initialised");
        let t = event.t();
        let last_gyro = self.gyro_input.last_t().unwrap_or(f64::NEG_INFINITY);
        let reject = |counters: &mut InputCounters, r: Rejection| {
            counters.rejected.add(r);
            Err(r)
        };
        if t < h.earliest_t() {
            return reject(counters, Rejection::TooOld);
        }
        if t > h.latest().t.max(last_gyro + self.settings.max_lead_s) {
            return reject(counters, Rejection::TooEarly);
        }
        let overridden = *streak >= max_streak;
        let gate = (!overridden).then_some(gate_chi2);
        let before = h.latest().recoveries;
        match h.insert(event, gate, &self.settings) {
            Ok(ins) => {
                self.counters.covariance_recoveries += h.latest().recoveries.saturating_sub(before);
                *streak = 0;
                counters.accepted += 1;
                counters.fused_late += u64::from(ins.late);
                counters.gate_overrides += u64::from(overridden);
                Ok(Fused::Updated {
                    mahalanobis_sq: ins.innovation.map_or(0.0, |i| i.mahalanobis_sq),
                    late: ins.late,
                    gate_overridden: overridden,
                })
            }
            Err(r) => {
                if r == Rejection::Gated {
                    *streak += 1;
                }
                reject(counters, r)
            }
        }
    }

    /// The current estimate, or `None` while initialising. Never contains a NaN.
    pub fn estimate(&self) -> Option<AttitudeEstimate> {
        let h = self.history.as_ref()?;
        let st = h.latest();
        let (heading, pitch, roll) = st.q.yaw_pitch_roll();
        let e = AttitudeEstimate {
            t: st.t,
            q: st.q,
            heading_rad: heading,
            pitch_rad: pitch,
            roll_rad: roll,
            gyro_bias_rad_s: st.bias,
            covariance: st.p6(),
            heading_sigma_rad: heading_sigma(st),
            tilt_sigma_rad: tilt_sigma(st),
            status: self.status_of(st),
        };
        let finite = st.is_finite() && e.heading_sigma_rad.is_finite() && e.tilt_sigma_rad.is_finite();
        finite.then_some(e)
    }

    pub fn status(&self) -> Status {
        self.history
            .as_ref()
            .map_or(Status::Initialising, |h| self.status_of(h.latest()))
    }

    fn status_of(&self, st: &CoreState) -> Status {
        let s = &self.settings;
        let recent = |t: f64| st.t - t <= s.degraded_hold_s;
        let reason = if recent(st.last_recovery_t) {
            Some(Degradation::CovarianceRecovered)
        } else if recent(st.last_gap_t) {
            Some(Degradation::GyroGap)
        } else if st.hold_trusted.iter().any(|ok| !ok) {
            Some(Degradation::GyroAxisStuck)
        } else if recent(self.last_input_fault_t) {
            Some(Degradation::InputFault)
        } else if heading_sigma(st) > s.max_heading_sigma {
            Some(Degradation::HeadingUncertain)
        } else if st.t - st.last_heading_t > s.max_heading_fix_age_s {
            Some(Degradation::HeadingUnobserved)
        } else if tilt_sigma(st) > s.max_tilt_sigma {
            Some(Degradation::TiltUncertain)
        } else {
            None
        };
        reason.map_or(Status::Ok, Status::Degraded)
    }
}

fn heading_counters(c: &Counters, source: HeadingSource) -> InputCounters {
    match source {
        HeadingSource::Laser => c.laser_heading,
        HeadingSource::Vision => c.vision_heading,
        HeadingSource::Other => c.other_heading,
    }
}

fn store(c: &mut Counters, source: HeadingSource, value: InputCounters) {
    match source {
        HeadingSource::Laser => c.laser_heading = value,
        HeadingSource::Vision => c.vision_heading = value,
        HeadingSource::Other => c.other_heading = value,
    }
}

/// 1-σ of the yaw, through the same Jacobian as the heading update (π where yaw is undefined).
fn heading_sigma(st: &CoreState) -> f64 {
    match update::heading(&st.q, 0.0, 1.0, HeadingModel::Yaw, 1e-6) {
        Some(lin) => {
            let h = lin.h;
            (h * st.p * h.transpose())[(0, 0)].max(0.0).sqrt()
        }
        None => std::f64::consts::PI,
    }
}

/// 1-σ of the gravity direction: the horizontal block of the global-frame attitude covariance.
fn tilt_sigma(st: &CoreState) -> f64 {
    let g: Matrix3<f64> = st.attitude_covariance_global();
    (g[(0, 0)] + g[(1, 1)]).max(0.0).sqrt()
}
