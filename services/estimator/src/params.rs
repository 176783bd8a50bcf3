//! `config/estimator.toml`: the filter's tuning, its gates and bookkeeping limits, and the BROAD replay.
//!
//! Angles are in degrees in the file (people edit it) and converted once into radians in
//! [`FilterSettings`]. The gyro noise here is what the FILTER ASSUMES, a tuning knob usually set above
//! the data sheet (robot.toml) to cover what the model leaves out (scale factor, vibration,
//! quantisation); the sensor ranges are robot facts and come from robot.toml through [`SensorLimits`].

use serde::Deserialize;
use stair_config::robot::{GRAVITY, RobotModel};
use stair_config::{Validate, Validator};

use crate::propagation::GyroNoise;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorParams {
    pub noise: NoiseParams,
    pub init: InitParams,
    pub gyro: GyroInputParams,
    pub tilt: TiltParams,
    pub velocity: VelocityParams,
    pub motion: MotionParams,
    pub heading: HeadingParams,
    pub history: HistoryParams,
    pub health: HealthParams,
    pub process: ProcessParams,
    pub replay: ReplayParams,
}

/// The estimator process (src/main.rs): how the robot's sensor messages are fused.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessParams {
    /// 1-σ of the TCM2's pitch and roll as fused, deg (its data sheet says 0.2; stair contact shakes it).
    pub tilt_sigma_deg: f64,
    /// A checkpoint younger than this is resumed after a restart; an older one is not trusted.
    pub resume_max_age_s: f64,
    /// The gyro stream silent this long: the estimate is published degraded, coasting.
    pub gyro_deadline_s: f64,
    /// When a heading observation is fused: at its scan's or frame's own time (late-measurement
    /// handling through the filter's history), or when it arrives, as a filter without a history
    /// would (the paper's).
    pub fuse_headings_at: FuseAt,
    /// Tilt readings, drive reports and headings are applied at their publish time plus this lag,
    /// before the first gyro sample acquired at or after it, not when they happen to arrive: so
    /// the process, the simulator's fast mode and a replay apply each at the same gyro sample
    /// (`shm_types::align`). The loop takes every queued input before each gyro sample, so this
    /// only covers a sample delivered later than its publish stamp; one later than that is applied
    /// at once and counted `input_late`.
    pub align_inputs_s: f64,
}

/// See [`ProcessParams::fuse_headings_at`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FuseAt {
    /// The sample's acquisition time (the header's `acquired_ns`).
    Measurement,
    /// The time the observation was published to the estimator (the header's `published_ns`).
    Arrival,
}

