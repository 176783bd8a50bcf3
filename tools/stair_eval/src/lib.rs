//! The evaluation harness: the robot's real software (perception, estimator, controller
//! libraries) climbing the simulator's calibrated staircase in fast mode, scored as the paper's
//! Table 1 (V_eff, theta_RMS, RMS ln(d_L/d_R)) plus wall contacts, completion and landing speed.
//!
//! Three algorithms ([`Algorithm`]), each a profile of the process set's own configuration
//! (`config/profiles/<name>/`, overlays on perception.toml, estimator.toml and controller.toml, the
//! same `stairctl climb --algorithm` stages):
//! - `paper`: laser walls and vision stair edges -> the attitude Kalman filter with gyros and tilt
//!   -> the model-based heading controller with hysteresis centering (paper sections 3-6); vision at
//!   about 10 Hz, headings fused when they arrive, abrupt landing.
//! - `baseline`: the paper's previous algorithm (its reference \[3\]): vision only at 4 Hz, the
//!   kinematic proportional law on vision's heading, the centre moving the reference all the time.
//! - `beyond`: what this implementation adds: every frame (30 Hz), late-measurement fusion at the
//!   samples' own times, the landing slow-down from the laser's wall ahead, a tuned speed.
//!
//! No algorithm reads the scenario or the ground truth: the [`stack::Stack`] sees only the sensor
//! samples the simulator delivers, as the messages the acquisition processes publish for them
//! ([`sim_io`]), plus `config/robot.toml`, the profile's files and `eval.toml`. It runs the processes' own tasks (`perception::task`, `estimator::task`,
//! `controller::task`): there is no second copy of the wiring to drift from the deployed one.

pub mod accuracy;
pub mod delay;
pub mod params;
pub mod replay;
pub mod run;
pub mod shadow;
pub mod sim_io;
pub mod stack;

use serde::Serialize;

pub use accuracy::{AccuracyTracker, BiasSample, EstimatorAccuracy};
pub use params::EvalParams;
pub use run::{AlgorithmSummary, ClimbSummary, Profile, Setup, SetupError};
pub use shadow::Shadowed;
pub use stack::{PipelineStats, Stack};

/// Which software climbs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    Paper,
    Baseline,
    Beyond,
}

impl Algorithm {
    pub const ALL: [Algorithm; 3] = [Algorithm::Paper, Algorithm::Baseline, Algorithm::Beyond];

    /// The name used on the command line and as the JSON key.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Paper => "paper",
            Algorithm::Baseline => "baseline",
            Algorithm::Beyond => "beyond",
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown algorithm name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}` (expected paper, baseline or beyond)")]
pub struct UnknownAlgorithm(pub String);

impl std::str::FromStr for Algorithm {
    type Err = UnknownAlgorithm;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgorithm(s.to_string()))
    }
}

/// The paper's Table 1 (Helmick et al. 2002, section 7): V_eff (cm/s), theta_RMS (deg),
/// RMS ln(d_L/d_R), for the previous algorithm and the new one.
pub mod table1 {
    pub const PREVIOUS: [f64; 3] = [24.0, 8.5, 0.93];
    pub const NEW: [f64; 3] = [48.0, 7.2, 0.64];
}
