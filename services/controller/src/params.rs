//! The controller's design parameters (`config/controller.toml`).
//!
//! Everything here is an operator's design choice: rates, speeds, pole locations, thresholds. The
//! robot's physics (mass, inertia, track geometry, motor gain) is not repeated here; it comes from
//! `config/robot.toml` through [`stair_config::robot::RobotModel`]. The staircase inclination is here
//! and not read from the simulator's scenario, because the controller on the robot only knows the
//! staircase it was designed for (the paper's design used the nominal slope of its test staircase).

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// Which heading and centering law runs while climbing.
///
/// Both exist side by side so the paper's Table 1 (previous algorithm \[3\] against the new one) can be
/// reproduced in the simulator with everything else identical.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// The paper's section 6: model-based heading control with integral action and pole placement at
    /// the control rate, on the fused attitude estimate, plus centering with hysteresis.
    ModelBased,
    /// The paper's reference \[3\]: vision only at about 4 Hz, a kinematic proportional heading law, and a
    /// centre rule that modifies the heading reference continuously.
    Baseline,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    pub algorithm: Algorithm,
    /// Control rate; the heading controller is discretised at exactly this rate (paper: 30 Hz).
    pub rate_hz: f64,
    /// Nominal inclination alpha of the staircase the controller is designed for (k_grav uses it).
    pub stair_inclination_deg: f64,
    pub speeds: Speeds,
    pub heading: HeadingParams,
    pub centering: CenteringParams,
    pub sequencer: SequencerParams,
    pub baseline: BaselineParams,
    pub inputs: InputLimits,
}

/// Forward speeds of the climb (the paper assumes a constant forward speed while climbing).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Speeds {
    /// Driving up to and onto the first step.
    pub approach_m_s: f64,
    /// On the flight, model-based algorithm.
    pub climb_m_s: f64,
    /// Speed to arrive at the landing with (beyond the paper: it names the abrupt landing as future work).
    pub landing_m_s: f64,
    /// How fast the commanded forward speed may change between phases.
    pub accel_m_s2: f64,
}

/// The heading controller's pole placement and actuator limit.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingParams {
    /// zeta of the dominant closed-loop pole pair (paper: about 0.7).
    pub damping_ratio: f64,
    /// omega_n of the dominant pair; the paper keeps it close to the open loop's.
    pub natural_frequency_rad_s: f64,
    /// The third closed-loop pole (the augmented system has three states), as a continuous real pole
    /// at s = -third_pole_rad_s; mapped to the z plane with z = exp(s T) like the pair.
    pub third_pole_rad_s: f64,
    /// Saturation of the yaw-rate command u = omega_veh,des.
    pub max_yaw_rate_deg_s: f64,
}

/// Centering with hysteresis on ln(d_L / d_R) (> 0: the robot is right of the centre line).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CenteringParams {
    /// |ln(d_L/d_R)| at which the reference starts steering back to the centre line.
    pub engage_ln_ratio: f64,
    /// |ln(d_L/d_R)| below which the reference returns to 0 (inside the engage threshold).
    pub release_ln_ratio: f64,
    /// Heading reference while steering back toward the centre line.
    pub reference_angle_deg: f64,
    /// Larger |ln(d_L/d_R)| is refused as absurd (the robot cannot be that close to a wall and climbing).
    pub max_abs_ln_ratio: f64,
    /// A centre observation older than this is not used; with none fresh the reference returns to 0.
    pub max_age_s: f64,
}

/// The climb sequence: approach, mount the first step, climb, level out at the top, stop.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequencerParams {
    /// Pitch above which the nose is lifting onto the first step (approach -> mount).
    pub mount_pitch_deg: f64,
    /// Pitch above which the robot is on the flight (mount -> climb), held for `climb_hold_s`.
    pub climb_pitch_deg: f64,
    pub climb_hold_s: f64,
    /// Hold the heading toward the stairs on the approach and the first step. The paper did not:
    /// its robot drove onto the first step and only then started the control algorithm, so a
    /// robot put down at an angle reached the flight at that angle and off to the side.
    pub steer_before_flight: bool,
    /// Arms go flat for traction after this commanded distance on the flight, or this time, whichever first.
    pub arms_flat_after_m: f64,
    pub arms_flat_after_s: f64,
    /// Top detection is armed only after this commanded distance on the flight.
    pub top_armed_after_m: f64,
    /// Pitch below which the robot is levelling out on the landing, held for `level_hold_s` = top.
    pub level_pitch_deg: f64,
    pub level_hold_s: f64,
    /// Slow down before the landing, from the laser's wall ahead (the paper did not: "the velocity
    /// at the top is not reduced, resulting in an abrupt landing").
    pub landing_slow_down: bool,
    /// Start slowing down when the wall ahead (seen by the laser at the top) is this close.
    pub slow_down_wall_m: f64,
    /// Be at the landing speed when the wall ahead is this close.
    pub landing_wall_m: f64,
    /// A wall-ahead observation older than this is ignored.
    pub wall_max_age_s: f64,
    /// Pitch above which the climb is aborted (tipping backwards).
    pub abort_pitch_deg: f64,
    /// A phase that lasts longer than its timeout aborts the climb (stop): something is wrong.
    pub approach_timeout_s: f64,
    pub mount_timeout_s: f64,
    pub climb_timeout_s: f64,
}

