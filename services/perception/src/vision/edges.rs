//! Edge detection with a low threshold (paper section 3): smoothing, gradients, non-maximum
//! suppression and hysteresis, written for speed on one core (integer arithmetic, row slices the
//! compiler can vectorise, buffers reused across frames).
//!
//! The image is smoothed with the binomial kernel [1 2 1] x [1 2 1] (sum 16) and differentiated by
//! central differences, so a gradient of `g` grey levels per pixel reads `32 g` here. Pixels whose
//! gradient direction cannot belong to a stair edge (edges within `max_edge_angle` of horizontal
//! have a mostly vertical gradient) are dropped before suppression, which both saves time and
//! removes the wall-floor junctions and door frames the low threshold would otherwise let through.

/// Gradient units per grey level per pixel.
const SCALE: f64 = 32.0;

/// Pixel classes in the edge map.
pub const NONE: u8 = 0;
pub const WEAK: u8 = 1;
pub const EDGE: u8 = 2;

/// Reusable buffers of the edge detector.
#[derive(Debug, Clone, Default)]
pub struct EdgeDetector {
    width: usize,
    height: usize,
    tmp: Vec<u16>,
    smooth: Vec<u16>,
    gx: Vec<i16>,
    gy: Vec<i16>,
    mag2: Vec<u32>,
    /// The result: [`EDGE`] on edge pixels.
    pub map: Vec<u8>,
    stack: Vec<u32>,
}

/// Thresholds in the detector's own units.
#[derive(Debug, Clone, Copy)]
pub struct EdgeThresholds {
    /// Grey levels per pixel.
    pub low: f64,
    pub high: f64,
    /// Largest angle of an edge from the horizontal kept at pixel level, rad.
    pub max_edge_angle_rad: f64,
}

impl EdgeDetector {
    fn resize(&mut self, width: usize, height: usize) {
        let n = width * height;
        self.width = width;
        self.height = height;
        self.tmp.resize(n, 0);
        self.smooth.resize(n, 0);
        self.gx.resize(n, 0);
        self.gy.resize(n, 0);
        self.mag2.resize(n, 0);
        self.map.resize(n, NONE);
    }

    /// Detect edges of `pixels` (row-major, `width * height`, at least 3 x 3). Returns the number
    /// of edge pixels; the map is in [`Self::map`].
    pub fn detect(&mut self, pixels: &[u8], width: usize, height: usize, t: &EdgeThresholds) -> usize {
        assert!(width >= 3 && height >= 3 && pixels.len() == width * height);
        self.resize(width, height);
        self.blur(pixels);
        self.gradients(t.max_edge_angle_rad);
        self.suppress(t)
    }

    fn blur(&mut self, pixels: &[u8]) {
        let w = self.width;
        for (src, dst) in pixels.chunks_exact(w).zip(self.tmp.chunks_exact_mut(w)) {
            dst[0] = 3 * src[0] as u16 + src[1] as u16;
            for c in 1..w - 1 {
                dst[c] = src[c - 1] as u16 + 2 * src[c] as u16 + src[c + 1] as u16;
            }
            dst[w - 1] = src[w - 2] as u16 + 3 * src[w - 1] as u16;
        }
        let h = self.height;
        for r in 0..h {
            let up = &self.tmp[r.saturating_sub(1) * w..][..w];
            let mid = &self.tmp[r * w..][..w];
            let down = &self.tmp[(r + 1).min(h - 1) * w..][..w];
            let dst = &mut self.smooth[r * w..][..w];
            for c in 0..w {
                dst[c] = up[c] + 2 * mid[c] + down[c];
            }
        }
    }

    fn gradients(&mut self, max_edge_angle_rad: f64) {
        let (w, h) = (self.width, self.height);
        // Keep pixels with |gx| <= tan(angle) |gy| (in 1/256 units), i.e. edges near horizontal.
        let ratio = (max_edge_angle_rad.tan() * 256.0).clamp(0.0, 32768.0) as i32;
        self.mag2[..w].fill(0);
        self.mag2[(h - 1) * w..].fill(0);
        for r in 1..h - 1 {
            let up = &self.smooth[(r - 1) * w..][..w];
            let mid = &self.smooth[r * w..][..w];
            let down = &self.smooth[(r + 1) * w..][..w];
            let gx = &mut self.gx[r * w..][..w];
            let gy = &mut self.gy[r * w..][..w];
            let mag = &mut self.mag2[r * w..][..w];
            mag[0] = 0;
            mag[w - 1] = 0;
            for c in 1..w - 1 {
                let x = mid[c + 1] as i32 - mid[c - 1] as i32;
                let y = down[c] as i32 - up[c] as i32;
                gx[c] = x as i16;
                gy[c] = y as i16;
                let keep = x.abs() * 256 <= ratio * y.abs();
                mag[c] = if keep { (x * x + y * y) as u32 } else { 0 };
            }
        }
    }

