//! A fitted image line segment: what linking, filtering and the heading work on.

use super::chains::Moments;

/// A straight edge in the image (pixels, u right, v down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeLine {
    pub moments: Moments,
    pub centroid: (f64, f64),
    /// Unit direction, u component >= 0 (so `t` grows to the right).
    pub dir: (f64, f64),
    pub rms_px: f64,
    /// Extent along `dir` from the centroid.
    pub t_min: f64,
    pub t_max: f64,
}

impl EdgeLine {
    /// Fit `moments` and span the segment over the given end points (projected onto the line).
    pub fn fit(moments: Moments, ends: impl IntoIterator<Item = (f64, f64)>) -> Option<Self> {
        let (centroid, dir, rms_px) = moments.fit()?;
        let (mut t_min, mut t_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for (u, v) in ends {
            let t = (u - centroid.0) * dir.0 + (v - centroid.1) * dir.1;
            t_min = t_min.min(t);
            t_max = t_max.max(t);
        }
        (t_max > t_min).then_some(Self {
            moments,
            centroid,
            dir,
            rms_px,
            t_min,
            t_max,
        })
    }

    pub fn point(&self, t: f64) -> (f64, f64) {
        (self.centroid.0 + t * self.dir.0, self.centroid.1 + t * self.dir.1)
    }

    /// Left and right end points.
    pub fn left(&self) -> (f64, f64) {
        self.point(self.t_min)
    }

    pub fn right(&self) -> (f64, f64) {
        self.point(self.t_max)
    }

    /// Angle from the image's horizontal, rad (positive: going down to the right).
    pub fn angle(&self) -> f64 {
        self.dir.1.atan2(self.dir.0)
    }

    /// Slope dv/du (`None` for a vertical line).
    pub fn slope(&self) -> Option<f64> {
        (self.dir.0 > 1e-9).then(|| self.dir.1 / self.dir.0)
    }

    /// Row at which the line crosses column `u`.
    pub fn v_at(&self, u: f64) -> Option<f64> {
        self.slope().map(|k| self.centroid.1 + k * (u - self.centroid.0))
    }

    /// Horizontal length L_h, px.
    pub fn horizontal_length(&self) -> f64 {
        (self.t_max - self.t_min) * self.dir.0
    }

    /// Signed perpendicular distance of a point from the line.
    pub fn offset_of(&self, p: (f64, f64)) -> f64 {
        (p.1 - self.centroid.1) * self.dir.0 - (p.0 - self.centroid.0) * self.dir.1
    }
}
