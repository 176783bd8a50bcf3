//! Vision stair edges (paper section 3): heading and wall distances from one camera frame.
//!
//! Pipeline: frame checks (size, black, saturated, contrast) -> edge detection with a low threshold
//! ([`edges`]) -> chains cut into straight pieces ([`chains`]) -> linking of small collinear edges
//! ([`link`]) -> straight-line, length and parallel-and-close filters ([`filters`]) -> per-edge
//! heading `atan(f k / (cos(beta) (v_m - v0)))` with sigma `1 / y_n^2`, the figure of merit
//! `G = sum(L_h) / sum(sigma)` and the merit-weighted heading ([`heading`], [`camera`]) -> wall
//! distances from the edges' wall contacts, a dark nosing band's two boundaries merged onto the
//! nosing ([`bands`]).
//!
//! Input: a `width x height` 8-bit grayscale frame, row-major. Heading CCW positive relative to
//! the flight, radians; distances from the robot's centre, metres.

mod bands;
mod camera;
mod chains;
pub mod edges;
mod filters;
mod heading;
mod line;
mod link;
mod params;
pub mod plane;

use serde::Serialize;

pub use camera::CameraModel;
pub use edges::{EDGE as EDGE_PIXEL, EdgeDetector, EdgeThresholds};
pub use filters::FilterCounts;
pub use params::VisionParams;

use chains::{ChainTracer, Piece};
use line::EdgeLine;
use link::{LinkRules, Linker};

/// One stair edge of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StairEdge {
    /// Left and right end points in the image, px (u right, v down).
    pub start: [f64; 2],
    pub end: [f64; 2],
    /// k = dv/du.
    pub slope: f64,
    /// y_m: the row where the edge's line crosses the principal column, px.
    pub v_at_centre: f64,
    /// The heading this edge implies, rad: in the body plane, or for a used edge of a frame whose
    /// roll was fitted, in the fitted nosings' plane.
    pub heading_rad: f64,
    /// The paper's sigma = 1 / y_m^2 (y_m normalised, from the horizon).
    pub sigma: f64,
    /// L_h, px.
    pub horizontal_length_px: f64,
    pub rms_px: f64,
    pub pixels: usize,
    /// d(heading)/d(roll of the body relative to the nosings' plane) for this edge: near edges
    /// barely move with the roll, far ones a lot.
    pub roll_gain: f64,
    /// Whether the edge agreed with the frame's heading and was used.
    pub used: bool,
}

/// The observation of one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StairEdges {
    /// Heading relative to the flight, CCW positive, rad.
    pub heading_rad: f64,
    /// Variance for the Kalman filter, rad^2 (from the figure of merit).
    pub heading_variance_rad2: f64,
    /// The paper's figure of merit G = sum(L_h) / sum(sigma), px.
    pub merit: f64,
    pub d_left_m: Option<f64>,
    pub d_right_m: Option<f64>,
    /// The body's roll relative to the nosings (left side up), fitted from the edges' headings;
    /// `None` when it was not fitted (configured off, or edges too few or too alike).
    pub plane_roll_rad: Option<f64>,
    pub edges: Vec<StairEdge>,
    pub stats: FrameStats,
}

impl StairEdges {
    /// d_L / d_R when both walls' contacts were seen.
    pub fn centre_ratio(&self) -> Option<f64> {
        match (self.d_left_m, self.d_right_m) {
            (Some(l), Some(r)) if r > 0.0 => Some(l / r),
            _ => None,
        }
    }
}

/// What happened inside the pipeline (for diagnostics and counters).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FrameStats {
    pub mean_level: f64,
    pub dark_fraction: f64,
    pub saturated_fraction: f64,
    /// 2nd-98th percentile spread, grey levels.
    pub contrast: u8,
    pub edge_pixels: usize,
    pub pieces: usize,
    pub linked_edges: usize,
    pub filtered: FilterCounts,
    pub stair_edges: usize,
}

/// Why a frame gave no observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum VisionReject {
    #[error("frame size does not match the camera")]
    WrongSize,
    #[error("frame is black")]
    Black,
    #[error("frame is saturated")]
    Saturated,
    #[error("frame has no contrast")]
    LowContrast,
    #[error("no edges in the frame")]
    NoEdges,
    #[error("edges found, but no consistent stair edges")]
    NoStairEdges,
}

impl VisionReject {
    /// Stable snake_case name (for counters and JSON keys).
    pub fn name(self) -> &'static str {
        match self {
            Self::WrongSize => "wrong_size",
            Self::Black => "black",
            Self::Saturated => "saturated",
            Self::LowContrast => "low_contrast",
            Self::NoEdges => "no_edges",
            Self::NoStairEdges => "no_stair_edges",
        }
    }
}

/// A frame that gave no observation, with why and what was measured before refusing it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, thiserror::Error)]
#[error("{reason}")]
pub struct NoVisionObservation {
    pub reason: VisionReject,
    pub stats: FrameStats,
}

pub type VisionOutcome = Result<StairEdges, NoVisionObservation>;

/// The vision stair-edge detector: camera, parameters and buffers reused across frames.
#[derive(Debug, Clone)]
pub struct StairEdgeDetector {
    camera: CameraModel,
    params: VisionParams,
    detector: EdgeDetector,
    tracer: ChainTracer,
    linker: Linker,
    pieces: Vec<Piece>,
    lines: Vec<EdgeLine>,
}