    /// Non-maximum suppression along the quantised gradient direction, then hysteresis.
    fn suppress(&mut self, t: &EdgeThresholds) -> usize {
        let (w, h) = (self.width, self.height);
        let low2 = (t.low * SCALE).powi(2) as u32;
        let high2 = (t.high * SCALE).powi(2) as u32;
        self.map.fill(NONE);
        self.stack.clear();
        // tan(22.5 deg) and tan(67.5 deg) in 1/256 units.
        const T22: i32 = 106;
        const T67: i32 = 618;
        let (mag, gx, gy) = (&self.mag2[..], &self.gx[..], &self.gy[..]);
        let map = &mut self.map[..];
        let stack = &mut self.stack;
        for r in 1..h - 1 {
            let row = r * w;
            let mag_row = &mag[row..row + w];
            for (c, &m) in mag_row.iter().enumerate().take(w - 1).skip(1) {
                if m < low2 {
                    continue;
                }
                let i = row + c;
                let (x, y) = (gx[i] as i32, gy[i] as i32);
                let ay = y.abs() * 256;
                let (a, b) = if ay <= T22 * x.abs() {
                    (i - 1, i + 1)
                } else if ay >= T67 * x.abs() {
                    (i - w, i + w)
                } else if (x > 0) == (y > 0) {
                    (i - w - 1, i + w + 1)
                } else {
                    (i - w + 1, i + w - 1)
                };
                // Ties: keep the first of a plateau (strictly greater than the earlier neighbour).
                if m > mag[a] && m >= mag[b] {
                    if m >= high2 {
                        map[i] = EDGE;
                        stack.push(i as u32);
                    } else {
                        map[i] = WEAK;
                    }
                }
            }
        }
        let mut edges = self.stack.len();
        while let Some(i) = self.stack.pop() {
            let i = i as usize;
            for n in [
                i - w - 1,
                i - w,
                i - w + 1,
                i - 1,
                i + 1,
                i + w - 1,
                i + w,
                i + w + 1,
            ] {
                if self.map[n] == WEAK {
                    self.map[n] = EDGE;
                    edges += 1;
                    self.stack.push(n as u32);
                }
            }
        }
        edges
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thresholds() -> EdgeThresholds {
        EdgeThresholds {
            low: 2.0,
            high: 5.0,
            max_edge_angle_rad: 60f64.to_radians(),
        }
    }

    #[test]
    fn a_horizontal_step_gives_one_thin_edge_line() {
        let (w, h) = (40, 30);
        let img: Vec<u8> = (0..w * h).map(|i| if i / w < 15 { 50 } else { 150 }).collect();
        let mut d = EdgeDetector::default();
        let n = d.detect(&img, w, h, &thresholds());
        // One pixel per column (borders excluded), on row 14 or 15.
        assert_eq!(n, w - 2);
        for c in 1..w - 1 {
            let rows: Vec<usize> = (0..h).filter(|&r| d.map[r * w + c] == EDGE).collect();
            assert_eq!(rows.len(), 1, "column {c}: {rows:?}");
            assert!((14..=15).contains(&rows[0]));
        }
    }

    #[test]
    fn a_vertical_step_is_not_a_stair_edge() {
        let (w, h) = (40, 30);
        let img: Vec<u8> = (0..w * h).map(|i| if i % w < 20 { 50 } else { 150 }).collect();
        let mut d = EdgeDetector::default();
        assert_eq!(d.detect(&img, w, h, &thresholds()), 0);
    }

    #[test]
    fn weak_edges_survive_only_when_connected_to_strong_ones() {
        let (w, h) = (80, 60);
        // Rows 0-14 at 100, rows 15-29 at 108: a weak-only step (about 3 grey levels per pixel
        // after smoothing), connected to nothing strong. Rows 30-59: a step whose contrast falls
        // gently from 100 (strong) on the left to 8 (weak) on the right.
        let img: Vec<u8> = (0..w * h)
            .map(|i| {
                let (r, c) = (i / w, i % w);
                if r < 15 {
                    100
                } else if r < 30 {
                    108
                } else {
                    (108 + (100 - 2 * c as i32).max(8)) as u8
                }
            })
            .collect();
        let mut d = EdgeDetector::default();
        d.detect(&img, w, h, &thresholds());
        let on = |rows: std::ops::Range<usize>, c: usize| rows.into_iter().any(|r| d.map[r * w + c] == EDGE);
        assert!(
            on(28..32, 10) && on(28..32, 70),
            "strong step and its weak continuation"
        );
        assert!((1..w - 1).all(|c| !on(12..18, c)), "isolated weak step");
    }
}