/// Continuous-time noises the filter assumes (paper eqs. 7 and 9: N_r and N_w).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseParams {
    /// σ_r, deg/s/√Hz.
    pub gyro_rate_density_deg_s_rt_hz: f64,
    /// σ_w, deg/s/√s.
    pub gyro_bias_walk_deg_s_rt_s: f64,
    /// 1-σ of the true rate while it is not measured (a gap, a stuck axis): the attitude variance of
    /// such an axis grows as (σ·T)² over T seconds, the honest bound for an unknown, roughly constant rate.
    pub unknown_rate_sigma_deg_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitParams {
    /// Extra 1-σ on top of the first tilt measurement's own (motion since it was taken).
    pub tilt_sigma_deg: f64,
    /// Extra 1-σ on top of the first heading measurement's own.
    pub heading_sigma_deg: f64,
    /// Bias 1-σ when the robot did not rest long enough to measure it.
    pub bias_sigma_deg_s: f64,
    /// The first tilt and heading must be at most this far apart in time.
    pub max_pairing_s: f64,
    /// A still period at least this long before initialisation gives the initial bias (its mean rate).
    pub rest_min_s: f64,
    /// Largest spread (max − min) of any gyro axis over a still period.
    pub rest_max_spread_deg_s: f64,
    /// Bias 1-σ after a still period of `rest_min_s`.
    pub rest_bias_sigma_deg_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroInputParams {
    /// A longer interval between gyro samples is a gap: propagated at zero rate with the unknown-rate
    /// covariance growth, and the status degraded.
    pub max_gap_s: f64,
    /// An axis repeating the identical raw value this many samples is stuck (all three at once: a
    /// frozen board); it is propagated blind until it moves.
    pub stuck_samples: u32,
    /// A sample stamped more than this after the previous one is refused as a time jump (must be
    /// above `max_gap_s`: a gap is propagated, a jump is not believed).
    pub max_time_jump_s: f64,
    /// After this many refused samples that agree on a new time line (a clock that really jumped),
    /// the next one is taken and the filter carries on from there, degraded.
    pub rebase_after: u32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TiltParams {
    /// χ² gate on the tilt residual (2 degrees of freedom for both forms: 13.8 is p = 0.001).
    pub gate_chi2: f64,
    /// Accelerometer samples with | |a| − g | above this fraction of g carry body acceleration.
    pub max_accel_norm_error: f64,
    /// After this many gate rejections in a row the next sample is taken ungated (the filter, not the
    /// sensor, is then the likelier culprit).
    pub max_consecutive_rejections: u32,
    /// Innovation-adapted noise: a tilt whose `rᵀ S⁻¹ r` exceeds this is fused with its R scaled by
    /// `d² / this` (see `update::apply_robust`); 0 turns it off. Also the velocity's.
    pub inflate_above_chi2: f64,
    /// An accelerometer sample's variance grows by `(gain · (|f| − g)/g)²` rad².
    pub accel_norm_gain: f64,
}

/// The body's velocity as part of the state, integrated from the tilt sensor's specific force and
/// held near zero (`state`'s module docs: tilt fusion robust to acceleration).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityParams {
    /// 1-σ of the velocity the tilt sensor's residual accelerations integrate to, m/s (on the
    /// robot: what the tracks' speed does not explain: slip, bumps). 0 turns the velocity off.
    pub sigma_m_s: f64,
    /// Its correlation time, s: the pseudo-measurement's variance per sample is σ² · 2τ / Δt.
    pub tau_s: f64,
    /// Noise of the integrated specific force as a velocity random walk, m/s/√s (per axis): the
    /// velocity's variance grows by σ² Δt over a sample's interval, whatever the tilt rate.
    pub walk_m_s_rt_s: f64,
    /// Tilt samples further apart than this restart the velocity (the motion between is unknown).
    pub max_interval_s: f64,
}

/// The tracks' acceleration subtracted from the tilt reading (`motion`; the estimator process and
/// the fast-mode stack).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionParams {
    /// Subtract the acceleration the tracks' measured speed implies from each tilt reading.
    pub subtract_track_acceleration: bool,
    /// Fuse each reading at its time less the fluid's lag (robot.toml `sensors.tilt.lag_s`): a
    /// first-order lag reads like that delay at the climb's slow pitch changes.
    pub delay_by_lag: bool,
    /// With it the turn's `ω × v` (the pitch-up onto the flight while moving), from the gyros.
    pub centripetal: bool,
    /// A drive report older than this at a tilt sample's time is not used (the reading is fused
    /// as it is); the low-pass restarts after such a silence. 5 CAN cycles.
    pub max_feedback_age_s: f64,
    /// The part of the subtracted acceleration that may be wrong (the tracks slip, the body bumps
    /// on the nosings): the reading's variance grows by `(this · |a| / g)²`.
    pub residual_fraction: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingParams {
    /// χ² gate on the heading residual (1 degree of freedom: 10.8 is p = 0.001).
    pub gate_chi2: f64,
    /// Headings are refused where they are ill-conditioned: cos(pitch) below this (the tan θ terms).
    pub min_cos_pitch: f64,
    pub max_consecutive_rejections: u32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistoryParams {
    /// How far back a late measurement can still be fused at its own time.
    pub span_s: f64,
    /// Hard bound on stored events (gyro samples and measurements) whatever the rates.
    pub max_entries: u32,
    /// A measurement stamped up to this far ahead of the last gyro sample is fused (the attitude is
    /// held at the last rate up to it); beyond, it is refused.
    pub max_lead_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthParams {
    /// Status is degraded while the tilt 1-σ exceeds this.
    pub max_tilt_sigma_deg: f64,
    /// Status is degraded while the heading 1-σ exceeds this.
    pub max_heading_sigma_deg: f64,
    /// Status is degraded when no absolute heading (laser, vision) was fused for this long: the
    /// gyros alone keep the heading's 1-σ small for minutes, but nothing sees the walls any more,
    /// so neither a heading error from a bad start nor the robot's centre position can be checked.
    pub max_heading_fix_age_s: f64,
    /// A gap or a covariance recovery keeps the status degraded this long.
    pub degraded_hold_s: f64,
    /// Floor on the diagonal when a covariance that lost positive definiteness is rebuilt (rad², (rad/s)²).
    pub min_variance: f64,
}

/// The BROAD replay (`stairctl replay imu`): how the IMU log is turned into the filter's sensors.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayParams {
    /// The accelerometer is block-averaged to this rate and fused as the tilt sensor (the robot's
    /// tilt rate; `stairctl replay imu --tilt-rate full` takes every sample instead).
    pub tilt_rate_hz: f64,
    /// Noise density of the gravity direction at rest, deg/√Hz: a sample at rate f has the 1-σ
    /// `density · √f` (the filter grows it in motion).
    pub tilt_noise_density_deg_rt_hz: f64,
    /// Heading measurements: the reference yaw plus Gaussian noise at this rate and 1-σ.
    pub heading_rate_hz: f64,
    pub heading_noise_deg: f64,
    /// Delivery delay of each heading after the time it was taken (exercises late fusion).
    pub heading_delay_s: f64,
    pub seed: u64,
    /// Range of the logged IMU's gyros (not the robot's).
    pub gyro_range_deg_s: f64,
    /// Range of the logged IMU's accelerometer, m/s² per axis: a reading at it is saturated.
    pub accel_range_m_s2: f64,
    /// The noise the filter assumes for the logged IMU's gyros (they are not the robot's QRS11s):
    /// replaces `noise.gyro_rate_density_deg_s_rt_hz` and `noise.gyro_bias_walk_deg_s_rt_s` in a replay.
    pub gyro_rate_density_deg_s_rt_hz: f64,
    pub gyro_bias_walk_deg_s_rt_s: f64,
    /// The hand-held IMU's motion in place of the robot's: `velocity.sigma_m_s`, `tau_s` and
    /// `walk_m_s_rt_s` in a replay (a hand keeps its velocity near zero as the robot's tracks do
    /// not: the robot subtracts the tracks' acceleration first and keeps only the residual).
    pub velocity_sigma_m_s: f64,
    pub velocity_tau_s: f64,
    pub velocity_walk_m_s_rt_s: f64,
}

/// [`MotionParams`] with the tilt sensor's lag (robot.toml `sensors.tilt.lag_s`, a robot fact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSettings {
    pub enabled: bool,
    pub delay_by_lag: bool,
    pub centripetal: bool,
    /// The fluid's settling time constant, s: the acceleration is lagged by it as the reading is.
    pub tilt_lag_s: f64,
    pub max_feedback_age_s: f64,
    pub residual_fraction: f64,
}

impl MotionSettings {
    pub fn new(p: &EstimatorParams, robot: &RobotModel) -> Self {
        Self {
            enabled: p.motion.subtract_track_acceleration,
            delay_by_lag: p.motion.delay_by_lag,
            centripetal: p.motion.centripetal,
            tilt_lag_s: robot.sensors.tilt.lag_s.max(0.0),
            max_feedback_age_s: p.motion.max_feedback_age_s,
            residual_fraction: p.motion.residual_fraction,
        }
    }
}

/// Ranges of the physical sensors, from robot.toml (or, for a replayed log, of that log's sensors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorLimits {
    pub gyro_range_rad_s: f64,
    /// Largest pitch or roll the inclinometer reports.
    pub tilt_range_rad: f64,
    /// Full scale of an accelerometer used as the tilt sensor, m/s² per axis (infinite: none; the
    /// robot's TCM2 reports angles).
    pub accel_range_m_s2: f64,
}

