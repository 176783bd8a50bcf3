//! From line segments to the scan's observation (paper section 4, last paragraph).
//!
//! Every segment implies a heading `mod(-direction, pi/2)` wrapped into [-45, 45) deg, because walls
//! are parallel or perpendicular to the flight and the robot is within 45 deg of straight up. The
//! scan's heading is the length-weighted circular mean (period pi/2) of the segments that agree with
//! the dominant direction; segments that disagree are clutter. Side walls (within a tolerance of
//! the flight's axis) then give the distances to the left and right walls.
//!
//! Sign: a wall of the flight that appears in the robot frame at direction `phi` (CCW from the
//! robot's forward axis) means the flight's axis is at `phi` in the robot frame, so the robot's
//! heading relative to the flight is `-phi`.

use super::window::RawSegment;
use super::{LaserParams, WallRole, WallSegment};
use crate::angle::{quarter_circular_mean, quarter_diff, wrap_half, wrap_quarter};

/// What the segments of one scan say.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentVerdict {
    pub heading_rad: f64,
    pub heading_variance_rad2: f64,
    pub d_left_m: Option<f64>,
    pub d_right_m: Option<f64>,
}

/// Turn raw segments into wall segments (with their implied heading) without judging them yet.
pub fn to_wall_segments(raw: &[RawSegment], out: &mut Vec<WallSegment>) {
    out.clear();
    out.extend(raw.iter().map(|r| {
        let [a, b] = r.fit.end_points();
        WallSegment {
            start: [a.0, a.1],
            end: [b.0, b.1],
            direction_rad: r.fit.direction_rad,
            heading_rad: wrap_quarter(-r.fit.direction_rad),
            length_m: r.fit.length(),
            points: r.fit.n,
            rms_m: r.fit.residual_var.sqrt(),
            direction_var_rad2: r.fit.direction_var(),
            offset_m: 0.0,
            first_beam: r.first_beam,
            last_beam: r.last_beam,
            role: WallRole::Clutter,
        }
    }));
}

/// Judge the segments (set each one's role and offset) and compute the scan's heading, variance and
/// wall distances. `None` when there is no segment.
pub fn judge(segments: &mut [WallSegment], params: &LaserParams) -> Option<SegmentVerdict> {
    let tol = params.heading_outlier_deg.to_radians();
    // The dominant direction: the segment whose neighbourhood (within tol) holds the most length.
    let support = |h: f64| -> f64 {
        segments
            .iter()
            .filter(|s| quarter_diff(s.heading_rad, h).abs() <= tol)
            .map(|s| s.length_m)
            .sum()
    };
    let seed = segments
        .iter()
        .map(|s| (s.heading_rad, support(s.heading_rad)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    let agrees = |s: &WallSegment, h: f64| quarter_diff(s.heading_rad, h).abs() <= tol;
    let mean0 = quarter_circular_mean(
        segments
            .iter()
            .filter(|s| agrees(s, seed))
            .map(|s| (s.heading_rad, s.length_m)),
    )?;
    let heading = quarter_circular_mean(
        segments
            .iter()
            .filter(|s| agrees(s, mean0))
            .map(|s| (s.heading_rad, s.length_m)),
    )
    .unwrap_or(mean0);

    let side_tol = params.side_wall_tolerance_deg.to_radians();
    // The flight's left direction in the robot frame.
    let (left_x, left_y) = (heading.sin(), heading.cos());
    let (mut w_sum, mut w2_var, mut w_dev2, mut w2_sum) = (0.0, 0.0, 0.0, 0.0);
    for s in segments.iter_mut() {
        if !agrees(s, heading) {
            s.role = WallRole::Clutter;
            continue;
        }
        let w = s.length_m;
        let dev = quarter_diff(s.heading_rad, heading);
        w_sum += w;
        w2_sum += w * w;
        w2_var += w * w * s.direction_var_rad2.min(1.0);
        w_dev2 += w * dev * dev;
        let relative = wrap_half(s.direction_rad + heading);
        if relative.abs() > side_tol {
            s.role = if (relative.abs() - std::f64::consts::FRAC_PI_2).abs() <= side_tol {
                WallRole::Across
            } else {
                WallRole::Oblique
            };
            continue;
        }
        // Signed distance of the wall from the robot's centre, positive to the left, measured along
        // the flight's left direction through the segment's midpoint. Using the scan's heading rather
        // than the segment's own direction keeps a short segment's angle error from being
        // extrapolated back to the robot (2.5 m away, 1 deg is already 4 cm).
        let (mx, my) = (0.5 * (s.start[0] + s.end[0]), 0.5 * (s.start[1] + s.end[1]));
        s.offset_m = mx * left_x + my * left_y;
        s.role = if s.offset_m.abs() < params.min_wall_distance_m {
            WallRole::Oblique
        } else if s.offset_m > 0.0 {
            WallRole::Left
        } else {
            WallRole::Right
        };
    }
    let n_eff = if w2_sum > 0.0 { w_sum * w_sum / w2_sum } else { 1.0 };
    let floor = params.heading_sigma_floor_deg.to_radians();
    let variance = w2_var / (w_sum * w_sum) + (w_dev2 / w_sum) / n_eff + floor * floor;
    Some(SegmentVerdict {
        heading_rad: heading,
        heading_variance_rad2: variance,
        d_left_m: side_distance(segments, WallRole::Left, params.wall_cluster_m),
        d_right_m: side_distance(segments, WallRole::Right, params.wall_cluster_m),
    })
}

/// Distance to one side's wall: the length-weighted mean offset of the cluster of that side's
/// segments holding the most length (a box in front of the wall does not pull the wall in).
fn side_distance(segments: &[WallSegment], role: WallRole, cluster_m: f64) -> Option<f64> {
    let side = || segments.iter().filter(move |s| s.role == role);
    let near = |c: f64| side().filter(move |s| (s.offset_m.abs() - c).abs() <= cluster_m);
    let centre = side()
        .map(|s| {
            let c = s.offset_m.abs();
            (c, near(c).map(|t| t.length_m).sum::<f64>())
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    let (sum, w) = near(centre).fold((0.0, 0.0), |(a, w), s| {
        (a + s.length_m * s.offset_m.abs(), w + s.length_m)
    });
    (w > 0.0).then(|| sum / w)
}
