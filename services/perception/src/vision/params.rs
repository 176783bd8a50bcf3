//! Parameters of the vision stair-edge algorithm (`[vision]` in `config/perception.toml`).
//!
//! The camera's intrinsics and mounting come from `config/robot.toml` through
//! [`super::CameraModel`]; this struct holds only the algorithm's own choices. Gradient thresholds
//! are in grey levels per pixel (of the lightly smoothed image).

use serde::Deserialize;
use stair_config::{Validate, Validator};

/// Tuning of the edge detector, linker, filters and heading estimate (paper section 3).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionParams {
    /// Pixels at or below this level are black.
    pub dark_level: u8,
    /// Pixels at or above this level are saturated.
    pub bright_level: u8,
    /// A frame with more black pixels than this share is refused (lens cap, lights off).
    pub max_dark_fraction: f64,
    /// A frame with more saturated pixels than this share is refused (blinded by a light).
    pub max_saturated_fraction: f64,
    /// The 2nd-98th percentile spread must reach this many grey levels (fog, a blank wall).
    pub min_contrast: u8,
    /// Hysteresis thresholds of the edge detector, grey levels per pixel (paper: a low threshold).
    pub low_threshold: f64,
    pub high_threshold: f64,
    /// Chains are cut into straight pieces where they leave the chord by more than this, px.
    pub split_tolerance_px: f64,
    /// Pieces shorter than this (in pixels) are dropped before linking.
    pub min_piece_px: usize,
    /// Stair edges are within this angle of the image's horizontal (|heading| <= 45 deg and the
    /// camera's pitch bound it), deg.
    pub max_edge_angle_deg: f64,
    /// Linking of small collinear edges: largest gap between them, px ...
    pub link_max_gap_px: f64,
    /// ... largest perpendicular offset of one from the other's line, px ...
    pub link_max_offset_px: f64,
    /// ... and largest angle between them, deg.
    pub link_max_angle_deg: f64,
    /// Straight-line filter: largest RMS distance of an edge's pixels from its line, px.
    pub max_rms_px: f64,
    /// Length filter: shortest horizontal length L_h, px.
    pub min_length_px: f64,
    /// Parallel-and-close filter: of two edges within this distance ...
    pub duplicate_distance_px: f64,
    /// ... and this angle of each other, the shorter is dropped, deg.
    pub duplicate_angle_deg: f64,
    /// Edges whose heading is further than this from the frame's merit-weighted median are dropped.
    pub heading_consensus_deg: f64,
    /// Edges must lie at least this far below the body plane's horizon, px.
    pub min_horizon_margin_px: f64,
    /// An end point closer than this to the image border is clipped, not a wall contact, px.
    pub border_margin_px: f64,
    /// Two parallel edges of opposite polarity at most this far apart (px, the lower one darker
    /// above, the upper one darker below) are the two boundaries of one dark nosing band, which
    /// meet a wall at the same column (see `bands`).
    pub band_max_gap_px: f64,
    /// A wall contact closer than this to the robot's centre is not one (the robot is wider), m.
    pub min_wall_distance_m: f64,
    /// End points of different steps within this lateral distance of each other are one wall, m ...
    pub wall_cluster_m: f64,
    /// ... and a wall needs at least this many of them.
    pub min_wall_contacts: usize,
    /// The frame needs at least this many stair edges.
    pub min_edges: usize,
    /// Heading variance = this / G (G: the paper's figure of merit, px), rad^2 px.
    pub variance_per_merit: f64,
    /// Bounds of the reported heading standard deviation, deg.
    pub heading_sigma_floor_deg: f64,
    pub heading_sigma_max_deg: f64,
    /// Fit the body's roll relative to the nosings with the heading (see `vision::plane`) rather
    /// than take the paper's zero, which reads the rocking's roll as heading.
    pub fit_plane_roll: bool,
    /// The edges' roll gains must spread by this much (weighted standard deviation, rad of
    /// heading per rad of roll) for roll and heading to be told apart.
    pub roll_fit_min_gain_spread: f64,
    /// A fitted roll beyond this is refused (the frame is then read with zero roll), deg.
    pub max_plane_roll_deg: f64,
}

impl Validate for VisionParams {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "bright_level",
            self.bright_level > self.dark_level,
            "must be above dark_level",
        );
        v.range("max_dark_fraction", self.max_dark_fraction, 0.0, 1.0);
        v.range("max_saturated_fraction", self.max_saturated_fraction, 0.0, 1.0);
        v.range("low_threshold", self.low_threshold, 0.1, 255.0);
        v.range("high_threshold", self.high_threshold, 0.1, 255.0);
        v.ensure(
            "high_threshold",
            self.high_threshold >= self.low_threshold,
            "must be at least low_threshold",
        );
        v.range("split_tolerance_px", self.split_tolerance_px, 0.1, 20.0);
        v.range_int("min_piece_px", self.min_piece_px as u64, 2, 10_000);
        v.range("max_edge_angle_deg", self.max_edge_angle_deg, 1.0, 89.0);
        v.range("link_max_gap_px", self.link_max_gap_px, 0.0, 1000.0);
        v.range("link_max_offset_px", self.link_max_offset_px, 0.0, 100.0);
        v.range("link_max_angle_deg", self.link_max_angle_deg, 0.0, 45.0);
        v.range("max_rms_px", self.max_rms_px, 0.05, 20.0);
        v.range("min_length_px", self.min_length_px, 2.0, 10_000.0);
        v.range("duplicate_distance_px", self.duplicate_distance_px, 0.0, 100.0);
        v.range("duplicate_angle_deg", self.duplicate_angle_deg, 0.0, 45.0);
        v.range("heading_consensus_deg", self.heading_consensus_deg, 0.1, 45.0);
        v.range("min_horizon_margin_px", self.min_horizon_margin_px, 0.0, 1000.0);
        v.range("border_margin_px", self.border_margin_px, 0.0, 100.0);
        v.range("band_max_gap_px", self.band_max_gap_px, 0.0, 100.0);
        v.range("min_wall_distance_m", self.min_wall_distance_m, 0.0, 10.0);
        v.range("wall_cluster_m", self.wall_cluster_m, 0.001, 1.0);
        v.range_int("min_wall_contacts", self.min_wall_contacts as u64, 1, 100);
        v.range_int("min_edges", self.min_edges as u64, 1, 1000);
        v.positive("variance_per_merit", self.variance_per_merit);
        v.range("heading_sigma_floor_deg", self.heading_sigma_floor_deg, 0.0, 45.0);
        v.range("heading_sigma_max_deg", self.heading_sigma_max_deg, 0.01, 90.0);
        v.ensure(
            "heading_sigma_max_deg",
            self.heading_sigma_max_deg >= self.heading_sigma_floor_deg,
            "must be at least heading_sigma_floor_deg",
        );
        v.range(
            "roll_fit_min_gain_spread",
            self.roll_fit_min_gain_spread,
            0.01,
            100.0,
        );
        v.range("max_plane_roll_deg", self.max_plane_roll_deg, 0.1, 30.0);
    }
}
