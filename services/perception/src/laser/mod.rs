//! Laser walls (paper section 4): heading and wall distances from one scan of the stairwell walls.
//!
//! The laser scans in the plane perpendicular to the robot's vertical axis, so while climbing it sees
//! only the stairwell's walls. A sliding window over the scan is grown while a random-sampling least
//! median of squares line fits it ([`window`], [`lmeds`]); the segments found give the heading
//! modulo a quarter turn and the distances to the side walls ([`heading`]).
//!
//! Conventions: beam `i` points at `-90 + i * resolution` deg, counterclockwise, beam 0 to the
//! robot's right; points are in the robot frame (x forward, y left, origin at the robot's centre,
//! the laser `mount_forward_m` ahead of it). Heading is counterclockwise positive relative to the
//! flight's axis, in radians.

mod heading;
mod lmeds;
mod params;
mod points;
mod window;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use params::LaserParams;

use points::{BeamTable, ScanPoints};
use window::{RawSegment, WindowScratch};

/// What the algorithm must know about the scanner (from `config/robot.toml` `[sensors.laser]`, or
/// from the log being replayed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanGeometry {
    /// Angle between consecutive beams, deg.
    pub resolution_deg: f64,
    /// The scanner's maximum range: readings at or beyond it carry no echo.
    pub max_range_m: f64,
    /// How far the scanner sits ahead of the robot's centre (distances are reported from the centre).
    pub mount_forward_m: f64,
}

impl ScanGeometry {
    /// Angle of beam 0: straight to the right (SICK and CARMEN convention).
    pub const FIRST_BEAM_DEG: f64 = -90.0;

    /// The robot's own scanner.
    pub fn from_robot(laser: &stair_config::robot::Laser) -> Self {
        Self {
            resolution_deg: laser.resolution_deg,
            max_range_m: laser.max_range_m,
            mount_forward_m: laser.forward_m,
        }
    }

    /// Angle of beam `i`, radians, counterclockwise from straight ahead.
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        (Self::FIRST_BEAM_DEG + i as f64 * self.resolution_deg).to_radians()
    }

    /// Most beams a scan may have: one every `resolution_deg` from -90 to +90 deg.
    pub fn max_beams(&self) -> usize {
        (180.0 / self.resolution_deg + 1e-6).floor() as usize + 1
    }
}

/// How the readings of one scan were classified.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BeamCounts {
    pub total: usize,
    /// In range: turned into points.
    pub valid: usize,
    /// At or beyond the maximum range: no echo.
    pub max_range: usize,
    /// Below the minimum range.
    pub too_close: usize,
    /// Not finite, negative or beyond any physical range.
    pub absurd: usize,
}

/// What a segment was judged to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WallRole {
    /// A wall along the flight, left of the robot: gives d_L.
    Left,
    /// A wall along the flight, right of the robot: gives d_R.
    Right,
    /// Perpendicular to the flight (the wall at the top): heading only.
    Across,
    /// Agrees with the heading modulo pi/2 but is neither clearly along nor across: heading only.
    Oblique,
    /// Disagrees with the dominant direction: ignored.
    Clutter,
}

/// One line segment of a scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WallSegment {
    /// End points in the robot frame, m.
    pub start: [f64; 2],
    pub end: [f64; 2],
    /// Direction of the line in the robot frame, in (-pi/2, pi/2].
    pub direction_rad: f64,
    /// The heading this segment implies: `-direction` wrapped into [-pi/4, pi/4).
    pub heading_rad: f64,
    pub length_m: f64,
    /// Inliers of the fit.
    pub points: usize,
    /// RMS perpendicular residual of the inliers, m.
    pub rms_m: f64,
    /// Variance of `direction_rad` from the fit's residuals, rad^2.
    pub direction_var_rad2: f64,
    /// For side walls: signed distance of the line from the robot's centre, positive to the left.
    pub offset_m: f64,
    pub first_beam: u32,
    pub last_beam: u32,
    pub role: WallRole,
}

/// The observation of one scan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LaserWalls {
    /// Heading relative to the flight, CCW positive, in [-pi/4, pi/4).
    pub heading_rad: f64,
    /// Variance of the heading for the Kalman filter, rad^2.
    pub heading_variance_rad2: f64,
    /// Perpendicular distances from the robot's centre to the left and right walls, when seen.
    pub d_left_m: Option<f64>,
    pub d_right_m: Option<f64>,
    pub segments: Vec<WallSegment>,
    pub beams: BeamCounts,
}

impl LaserWalls {
    /// The centring measurement d_L / d_R (> 1: the robot is right of centre), when both walls are seen.
    pub fn centre_ratio(&self) -> Option<f64> {
        match (self.d_left_m, self.d_right_m) {
            (Some(l), Some(r)) if r > 0.0 => Some(l / r),
            _ => None,
        }
    }