/// The previous algorithm of the paper's reference \[3\].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineParams {
    /// Rate at which it recomputes its command (the old vision loop: about 4 Hz).
    pub rate_hz: f64,
    /// Kp of u = -Kp (theta - r), 1/s.
    pub heading_gain_per_s: f64,
    /// Heading reference per unit of ln(d_L/d_R): r = k_c ln(d_L/d_R), clamped.
    pub centre_gain_deg: f64,
    pub max_reference_deg: f64,
    /// Its forward speed on the flight.
    pub climb_m_s: f64,
    /// Its inputs come from vision at ~4 Hz, so they are older than the fused estimate.
    pub max_age_s: f64,
}

/// What the controller refuses from its inputs, and how long it holds a command through bad input.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputLimits {
    /// Attitude older than this is stale (model-based algorithm; the baseline uses its own limit).
    pub attitude_max_age_s: f64,
    /// |heading| beyond this is refused: the model is linearised about 0 and perception assumes +-45 deg.
    pub max_abs_heading_deg: f64,
    /// Through bad or stale attitude the last good command is held for this long, then the tracks stop.
    pub hold_last_command_s: f64,
    /// Laser and vision observations are seen from their publish time plus this lag, at the first
    /// step at or after it, not from when they happen to arrive: so the process, the simulator's
    /// fast mode and a replay step on the same observations (`shm_types::align`). The loop takes
    /// every queued observation before each step, so this only covers a sample delivered later
    /// than its publish stamp; one later than that is taken at once and counted `input_late`.
    pub align_observations_s: f64,
}

impl ControllerParams {
    /// Control period T in seconds on a robot whose gyros sample at `gyro_rate_hz`: the whole
    /// number of gyro periods nearest to 1 / `rate_hz`.
    ///
    /// The controller steps on attitude estimates, which come at the gyro rate, so it can only run
    /// at a divisor of that rate; the model is discretised at the period it really runs at (200 Hz
    /// gyros and the paper's 30 Hz give 7 gyro periods, 35 ms, 28.6 Hz), so there is no period
    /// jitter by design and no mismatch between the design and the loop.
    pub fn period_s(&self, gyro_rate_hz: f64) -> f64 {
        let ratio = (gyro_rate_hz / self.rate_hz).round().max(1.0);
        ratio / gyro_rate_hz
    }
}

impl Validate for ControllerParams {
    fn validate(&self, v: &mut Validator) {
        v.range("rate_hz", self.rate_hz, 5.0, 1000.0);
        v.range("stair_inclination_deg", self.stair_inclination_deg, 0.0, 45.0);
        v.section("speeds", &self.speeds);
        v.section("heading", &self.heading);
        v.section("centering", &self.centering);
        v.section("sequencer", &self.sequencer);
        v.section("baseline", &self.baseline);
        v.section("inputs", &self.inputs);
        // A pole pair beyond the Nyquist frequency cannot be represented at this rate.
        let nyquist = std::f64::consts::PI * self.rate_hz;
        v.ensure(
            "heading.natural_frequency_rad_s",
            self.heading.natural_frequency_rad_s < 0.5 * nyquist,
            format!("must be well below the Nyquist frequency ({nyquist:.1} rad/s at rate_hz)"),
        );
        v.ensure(
            "heading.third_pole_rad_s",
            self.heading.third_pole_rad_s < nyquist,
            format!("must be below the Nyquist frequency ({nyquist:.1} rad/s at rate_hz)"),
        );
        v.ensure(
            "baseline.rate_hz",
            self.baseline.rate_hz <= self.rate_hz,
            "the baseline cannot recompute faster than the controller is stepped",
        );
    }
}

impl Validate for Speeds {
    fn validate(&self, v: &mut Validator) {
        v.range("approach_m_s", self.approach_m_s, 0.01, 2.0);
        v.range("climb_m_s", self.climb_m_s, 0.01, 2.0);
        v.range("landing_m_s", self.landing_m_s, 0.01, 2.0);
        v.range("accel_m_s2", self.accel_m_s2, 0.05, 20.0);
        v.ensure(
            "landing_m_s",
            self.landing_m_s <= self.climb_m_s,
            "slowing down for the landing means landing_m_s <= climb_m_s",
        );
    }
}