impl SensorLimits {
    pub fn from_robot(robot: &RobotModel) -> Self {
        Self {
            gyro_range_rad_s: robot.sensors.gyro.range_deg_s.to_radians(),
            tilt_range_rad: robot.sensors.tilt.range_deg.to_radians(),
            accel_range_m_s2: f64::INFINITY,
        }
    }
}

/// Everything the filter needs, in SI units and radians, derived once from the TOML.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterSettings {
    pub noise: GyroNoise,
    pub unknown_rate_sigma: f64,
    pub init_tilt_sigma: f64,
    pub init_heading_sigma: f64,
    pub init_bias_sigma: f64,
    pub init_max_pairing_s: f64,
    pub rest_min_s: f64,
    pub rest_max_spread: f64,
    pub rest_bias_sigma: f64,
    pub max_gap_s: f64,
    pub stuck_samples: u32,
    pub max_time_jump_s: f64,
    pub gyro_rebase_after: u32,
    pub tilt_gate_chi2: f64,
    pub max_accel_norm_error: f64,
    pub tilt_max_consecutive_rejections: u32,
    /// `tilt.inflate_above_chi2`, `None` when 0.
    pub tilt_inflate_above_chi2: Option<f64>,
    pub tilt_accel_norm_gain: f64,
    /// `velocity.sigma_m_s` (0: no velocity), `tau_s`, `walk_m_s_rt_s`, `max_interval_s`.
    pub velocity_sigma: f64,
    pub velocity_tau_s: f64,
    pub velocity_walk: f64,
    pub velocity_max_interval_s: f64,
    pub heading_gate_chi2: f64,
    pub heading_min_cos_pitch: f64,
    pub heading_max_consecutive_rejections: u32,
    pub history_span_s: f64,
    pub history_max_entries: usize,
    pub max_lead_s: f64,
    pub max_tilt_sigma: f64,
    pub max_heading_sigma: f64,
    pub max_heading_fix_age_s: f64,
    pub degraded_hold_s: f64,
    pub min_variance: f64,
    pub gravity: f64,
    pub limits: SensorLimits,
}

