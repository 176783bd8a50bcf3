//! `config/eval.toml`: how the harness wires the libraries for each algorithm, and the processing
//! delays it models.
//!
//! Nothing here describes the world: the staircase, the disturbances and the sensors' imperfections
//! are the simulator's scenario, which no algorithm reads. This file holds what the robot's own
//! software would be configured with (which sensors feed the filter, at what rate vision runs,
//! whether late measurements are fused at their own time), plus the compute time of each
//! perception step, which on the robot is simply how long the code takes.

use controller::ControllerParams;
use serde::Deserialize;
use stair_config::{Validate, Validator};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalParams {
    pub wiring: WiringParams,
    pub delays: DelayParams,
    /// The paper's new algorithm (section 3 to 6 as published).
    pub paper: Profile,
    /// Everything this implementation knows that the paper did not.
    pub beyond: Profile,
}

impl EvalParams {
    /// The file's name in the configuration directory.
    pub const FILE: &'static str = "eval.toml";
}

/// Choices of the glue between the libraries that are the same for every algorithm.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WiringParams {
    /// Absolute measurements (tilt, headings) are held back until the gyros have run this long, so
    /// the estimator initialises from a still robot and measures the gyro biases from rest.
    pub rest_before_fusing_s: f64,
    /// The drives' track speeds reach the software this often, s (the realtime set's CAN cycle,
    /// acquisition.toml `can_cycle_ms`): the estimator subtracts the tracks' acceleration from the
    /// tilt readings with them (estimator.toml `[motion]`).
    pub motor_feedback_period_s: f64,
}

/// Compute time of each perception step: from the moment its input reaches the software to the
/// moment its result reaches the estimator (the devices' own delays are the simulator's).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelayParams {
    pub laser_s: f64,
    pub vision_s: f64,
    pub tilt_s: f64,
}

/// How one model-based algorithm is wired.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Camera frames processed per second (30: every frame of the 30 Hz camera).
    pub vision_rate_hz: f64,
    /// Feed the laser's walls to the filter and the centering.
    pub use_laser: bool,
    /// Fuse each observation at the time its sample was taken (late-measurement handling); if
    /// false, at the time its result arrives, as a filter without a history would.
    pub fuse_at_measurement_time: bool,
    /// Pass the laser's wall ahead to the sequencer, which then slows down before the landing.
    pub landing_slow_down: bool,
    /// Vision fits the body's roll on the nosings with the heading (perception.toml's
    /// `fit_plane_roll` for this algorithm: the paper's vision takes it as zero).
    pub fit_plane_roll: bool,
    /// Changes to `config/controller.toml` for this algorithm only.
    #[serde(default)]
    pub controller: ControllerOverrides,
}

/// Optional replacements of `config/controller.toml` values (only the ones a profile tunes).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerOverrides {
    pub climb_m_s: Option<f64>,
    pub landing_m_s: Option<f64>,
    pub accel_m_s2: Option<f64>,
    pub slow_down_wall_m: Option<f64>,
    pub landing_wall_m: Option<f64>,
    pub damping_ratio: Option<f64>,
    pub natural_frequency_rad_s: Option<f64>,
    pub max_yaw_rate_deg_s: Option<f64>,
    pub engage_ln_ratio: Option<f64>,
    pub release_ln_ratio: Option<f64>,
    pub reference_angle_deg: Option<f64>,
}

impl ControllerOverrides {
    /// `base` with these overrides applied (validate the result before use).
    pub fn apply(&self, base: &ControllerParams) -> ControllerParams {
        let mut p = base.clone();
        let set = |dst: &mut f64, src: Option<f64>| {
            if let Some(v) = src {
                *dst = v;
            }
        };
        set(&mut p.speeds.climb_m_s, self.climb_m_s);
        set(&mut p.speeds.landing_m_s, self.landing_m_s);
        set(&mut p.speeds.accel_m_s2, self.accel_m_s2);
        set(&mut p.sequencer.slow_down_wall_m, self.slow_down_wall_m);
        set(&mut p.sequencer.landing_wall_m, self.landing_wall_m);
        set(&mut p.heading.damping_ratio, self.damping_ratio);
        set(
            &mut p.heading.natural_frequency_rad_s,
            self.natural_frequency_rad_s,
        );
        set(&mut p.heading.max_yaw_rate_deg_s, self.max_yaw_rate_deg_s);
        set(&mut p.centering.engage_ln_ratio, self.engage_ln_ratio);
        set(&mut p.centering.release_ln_ratio, self.release_ln_ratio);
        set(&mut p.centering.reference_angle_deg, self.reference_angle_deg);
        p
    }
}

impl Validate for EvalParams {
    fn validate(&self, v: &mut Validator) {
        v.section("wiring", &self.wiring);
        v.section("delays", &self.delays);
        v.section("paper", &self.paper);
        v.section("beyond", &self.beyond);
    }
}

impl Validate for WiringParams {
    fn validate(&self, v: &mut Validator) {
        v.range("rest_before_fusing_s", self.rest_before_fusing_s, 0.0, 10.0);
        v.range(
            "motor_feedback_period_s",
            self.motor_feedback_period_s,
            0.001,
            1.0,
        );
    }
}

impl Validate for DelayParams {
    fn validate(&self, v: &mut Validator) {
        v.range("laser_s", self.laser_s, 0.0, 0.5);
        v.range("vision_s", self.vision_s, 0.0, 0.5);
        v.range("tilt_s", self.tilt_s, 0.0, 0.5);
    }
}

impl Validate for Profile {
    fn validate(&self, v: &mut Validator) {
        v.range("vision_rate_hz", self.vision_rate_hz, 0.1, 30.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_override_replaces_its_value_and_nothing_else() {
        let dir = stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
        let base: ControllerParams = dir.load(controller::CONFIG_FILE).unwrap();
        assert_eq!(ControllerOverrides::default().apply(&base), base);
        let o = ControllerOverrides {
            climb_m_s: Some(1.01),
            landing_m_s: Some(0.11),
            accel_m_s2: Some(2.01),
            slow_down_wall_m: Some(2.51),
            landing_wall_m: Some(1.51),
            damping_ratio: Some(0.81),
            natural_frequency_rad_s: Some(6.01),
            max_yaw_rate_deg_s: Some(101.0),
            engage_ln_ratio: Some(0.61),
            release_ln_ratio: Some(0.21),
            reference_angle_deg: Some(8.01),
        };
        let p = o.apply(&base);
        let got = [
            p.speeds.climb_m_s,
            p.speeds.landing_m_s,
            p.speeds.accel_m_s2,
            p.sequencer.slow_down_wall_m,
            p.sequencer.landing_wall_m,
            p.heading.damping_ratio,
            p.heading.natural_frequency_rad_s,
            p.heading.max_yaw_rate_deg_s,
            p.centering.engage_ln_ratio,
            p.centering.release_ln_ratio,
            p.centering.reference_angle_deg,
        ];
        let want = [1.01, 0.11, 2.01, 2.51, 1.51, 0.81, 6.01, 101.0, 0.61, 0.21, 8.01];
        assert_eq!(got, want);
        assert_eq!(p.baseline, base.baseline, "the baseline is never overridden");
    }
}
