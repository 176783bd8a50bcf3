//! `config/perception.toml`: the parameters of both perception algorithms.

use serde::Deserialize;
use stair_config::{Validate, Validator};

use crate::laser::LaserParams;
use crate::vision::VisionParams;

/// The whole file: one section per algorithm.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionParams {
    pub laser: LaserParams,
    pub vision: VisionParams,
}

impl PerceptionParams {
    /// The file's name in the configuration directory.
    pub const FILE: &'static str = "perception.toml";
}

impl Validate for PerceptionParams {
    fn validate(&self, v: &mut Validator) {
        v.section("laser", &self.laser);
        v.section("vision", &self.vision);
    }
}