impl FilterSettings {
    pub fn new(p: &EstimatorParams, limits: SensorLimits) -> Self {
        let r = f64::to_radians;
        Self {
            noise: GyroNoise {
                rate_density: r(p.noise.gyro_rate_density_deg_s_rt_hz),
                bias_walk_density: r(p.noise.gyro_bias_walk_deg_s_rt_s),
            },
            unknown_rate_sigma: r(p.noise.unknown_rate_sigma_deg_s),
            init_tilt_sigma: r(p.init.tilt_sigma_deg),
            init_heading_sigma: r(p.init.heading_sigma_deg),
            init_bias_sigma: r(p.init.bias_sigma_deg_s),
            init_max_pairing_s: p.init.max_pairing_s,
            rest_min_s: p.init.rest_min_s,
            rest_max_spread: r(p.init.rest_max_spread_deg_s),
            rest_bias_sigma: r(p.init.rest_bias_sigma_deg_s),
            max_gap_s: p.gyro.max_gap_s,
            stuck_samples: p.gyro.stuck_samples,
            max_time_jump_s: p.gyro.max_time_jump_s,
            gyro_rebase_after: p.gyro.rebase_after,
            tilt_gate_chi2: p.tilt.gate_chi2,
            max_accel_norm_error: p.tilt.max_accel_norm_error,
            tilt_max_consecutive_rejections: p.tilt.max_consecutive_rejections,
            tilt_inflate_above_chi2: (p.tilt.inflate_above_chi2 > 0.0).then_some(p.tilt.inflate_above_chi2),
            tilt_accel_norm_gain: p.tilt.accel_norm_gain,
            velocity_sigma: p.velocity.sigma_m_s,
            velocity_tau_s: p.velocity.tau_s,
            velocity_walk: p.velocity.walk_m_s_rt_s,
            velocity_max_interval_s: p.velocity.max_interval_s,
            heading_gate_chi2: p.heading.gate_chi2,
            heading_min_cos_pitch: p.heading.min_cos_pitch,
            heading_max_consecutive_rejections: p.heading.max_consecutive_rejections,
            history_span_s: p.history.span_s,
            history_max_entries: p.history.max_entries as usize,
            max_lead_s: p.history.max_lead_s,
            max_tilt_sigma: r(p.health.max_tilt_sigma_deg),
            max_heading_sigma: r(p.health.max_heading_sigma_deg),
            max_heading_fix_age_s: p.health.max_heading_fix_age_s,
            degraded_hold_s: p.health.degraded_hold_s,
            min_variance: p.health.min_variance,
            gravity: GRAVITY,
            limits,
        }
    }
}

impl Validate for EstimatorParams {
    fn validate(&self, v: &mut Validator) {
        v.section("noise", &self.noise);
        v.section("init", &self.init);
        v.section("gyro", &self.gyro);
        v.section("tilt", &self.tilt);
        v.section("velocity", &self.velocity);
        v.section("motion", &self.motion);
        v.section("heading", &self.heading);
        v.section("history", &self.history);
        v.section("health", &self.health);
        v.section("process", &self.process);
        v.section("replay", &self.replay);
        v.ensure(
            "history.max_lead_s",
            self.history.max_lead_s < self.history.span_s,
            "the lead allowance must be shorter than the history it is kept in",
        );
    }
}

