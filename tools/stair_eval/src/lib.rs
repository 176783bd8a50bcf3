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
    use crate::AlgorithmSummary;

    pub const PREVIOUS: [f64; 3] = [24.0, 8.5, 0.93];
    pub const NEW: [f64; 3] = [48.0, 7.2, 0.64];
    /// The metrics' names, in the order of the rows above.
    pub const METRICS: [&str; 3] = ["v_eff_cm_s", "theta_rms_deg", "ln_dl_dr_rms"];
    /// How close a simulated row must come to the robot's to call the simulator calibrated (issue
    /// 13): every metric within 25 % of the paper's.
    pub const TOLERANCE: f64 = 0.25;

    /// One metric of one row: the paper's robot, the simulator, and their ratio.
    #[derive(Debug, Clone, PartialEq, serde::Serialize)]
    pub struct Cell {
        pub metric: &'static str,
        pub paper: f64,
        pub simulated: Option<f64>,
        /// simulated / paper.
        pub ratio: Option<f64>,
        /// The ratio within 1 +- `TOLERANCE`; false when the metric has no value (no climb
        /// completed).
        pub within_tolerance: bool,
    }

    /// An algorithm's three Table 1 metrics, in the order of the rows above.
    pub fn metrics(s: &AlgorithmSummary) -> [Option<f64>; 3] {
        [s.v_eff_cm_s, s.theta_rms_deg, s.ln_dl_dr_rms]
    }

    /// The calibration of one Table 1 row: the simulated metrics against the robot's figures.
    pub fn row(paper: &[f64; 3], values: [Option<f64>; 3]) -> [Cell; 3] {
        std::array::from_fn(|k| {
            let ratio = values[k].map(|v| v / paper[k]);
            Cell {
                metric: METRICS[k],
                paper: paper[k],
                simulated: values[k],
                ratio,
                within_tolerance: ratio.is_some_and(|r| (r - 1.0).abs() <= TOLERANCE),
            }
        })
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn a_row_is_within_tolerance_only_when_every_metric_is() {
            let cells = row(&NEW, [Some(53.9), Some(1.05), Some(0.81)]);
            assert!(cells[0].within_tolerance, "{:?}", cells[0]);
            assert!((cells[0].ratio.unwrap() - 53.9 / 48.0).abs() < 1e-12);
            assert!(
                !cells[1].within_tolerance,
                "7 times better heading is not calibrated"
            );
            assert!(!cells[2].within_tolerance, "0.81 / 0.64 = 1.27");
            let edge = row(&PREVIOUS, [Some(18.0), Some(8.5 * 1.25), None]);
            assert!(edge[0].within_tolerance && edge[1].within_tolerance);
            assert!(!edge[2].within_tolerance && edge[2].ratio.is_none());
        }
    }
}
