//! Laser scans of a stairwell seen from above: two side walls along the flight (staircase frame S:
//! x up the flight, y left), an optional wall across the top, optional boxes, range noise and
//! no-echo gaps.

use rand::Rng;

use crate::laser::ScanGeometry;

/// An axis-aligned box in the staircase frame (clutter: a bag against a wall, a person's legs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

/// The walls the scanner can see.
#[derive(Debug, Clone, PartialEq)]
pub struct Stairwell {
    /// Distance between the side walls.
    pub width_m: f64,
    /// Whether each side wall exists (an open side, a balustrade the laser sees through).
    pub left_wall: bool,
    pub right_wall: bool,
    /// The left wall ends here (a landing opens beyond it), if it ends.
    pub left_wall_end_x_m: Option<f64>,
    /// The wall across the top of the flight, at this x.
    pub top_wall_x_m: Option<f64>,
    pub obstacles: Vec<Obstacle>,
}

impl Stairwell {
    /// The paper's test stairwell: 1.5 m wide, walls on all sides, the top wall 4 m up.
    pub fn paper() -> Self {
        Self {
            width_m: 1.5,
            left_wall: true,
            right_wall: true,
            left_wall_end_x_m: None,
            top_wall_x_m: Some(4.0),
            obstacles: Vec::new(),
        }
    }
}

/// Where the robot's centre is and where it points (heading CCW from the flight's axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

/// Imperfections of the scanner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanNoise {
    /// Range error, uniform in +-this (SICK LMS-200: +-5 mm).
    pub range_m: f64,
    /// Probability that a beam returns no echo (dark or glancing surfaces).
    pub dropout: f64,
    /// Number of contiguous no-echo gaps of `gap_beams` beams each.
    pub gaps: usize,
    pub gap_beams: usize,
}

impl ScanNoise {
    pub const LMS200: Self = Self {
        range_m: 0.005,
        dropout: 0.02,
        gaps: 2,
        gap_beams: 6,
    };
}

/// The truth of a synthetic scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanTruth {
    pub heading_rad: f64,
    pub d_left_m: f64,
    pub d_right_m: f64,
}

/// Ray-cast one scan of `beams` beams; no echo is reported as the geometry's maximum range.
pub fn render_scan<R: Rng + ?Sized>(
    well: &Stairwell,
    pose: Pose2,
    geometry: &ScanGeometry,
    beams: usize,
    noise: &ScanNoise,
    rng: &mut R,
) -> (Vec<f64>, ScanTruth) {
    let (s, c) = pose.heading_rad.sin_cos();
    let origin = (
        pose.x_m + geometry.mount_forward_m * c,
        pose.y_m + geometry.mount_forward_m * s,
    );
    let half = 0.5 * well.width_m;
    let mut ranges: Vec<f64> = (0..beams)
        .map(|i| {
            let a = pose.heading_rad + geometry.beam_angle_rad(i);
            let d = (a.cos(), a.sin());
            let mut best = f64::INFINITY;
            let mut hit = |t: f64, ok: bool| {
                if ok && t > 1e-9 && t < best {
                    best = t;
                }
            };
            // Side walls y = +-half.
            if d.1.abs() > 1e-12 {
                let t = (half - origin.1) / d.1;
                let x = origin.0 + t * d.0;
                hit(t, well.left_wall && well.left_wall_end_x_m.is_none_or(|e| x <= e));
                hit((-half - origin.1) / d.1, well.right_wall);
            }
            if let (Some(top), true) = (well.top_wall_x_m, d.0.abs() > 1e-12) {
                let t = (top - origin.0) / d.0;
                let y = origin.1 + t * d.1;
                hit(t, y.abs() <= half + 2.0);
            }
            for o in &well.obstacles {
                for (edge, along_x) in [
                    (o.x_min, true),
                    (o.x_max, true),
                    (o.y_min, false),
                    (o.y_max, false),
                ] {
                    let (p, q, lo, hi) = if along_x {
                        (origin.0, d.0, o.y_min, o.y_max)
                    } else {
                        (origin.1, d.1, o.x_min, o.x_max)
                    };
                    if q.abs() < 1e-12 {
                        continue;
                    }
                    let t = (edge - p) / q;
                    let other = if along_x {
                        origin.1 + t * d.1
                    } else {
                        origin.0 + t * d.0
                    };
                    hit(t, (lo..=hi).contains(&other));
                }
            }
            best
        })
        .collect();
    let gap_starts: Vec<usize> = (0..noise.gaps)
        .map(|_| rng.random_range(0..beams.max(1)))
        .collect();
    for (i, r) in ranges.iter_mut().enumerate() {
        let in_gap = gap_starts.iter().any(|&g| i >= g && i < g + noise.gap_beams);
        let dropped = noise.dropout > 0.0 && rng.random::<f64>() < noise.dropout;
        let e = if noise.range_m > 0.0 {
            rng.random_range(-noise.range_m..=noise.range_m)
        } else {
            0.0
        };
        *r = if in_gap || dropped || (*r + e).is_nan() || *r + e >= geometry.max_range_m {
            geometry.max_range_m
        } else {
            *r + e
        };
    }
    let truth = ScanTruth {
        heading_rad: pose.heading_rad,
        d_left_m: half - pose.y_m,
        d_right_m: half + pose.y_m,
    };
    (ranges, truth)
}
