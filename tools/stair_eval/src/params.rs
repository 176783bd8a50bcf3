//! `config/eval.toml`: what only the fast-mode harness needs: the compute time of each perception
//! step, and the drives' report period that the CAN owner keeps in the process set.
//!
//! Nothing here describes the world (the staircase, the disturbances and the sensors' imperfections
//! are the simulator's scenario, which no algorithm reads), and nothing here is a choice of the
//! robot's software: the algorithms are the process set's own configuration files as each profile
//! has them (`config/profiles/`).

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalParams {
    pub wiring: WiringParams,
    pub delays: DelayParams,
}

impl EvalParams {
    /// The file's name in the configuration directory.
    pub const FILE: &'static str = "eval.toml";
}

/// What the process set does that the harness stands in for.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WiringParams {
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

impl Validate for EvalParams {
    fn validate(&self, v: &mut Validator) {
        v.section("wiring", &self.wiring);
        v.section("delays", &self.delays);
    }
}

impl Validate for WiringParams {
    fn validate(&self, v: &mut Validator) {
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