impl Validate for NoiseParams {
    fn validate(&self, v: &mut Validator) {
        v.range(
            "gyro_rate_density_deg_s_rt_hz",
            self.gyro_rate_density_deg_s_rt_hz,
            1e-6,
            10.0,
        );
        v.range(
            "gyro_bias_walk_deg_s_rt_s",
            self.gyro_bias_walk_deg_s_rt_s,
            1e-8,
            1.0,
        );
        v.range(
            "unknown_rate_sigma_deg_s",
            self.unknown_rate_sigma_deg_s,
            0.1,
            2000.0,
        );
    }
}

impl Validate for InitParams {
    fn validate(&self, v: &mut Validator) {
        v.range("tilt_sigma_deg", self.tilt_sigma_deg, 0.0, 90.0);
        v.range("heading_sigma_deg", self.heading_sigma_deg, 0.0, 180.0);
        v.range("bias_sigma_deg_s", self.bias_sigma_deg_s, 1e-4, 50.0);
        v.range("max_pairing_s", self.max_pairing_s, 0.0, 60.0);
        v.range("rest_min_s", self.rest_min_s, 0.05, 600.0);
        v.range("rest_max_spread_deg_s", self.rest_max_spread_deg_s, 1e-3, 50.0);
        v.range("rest_bias_sigma_deg_s", self.rest_bias_sigma_deg_s, 1e-5, 50.0);
        v.ensure(
            "rest_bias_sigma_deg_s",
            self.rest_bias_sigma_deg_s <= self.bias_sigma_deg_s,
            "resting must not make the bias less certain than not resting",
        );
    }
}

impl Validate for GyroInputParams {
    fn validate(&self, v: &mut Validator) {
        v.range("max_gap_s", self.max_gap_s, 1e-4, 10.0);
        v.range_int("stuck_samples", self.stuck_samples, 3, 100_000);
        v.range("max_time_jump_s", self.max_time_jump_s, 1e-3, 3600.0);
        v.ensure(
            "max_time_jump_s",
            self.max_time_jump_s > self.max_gap_s,
            "a jump must be longer than a gap (max_gap_s)",
        );
        v.range_int("rebase_after", self.rebase_after, 1, 100_000);
    }
}

impl Validate for ProcessParams {
    fn validate(&self, v: &mut Validator) {
        v.range("tilt_sigma_deg", self.tilt_sigma_deg, 0.01, 20.0);
        v.range("resume_max_age_s", self.resume_max_age_s, 0.0, 60.0);
        v.range("gyro_deadline_s", self.gyro_deadline_s, 0.001, 1.0);
        v.range("align_inputs_s", self.align_inputs_s, 0.0, 0.1);
    }
}

impl Validate for TiltParams {
    fn validate(&self, v: &mut Validator) {
        v.range("gate_chi2", self.gate_chi2, 1.0, 1e6);
        v.range("max_accel_norm_error", self.max_accel_norm_error, 0.001, 1.0);
        v.range("inflate_above_chi2", self.inflate_above_chi2, 0.0, 1e6);
        v.range("accel_norm_gain", self.accel_norm_gain, 0.0, 100.0);
        v.range_int(
            "max_consecutive_rejections",
            self.max_consecutive_rejections,
            1,
            100_000,
        );
    }
}

impl Validate for VelocityParams {
    fn validate(&self, v: &mut Validator) {
        v.range("sigma_m_s", self.sigma_m_s, 0.0, 10.0);
        v.range("tau_s", self.tau_s, 0.01, 60.0);
        v.range("walk_m_s_rt_s", self.walk_m_s_rt_s, 1e-5, 10.0);
        v.range("max_interval_s", self.max_interval_s, 0.001, 10.0);
    }
}

impl Validate for MotionParams {
    fn validate(&self, v: &mut Validator) {
        v.range("max_feedback_age_s", self.max_feedback_age_s, 0.001, 1.0);
        v.range("residual_fraction", self.residual_fraction, 0.0, 10.0);
    }
}

impl Validate for HeadingParams {
    fn validate(&self, v: &mut Validator) {
        v.range("gate_chi2", self.gate_chi2, 1.0, 1e6);
        v.range("min_cos_pitch", self.min_cos_pitch, 0.01, 1.0);
        v.range_int(
            "max_consecutive_rejections",
            self.max_consecutive_rejections,
            1,
            100_000,
        );
    }
}

impl Validate for HistoryParams {
    fn validate(&self, v: &mut Validator) {
        v.range("span_s", self.span_s, 0.0, 10.0);
        v.range_int("max_entries", self.max_entries, 2, 1_000_000);
        v.range("max_lead_s", self.max_lead_s, 0.0, 1.0);
    }
}