    /// Distance from the robot's centre to the nearest wall across the flight ahead of it (the wall at
    /// the top), measured along the flight: what the climb sequencer slows down for.
    pub fn wall_ahead_m(&self) -> Option<f64> {
        // The flight's direction in the robot frame is -heading.
        let (sin, cos) = (-self.heading_rad).sin_cos();
        self.segments
            .iter()
            .filter(|s| s.role == WallRole::Across)
            .map(|s| {
                let mid = [(s.start[0] + s.end[0]) / 2.0, (s.start[1] + s.end[1]) / 2.0];
                mid[0] * cos + mid[1] * sin
            })
            .filter(|d| *d > 0.0)
            .min_by(f64::total_cmp)
    }
}

/// Why a scan gave no observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum LaserReject {
    #[error("empty scan")]
    EmptyScan,
    #[error("more beams than the scanner's field of view holds")]
    TooManyBeams,
    #[error("every reading is at maximum range (no echo)")]
    AllMaxRange,
    #[error("too many absurd readings (NaN, negative or beyond any physical range)")]
    AbsurdValues,
    #[error("too few points in range")]
    TooFewPoints,
    #[error("no line segment found")]
    NoSegment,
}

impl LaserReject {
    /// Stable snake_case name (for counters and JSON keys).
    pub fn name(self) -> &'static str {
        match self {
            Self::EmptyScan => "empty_scan",
            Self::TooManyBeams => "too_many_beams",
            Self::AllMaxRange => "all_max_range",
            Self::AbsurdValues => "absurd_values",
            Self::TooFewPoints => "too_few_points",
            Self::NoSegment => "no_segment",
        }
    }
}

/// A scan that gave no observation, with why and how its readings were classified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, thiserror::Error)]
#[error("{reason}")]
pub struct NoLaserObservation {
    pub reason: LaserReject,
    pub beams: BeamCounts,
}

pub type LaserOutcome = Result<LaserWalls, NoLaserObservation>;

/// The generator of one scan's line-fit samples: seeded from the configured seed and the scan's
/// sequence number, so that a scan's result never depends on the scans before it.
pub fn scan_rng(seed: u64, scan_seq: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ scan_seq.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The laser wall extractor: parameters, per-geometry tables and reusable buffers.
#[derive(Debug, Clone)]
pub struct WallExtractor {
    params: LaserParams,
    table: BeamTable,
    points: ScanPoints,
    raw: Vec<RawSegment>,
    scratch: WindowScratch,
}

impl WallExtractor {
    pub fn new(params: LaserParams, geometry: ScanGeometry) -> Self {
        let beams = geometry.max_beams();
        Self {
            params,
            table: BeamTable::new(geometry, beams),
            points: ScanPoints::default(),
            raw: Vec::new(),
            scratch: WindowScratch::default(),
        }
    }

    pub fn params(&self) -> &LaserParams {
        &self.params
    }

    pub fn geometry(&self) -> &ScanGeometry {
        self.table.geometry()
    }

    /// Observe one scan (`ranges` in metres, beam 0 to the right) with the per-scan generator of
    /// [`scan_rng`].
    pub fn observe_seq(&mut self, ranges: &[f64], scan_seq: u64) -> LaserOutcome {
        let mut rng = scan_rng(self.params.seed, scan_seq);
        self.observe(ranges, &mut rng)
    }

    /// Observe one scan with the caller's generator.
    pub fn observe<R: Rng + ?Sized>(&mut self, ranges: &[f64], rng: &mut R) -> LaserOutcome {
        let p = &self.params;
        let reject = |reason, beams| Err(NoLaserObservation { reason, beams });
        if ranges.is_empty() {
            return reject(LaserReject::EmptyScan, BeamCounts::default());
        }
        let beams = self.table.classify(ranges, p, &mut self.points);
        if ranges.len() > self.table.beams() {
            return reject(LaserReject::TooManyBeams, beams);
        }
        if beams.absurd as f64 > p.max_absurd_fraction * beams.total as f64 {
            return reject(LaserReject::AbsurdValues, beams);
        }
        if beams.max_range + beams.absurd == beams.total {
            return reject(LaserReject::AllMaxRange, beams);
        }
        if beams.valid < p.min_valid_points {
            return reject(LaserReject::TooFewPoints, beams);
        }
        self.raw.clear();
        window::find_segments(&self.points, p, rng, &mut self.scratch, &mut self.raw);
        let mut segments = Vec::with_capacity(self.raw.len());
        heading::to_wall_segments(&self.raw, &mut segments);
        let Some(verdict) = heading::judge(&mut segments, p) else {
            return reject(LaserReject::NoSegment, beams);
        };
        Ok(LaserWalls {
            heading_rad: verdict.heading_rad,
            heading_variance_rad2: verdict.heading_variance_rad2,
            d_left_m: verdict.d_left_m,
            d_right_m: verdict.d_right_m,
            segments,
            beams,
        })
    }
}
