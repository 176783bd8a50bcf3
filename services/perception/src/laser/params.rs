//! Parameters of the laser wall algorithm (`[laser]` in `config/perception.toml`).
//!
//! Sensor facts (beam count, resolution, maximum range, mounting) come from `config/robot.toml`
//! through [`super::ScanGeometry`]; this struct holds only the algorithm's own choices.

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// Tuning of the sliding-window least-median-of-squares wall extraction (paper section 4).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserParams {
    /// Base seed of the line-fit sampler; each scan's generator is seeded from it and the scan's
    /// sequence number, so any scan can be re-run alone with the same result.
    pub seed: u64,
    /// Readings below this are treated as invalid (dazzle, the robot's own body).
    pub min_range_m: f64,
    /// Readings within this margin of the sensor's maximum range count as "max range" (no echo).
    pub max_range_margin_m: f64,
    /// Readings beyond this (or negative, or not finite) are physically absurd: a corrupt telegram.
    pub absurd_range_m: f64,
    /// A scan with a larger share of absurd readings is refused as a whole.
    pub max_absurd_fraction: f64,
    /// A scan needs at least this many usable points to be worth fitting.
    pub min_valid_points: usize,
    /// Size of a fresh sliding window, in points.
    pub window_min_points: usize,
    /// Points added to the window at each growth step.
    pub window_grow_points: usize,
    /// The m-th error used by the fit, as a fraction of the window (0.5: the median).
    pub mth_error_fraction: f64,
    /// The m-th error must not exceed this distance for the line to be accepted, m.
    pub fit_threshold_m: f64,
    /// Random pairs drawn before a window is declared not to fit a line.
    pub fit_tries: u32,
    /// Two sampled points closer than this do not define a direction (counts as a failed try).
    pub min_pair_separation_m: f64,
    /// When a grown window needs a new line, the new line must keep this share of the old one's
    /// inliers (it must be the same wall, not the next one round a corner).
    pub refit_keep_fraction: f64,
    /// A segment's inliers are cut into separate runs where more than this many consecutive points
    /// are not inliers ...
    pub max_run_outliers: usize,
    /// ... or where two consecutive inliers are further apart than this.
    pub max_inlier_gap_m: f64,
    /// A recorded segment needs at least this many inliers ...
    pub min_segment_points: usize,
    /// ... and at least this length.
    pub min_segment_length_m: f64,
    /// Segments whose heading differs from the scan's by more than this are dropped as clutter.
    pub heading_outlier_deg: f64,
    /// A segment within this angle of the flight's axis is a side wall (for d_L and d_R).
    pub side_wall_tolerance_deg: f64,
    /// A side wall must be at least this far from the robot's centre.
    pub min_wall_distance_m: f64,
    /// Parallel segments on one side within this distance of each other are one wall.
    pub wall_cluster_m: f64,
    /// Lower bound of the reported heading standard deviation (model error of the walls).
    pub heading_sigma_floor_deg: f64,
}

impl Validate for LaserParams {
    fn validate(&self, v: &mut Validator) {
        v.range("min_range_m", self.min_range_m, 0.0, 1.0);
        v.range("max_range_margin_m", self.max_range_margin_m, 0.0, 1.0);
        v.range("absurd_range_m", self.absurd_range_m, 1.0, 1.0e6);
        v.range("max_absurd_fraction", self.max_absurd_fraction, 0.0, 1.0);
        v.range_int("min_valid_points", self.min_valid_points as u64, 2, 10_000);
        v.range_int("window_min_points", self.window_min_points as u64, 3, 1000);
        v.range_int("window_grow_points", self.window_grow_points as u64, 1, 100);
        v.range("mth_error_fraction", self.mth_error_fraction, 0.1, 1.0);
        v.range("fit_threshold_m", self.fit_threshold_m, 1e-4, 1.0);
        v.range_int("fit_tries", self.fit_tries, 1, 10_000);
        v.range("min_pair_separation_m", self.min_pair_separation_m, 0.0, 10.0);
        v.range("refit_keep_fraction", self.refit_keep_fraction, 0.0, 1.0);
        v.range_int("max_run_outliers", self.max_run_outliers as u64, 0, 1000);
        v.range("max_inlier_gap_m", self.max_inlier_gap_m, 0.001, 100.0);
        v.range_int("min_segment_points", self.min_segment_points as u64, 2, 10_000);
        v.range("min_segment_length_m", self.min_segment_length_m, 0.0, 100.0);
        v.range("heading_outlier_deg", self.heading_outlier_deg, 0.1, 45.0);
        v.range("side_wall_tolerance_deg", self.side_wall_tolerance_deg, 0.1, 44.0);
        v.range("min_wall_distance_m", self.min_wall_distance_m, 0.0, 10.0);
        v.range("wall_cluster_m", self.wall_cluster_m, 0.0, 10.0);
        v.range("heading_sigma_floor_deg", self.heading_sigma_floor_deg, 0.0, 45.0);
        v.ensure(
            "min_valid_points",
            self.min_valid_points >= self.window_min_points,
            format!("must be at least window_min_points ({})", self.window_min_points),
        );
    }
}