impl StairEdgeDetector {
    pub fn new(camera: CameraModel, params: VisionParams) -> Self {
        Self {
            camera,
            params,
            detector: EdgeDetector::default(),
            tracer: ChainTracer::default(),
            linker: Linker::default(),
            pieces: Vec::new(),
            lines: Vec::new(),
        }
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    pub fn params(&self) -> &VisionParams {
        &self.params
    }

    /// The edge map of the last frame (`EDGE_PIXEL` on edge pixels), for display and comparison.
    pub fn edge_map(&self) -> &[u8] {
        &self.detector.map
    }

    /// Observe one frame (`width * height` bytes, row-major).
    pub fn observe(&mut self, pixels: &[u8]) -> VisionOutcome {
        let (cam, p) = (self.camera, &self.params);
        let mut stats = FrameStats::default();
        let reject = |reason, stats| Err(NoVisionObservation { reason, stats });
        if cam.width < 3 || cam.height < 3 || pixels.len() != cam.width * cam.height {
            return reject(VisionReject::WrongSize, stats);
        }
        if let Some(reason) = check_levels(pixels, p, &mut stats) {
            return reject(reason, stats);
        }
        let thresholds = EdgeThresholds {
            low: p.low_threshold,
            high: p.high_threshold,
            // Pixel gradients are noisier than fitted lines: a looser bound at pixel level.
            max_edge_angle_rad: (p.max_edge_angle_deg + 15.0).min(89.0).to_radians(),
        };
        stats.edge_pixels = self.detector.detect(pixels, cam.width, cam.height, &thresholds);
        if stats.edge_pixels == 0 {
            return reject(VisionReject::NoEdges, stats);
        }
        self.pieces.clear();
        self.tracer.pieces(
            &self.detector.map,
            cam.width,
            cam.height,
            p.split_tolerance_px,
            p.min_piece_px,
            &mut self.pieces,
        );
        stats.pieces = self.pieces.len();
        let max_angle = p.max_edge_angle_deg.to_radians();
        self.lines.clear();
        let rules = LinkRules {
            max_gap_px: p.link_max_gap_px,
            max_offset_px: p.link_max_offset_px,
            max_angle_rad: p.link_max_angle_deg.to_radians(),
            max_edge_angle_rad: max_angle,
        };
        self.linker.link(&self.pieces, &rules, &mut self.lines);
        stats.linked_edges = self.lines.len();
        stats.filtered = filters::apply(
            &mut self.lines,
            &filters::FilterRules {
                max_rms_px: p.max_rms_px,
                max_edge_angle_rad: max_angle,
                min_length_px: p.min_length_px,
                duplicate_distance_px: p.duplicate_distance_px,
                duplicate_angle_rad: p.duplicate_angle_deg.to_radians(),
            },
        );
        let mut edges = Vec::with_capacity(self.lines.len());
        heading::to_stair_edges(&self.lines, &cam, p, &mut edges);
        stats.stair_edges = edges.len();
        let polarity: Vec<Option<bool>> = edges
            .iter()
            .map(|e| bands::darker_below(pixels, &cam, e))
            .collect();
        let Some(verdict) = heading::judge(&mut edges, &polarity, &cam, p) else {
            return reject(VisionReject::NoStairEdges, stats);
        };
        Ok(StairEdges {
            heading_rad: verdict.heading_rad,
            heading_variance_rad2: verdict.heading_variance_rad2,
            merit: verdict.merit,
            d_left_m: verdict.d_left_m,
            d_right_m: verdict.d_right_m,
            plane_roll_rad: verdict.plane_roll_rad,
            edges,
            stats,
        })
    }
}

/// Black, saturated and flat frames are refused before any edge work.
fn check_levels(pixels: &[u8], p: &VisionParams, stats: &mut FrameStats) -> Option<VisionReject> {
    let mut hist = [0u32; 256];
    for &x in pixels {
        hist[x as usize] += 1;
    }
    let n = pixels.len() as f64;
    let sum: f64 = hist.iter().enumerate().map(|(v, &c)| v as f64 * c as f64).sum();
    stats.mean_level = sum / n;
    stats.dark_fraction = hist[..=p.dark_level as usize]
        .iter()
        .map(|&c| c as f64)
        .sum::<f64>()
        / n;
    stats.saturated_fraction = hist[p.bright_level as usize..]
        .iter()
        .map(|&c| c as f64)
        .sum::<f64>()
        / n;
    let percentile = |q: f64| {
        let target = (q * n) as u64;
        let mut acc = 0u64;
        for (v, &c) in hist.iter().enumerate() {
            acc += c as u64;
            if acc > target {
                return v as u8;
            }
        }
        255
    };
    stats.contrast = percentile(0.98).saturating_sub(percentile(0.02));
    if stats.dark_fraction > p.max_dark_fraction {
        Some(VisionReject::Black)
    } else if stats.saturated_fraction > p.max_saturated_fraction {
        Some(VisionReject::Saturated)
    } else if stats.contrast < p.min_contrast {
        Some(VisionReject::LowContrast)
    } else {
        None
    }
}