impl Validate for HeadingParams {
    fn validate(&self, v: &mut Validator) {
        v.range("damping_ratio", self.damping_ratio, 0.1, 2.0);
        v.range(
            "natural_frequency_rad_s",
            self.natural_frequency_rad_s,
            0.1,
            500.0,
        );
        v.range("third_pole_rad_s", self.third_pole_rad_s, 0.1, 5000.0);
        v.range("max_yaw_rate_deg_s", self.max_yaw_rate_deg_s, 1.0, 360.0);
    }
}

impl Validate for CenteringParams {
    fn validate(&self, v: &mut Validator) {
        v.range("engage_ln_ratio", self.engage_ln_ratio, 0.01, 5.0);
        v.range("release_ln_ratio", self.release_ln_ratio, 0.0, 5.0);
        v.range("reference_angle_deg", self.reference_angle_deg, 0.0, 45.0);
        v.range("max_abs_ln_ratio", self.max_abs_ln_ratio, 0.1, 10.0);
        v.range("max_age_s", self.max_age_s, 0.01, 10.0);
        v.ensure(
            "release_ln_ratio",
            self.release_ln_ratio < self.engage_ln_ratio,
            "the release threshold must lie inside the engage threshold (hysteresis)",
        );
        v.ensure(
            "engage_ln_ratio",
            self.engage_ln_ratio < self.max_abs_ln_ratio,
            "the engage threshold must lie inside max_abs_ln_ratio, or it could never be reached",
        );
    }
}

impl Validate for SequencerParams {
    fn validate(&self, v: &mut Validator) {
        v.range("mount_pitch_deg", self.mount_pitch_deg, 0.5, 30.0);
        v.range("climb_pitch_deg", self.climb_pitch_deg, 1.0, 45.0);
        v.range("climb_hold_s", self.climb_hold_s, 0.0, 10.0);
        v.range("arms_flat_after_m", self.arms_flat_after_m, 0.0, 20.0);
        v.range("arms_flat_after_s", self.arms_flat_after_s, 0.0, 120.0);
        v.range("top_armed_after_m", self.top_armed_after_m, 0.0, 20.0);
        v.range("level_pitch_deg", self.level_pitch_deg, 0.5, 30.0);
        v.range("level_hold_s", self.level_hold_s, 0.0, 10.0);
        v.range("slow_down_wall_m", self.slow_down_wall_m, 0.1, 80.0);
        v.range("landing_wall_m", self.landing_wall_m, 0.05, 80.0);
        v.range("wall_max_age_s", self.wall_max_age_s, 0.01, 10.0);
        v.range("abort_pitch_deg", self.abort_pitch_deg, 5.0, 90.0);
        v.range("approach_timeout_s", self.approach_timeout_s, 0.1, 3600.0);
        v.range("mount_timeout_s", self.mount_timeout_s, 0.1, 3600.0);
        v.range("climb_timeout_s", self.climb_timeout_s, 0.1, 3600.0);
        v.ensure(
            "climb_pitch_deg",
            self.climb_pitch_deg > self.mount_pitch_deg,
            "being on the flight must mean more pitch than starting to mount",
        );
        v.ensure(
            "level_pitch_deg",
            self.level_pitch_deg < self.climb_pitch_deg,
            "level must mean less pitch than climbing, or the top is detected at once",
        );
        v.ensure(
            "abort_pitch_deg",
            self.abort_pitch_deg > self.climb_pitch_deg,
            "the abort pitch must lie above the climbing pitch",
        );
        v.ensure(
            "landing_wall_m",
            self.landing_wall_m < self.slow_down_wall_m,
            "the landing speed is reached closer to the wall than the slow-down starts",
        );
    }
}

impl Validate for BaselineParams {
    fn validate(&self, v: &mut Validator) {
        v.range("rate_hz", self.rate_hz, 0.5, 1000.0);
        v.range("heading_gain_per_s", self.heading_gain_per_s, 0.0, 100.0);
        v.range("centre_gain_deg", self.centre_gain_deg, 0.0, 90.0);
        v.range("max_reference_deg", self.max_reference_deg, 0.0, 45.0);
        v.range("climb_m_s", self.climb_m_s, 0.01, 2.0);
        v.range("max_age_s", self.max_age_s, 0.01, 10.0);
    }
}

impl Validate for InputLimits {
    fn validate(&self, v: &mut Validator) {
        v.range("attitude_max_age_s", self.attitude_max_age_s, 0.001, 10.0);
        v.range("max_abs_heading_deg", self.max_abs_heading_deg, 1.0, 90.0);
        v.range("hold_last_command_s", self.hold_last_command_s, 0.0, 2.0);
        v.range("align_observations_s", self.align_observations_s, 0.0, 0.1);
    }
}
