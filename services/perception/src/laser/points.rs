//! From raw ranges to usable points: every reading is classified, and only in-range echoes become
//! points (in the robot frame: x forward, y left, origin at the robot's centre).
//!
//! No-echo and max-range readings are normal (open doorways, the far end of a corridor) and are
//! simply skipped; physically absurd values (NaN, negative, astronomically large) are counted so
//! that a corrupt scan can be refused as a whole instead of being fitted.

use super::{BeamCounts, ScanGeometry};
use crate::laser::LaserParams;

/// Usable points of one scan, in beam order.
#[derive(Debug, Clone, Default)]
pub struct ScanPoints {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    /// Index of the beam each point came from.
    pub beams: Vec<u32>,
}

impl ScanPoints {
    pub fn clear(&mut self) {
        self.xs.clear();
        self.ys.clear();
        self.beams.clear();
    }
}

/// Cosine and sine of each beam's angle, computed once per geometry (the scan rate is 10 Hz but
/// the replay and the simulator run thousands of scans).
#[derive(Debug, Clone)]
pub struct BeamTable {
    geometry: ScanGeometry,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl BeamTable {
    pub fn new(geometry: ScanGeometry, beams: usize) -> Self {
        let (cos, sin) = (0..beams)
            .map(|i| geometry.beam_angle_rad(i).sin_cos())
            .map(|(s, c)| (c, s))
            .unzip();
        Self { geometry, cos, sin }
    }

    pub fn geometry(&self) -> &ScanGeometry {
        &self.geometry
    }

    pub fn beams(&self) -> usize {
        self.cos.len()
    }

    /// Classify every reading of `ranges` and write the usable ones into `out` as points.
    pub fn classify(&self, ranges: &[f64], params: &LaserParams, out: &mut ScanPoints) -> BeamCounts {
        out.clear();
        let mut counts = BeamCounts {
            total: ranges.len(),
            ..BeamCounts::default()
        };
        let max_range = self.geometry.max_range_m - params.max_range_margin_m;
        for (i, &r) in ranges.iter().enumerate().take(self.beams()) {
            if !r.is_finite() || r < 0.0 || r > params.absurd_range_m {
                counts.absurd += 1;
            } else if r >= max_range {
                counts.max_range += 1;
            } else if r < params.min_range_m {
                counts.too_close += 1;
            } else {
                counts.valid += 1;
                out.xs.push(r * self.cos[i] + self.geometry.mount_forward_m);
                out.ys.push(r * self.sin[i]);
                out.beams.push(i as u32);
            }
        }
        counts
    }
}
