//! `config/perception.toml`: the parameters of both perception algorithms.

use serde::Deserialize;
use stair_config::{Validate, Validator};

use crate::laser::LaserParams;
use crate::vision::VisionParams;

/// The whole file: what the process runs, then one section per algorithm.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionParams {
    pub process: ProcessParams,
    pub laser: LaserParams,
    pub vision: VisionParams,
}

/// Which sensors the perception process turns into observations, and how often: what a profile
/// (`config/profiles/`) changes between the paper's algorithms.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessParams {
    /// Extract walls from the laser's scans (the paper's previous algorithm had no laser).
    pub laser: bool,
    /// Camera frames processed per second, by their capture times (30: every frame of the 30 Hz
    /// camera; the paper's new algorithm ran vision at about 10 Hz, its previous one at 4 Hz).
    pub vision_rate_hz: f64,
}

impl PerceptionParams {
    /// The file's name in the configuration directory.
    pub const FILE: &'static str = "perception.toml";
}

impl Validate for PerceptionParams {
    fn validate(&self, v: &mut Validator) {
        v.section("process", &self.process);
        v.section("laser", &self.laser);
        v.section("vision", &self.vision);
    }
}

impl Validate for ProcessParams {
    fn validate(&self, v: &mut Validator) {
        v.range("vision_rate_hz", self.vision_rate_hz, 0.1, 30.0);
    }
}