impl Validate for HealthParams {
    fn validate(&self, v: &mut Validator) {
        v.range("max_tilt_sigma_deg", self.max_tilt_sigma_deg, 0.01, 90.0);
        v.range("max_heading_sigma_deg", self.max_heading_sigma_deg, 0.01, 180.0);
        v.range("max_heading_fix_age_s", self.max_heading_fix_age_s, 0.05, 3600.0);
        v.range("degraded_hold_s", self.degraded_hold_s, 0.0, 600.0);
        v.range("min_variance", self.min_variance, 1e-20, 1e-3);
    }
}

impl Validate for ReplayParams {
    fn validate(&self, v: &mut Validator) {
        v.range("tilt_rate_hz", self.tilt_rate_hz, 0.1, 1000.0);
        v.range(
            "tilt_noise_density_deg_rt_hz",
            self.tilt_noise_density_deg_rt_hz,
            1e-4,
            45.0,
        );
        v.range("heading_rate_hz", self.heading_rate_hz, 0.1, 1000.0);
        v.range("heading_noise_deg", self.heading_noise_deg, 0.001, 45.0);
        v.range("heading_delay_s", self.heading_delay_s, 0.0, 5.0);
        v.range("gyro_range_deg_s", self.gyro_range_deg_s, 10.0, 10_000.0);
        v.range("accel_range_m_s2", self.accel_range_m_s2, 10.0, 10_000.0);
        v.range(
            "gyro_rate_density_deg_s_rt_hz",
            self.gyro_rate_density_deg_s_rt_hz,
            1e-6,
            10.0,
        );
        v.range(
            "gyro_bias_walk_deg_s_rt_s",
            self.gyro_bias_walk_deg_s_rt_s,
            1e-8,
            1.0,
        );
        v.range("velocity_sigma_m_s", self.velocity_sigma_m_s, 0.0, 10.0);
        v.range("velocity_tau_s", self.velocity_tau_s, 0.01, 60.0);
        v.range("velocity_walk_m_s_rt_s", self.velocity_walk_m_s_rt_s, 1e-5, 10.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stair_config::ConfigDir;

    #[test]
    fn shipped_config_loads_and_validates() {
        let dir = ConfigDir::discover(None).unwrap();
        let p: EstimatorParams = dir.load("estimator.toml").unwrap();
        let robot: RobotModel = dir.load("robot.toml").unwrap();
        let s = FilterSettings::new(&p, SensorLimits::from_robot(&robot));
        assert!(s.noise.rate_density > 0.0 && s.history_max_entries >= 2);
        assert!((s.limits.gyro_range_rad_s - 200f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn unknown_keys_and_bad_ranges_are_refused_with_their_key() {
        let dir = ConfigDir::discover(None).unwrap();
        let text = std::fs::read_to_string(dir.path("estimator.toml")).unwrap();
        let path = std::path::Path::new("estimator.toml");
        let unknown = text.replace("[noise]", "[noise]\nsurprise = 1");
        let err = stair_config::parse::<EstimatorParams>(path, &unknown).unwrap_err();
        assert!(err.to_string().contains("surprise"), "{err}");
        let bad = text.replace("max_gap_s = ", "max_gap_s = -");
        let err = stair_config::parse::<EstimatorParams>(path, &bad).unwrap_err();
        assert!(err.to_string().contains("gyro.max_gap_s"), "{err}");
        // The issue-14 keys are range-checked under their names too.
        for (from, to, key) in [
            ("sigma_m_s = 0.0", "sigma_m_s = -1.0", "velocity.sigma_m_s"),
            (
                "residual_fraction = 0.5",
                "residual_fraction = 50.0",
                "motion.residual_fraction",
            ),
            (
                "inflate_above_chi2 = 2.0",
                "inflate_above_chi2 = -2.0",
                "tilt.inflate_above_chi2",
            ),
            (
                "max_time_jump_s = 1.0",
                "max_time_jump_s = 0.01",
                "gyro.max_time_jump_s",
            ),
            (
                "accel_range_m_s2 = 156.9",
                "accel_range_m_s2 = 1.0",
                "replay.accel_range_m_s2",
            ),
        ] {
            assert!(text.contains(from), "{from}");
            let bad = text.replace(from, to);
            let err = stair_config::parse::<EstimatorParams>(path, &bad).unwrap_err();
            assert!(err.to_string().contains(key), "{key}: {err}");
        }
    }
}
