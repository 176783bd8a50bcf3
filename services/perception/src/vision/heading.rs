//! From stair edges to the frame's observation (paper section 3, eqs. 1-3).
//!
//! Each edge gives a heading through [`CameraModel::heading_of_line`] and an uncertainty
//! `sigma = 1 / y_n^2` (y_n: its normalised distance below the horizon at the principal column).
//! Edges that disagree with the merit-weighted median heading are dropped (with
//! `fit_plane_roll`: that disagree with the line `heading - g_i roll` fitted over them, the body's
//! roll relative to the nosings, see [`super::plane`]; their headings are then taken in the fitted
//! plane); the frame's heading is
//! the mean of the rest weighted by their merit `L_h / sigma`, and its figure of merit is the paper's
//! `G = sum(L_h) / sum(sigma)`. The heading variance reported to the Kalman filter is
//! `variance_per_merit / G`, within the configured bounds: many long, near edges give a large G
//! and a small variance, a few short far ones the opposite.
//!
//! The centring measurement comes from the edges' end points: an end point that is not clipped by
//! the image border is where the step meets a wall; back-projected onto the body plane it gives
//! that wall's distance from the robot's centre along the flight's lateral direction. With the
//! roll fitted ([`super::plane`]) that plane is the nosings' plane as the rolled body sees it.

use super::bands;
use super::camera::CameraModel;
use super::line::EdgeLine;
use super::plane::{NosingPlane, RollFit, fit_heading_and_roll};
use super::{StairEdge, VisionParams};

/// The roll step of the numerical roll gain, rad.
const ROLL_STEP_RAD: f64 = 1e-4;
/// Consensus rounds: about the weighted median, then about each fitted (heading, roll).
const CONSENSUS_ROUNDS: usize = 4;
/// The first round's tolerance, as a multiple of `heading_consensus_deg`: far edges of a rolled
/// body stray several degrees from the median before the roll is known.
const FIRST_ROUND_WIDENING: f64 = 3.0;

/// What the edges of one frame say.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeVerdict {
    pub heading_rad: f64,
    pub heading_variance_rad2: f64,
    pub merit: f64,
    pub d_left_m: Option<f64>,
    pub d_right_m: Option<f64>,
    pub plane_roll_rad: Option<f64>,
}

/// Interpret each fitted line as a stair edge (heading, sigma, roll gain); lines at or above the
/// horizon, or implying a heading beyond +-45 deg, cannot be stair edges and are skipped. The
/// heading is the paper's (the body plane as the nosings' plane); the roll gain is how it moves
/// with the body's roll relative to the nosings ([`super::plane`]).
pub fn to_stair_edges(
    lines: &[EdgeLine],
    camera: &CameraModel,
    params: &VisionParams,
    out: &mut Vec<StairEdge>,
) {
    out.clear();
    let margin = params.min_horizon_margin_px;
    for l in lines {
        let (Some(k), Some(v_m)) = (l.slope(), l.v_at(camera.cx)) else {
            continue;
        };
        // The body plane's horizon is the image row v0; the whole edge must be below it.
        let v0 = camera.horizon_row();
        let (a, b) = (l.left(), l.right());
        if v_m - v0 < margin || a.1 - v0 < margin || b.1 - v0 < margin {
            continue;
        }
        let heading = camera.heading_of_line(k, v_m);
        if heading.abs() > std::f64::consts::FRAC_PI_4 {
            continue;
        }
        let y_n = camera.below_horizon(v_m);
        let in_plane = |roll_rad: f64| {
            camera
                .edge_direction(k, v_m, &NosingPlane { roll_rad }.normal())
                .map(|m| m.x.atan2(m.y))
        };
        let roll_gain = match (in_plane(ROLL_STEP_RAD), in_plane(-ROLL_STEP_RAD)) {
            (Some(up), Some(down)) => (up - down) / (2.0 * ROLL_STEP_RAD),
            _ => 0.0,
        };
        out.push(StairEdge {
            start: [a.0, a.1],
            end: [b.0, b.1],
            slope: k,
            v_at_centre: v_m,
            heading_rad: heading,
            sigma: 1.0 / (y_n * y_n),
            horizontal_length_px: l.horizontal_length(),
            rms_px: l.rms_px,
            pixels: l.moments.n as usize,
            roll_gain,
            used: false,
        });
    }
}

/// Weighted median of `(value, weight)` pairs.
fn weighted_median(items: &mut [(f64, f64)]) -> Option<f64> {
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = items.iter().map(|x| x.1).sum();
    let mut acc = 0.0;
    for &(v, w) in items.iter() {
        acc += w;
        if acc >= 0.5 * total {
            return Some(v);
        }
    }
    None
}

/// Judge the edges (mark the ones used) and compute the frame's heading, variance, figure of merit
/// and wall distances. `None` when fewer than `min_edges` edges agree. `polarity[i]` is
/// [`bands::darker_below`] of `edges[i]` (it pairs the two boundaries of a dark nosing band).
pub fn judge(
    edges: &mut [StairEdge],
    polarity: &[Option<bool>],
    camera: &CameraModel,
    params: &VisionParams,
) -> Option<EdgeVerdict> {
    let merit = |e: &StairEdge| e.horizontal_length_px / e.sigma;
    let mut items: Vec<(f64, f64)> = edges.iter().map(|e| (e.heading_rad, merit(e))).collect();
    let median = weighted_median(&mut items)?;
    let tol = params.heading_consensus_deg.to_radians();
    let plane = if params.fit_plane_roll {
        let fit = RollFit {
            min_gain_spread: params.roll_fit_min_gain_spread,
            max_roll_rad: params.max_plane_roll_deg.to_radians(),
        };
        consensus_with_roll(edges, median, tol, &fit, merit)
    } else {
        for e in edges.iter_mut() {
            e.used = (e.heading_rad - median).abs() <= tol;
        }
        None
    };
    let (mut sw, mut swh, mut sum_lh, mut sum_sigma, mut used) = (0.0, 0.0, 0.0, 0.0, 0);
    for e in edges.iter_mut().filter(|e| e.used) {
        // The exact heading in the fitted plane (the fit is linear in the roll).
        if let Some(p) = plane
            && let Some(m) = camera.edge_direction(e.slope, e.v_at_centre, &p.normal())
        {
            e.heading_rad = m.x.atan2(m.y);
        }
        let w = merit(e);
        sw += w;
        swh += w * e.heading_rad;
        sum_lh += e.horizontal_length_px;
        sum_sigma += e.sigma;
        used += 1;
    }
    if used < params.min_edges || sw <= 0.0 {
        return None;
    }
    let heading = swh / sw;
    let g = sum_lh / sum_sigma;
    let (lo, hi) = (
        params.heading_sigma_floor_deg.to_radians(),
        params.heading_sigma_max_deg.to_radians(),
    );
    let variance = (params.variance_per_merit / g).clamp(lo * lo, hi * hi);
    let plane_used = plane.unwrap_or_default();
    let (d_left_m, d_right_m) = wall_distances(edges, polarity, heading, camera, &plane_used, params);
    Some(EdgeVerdict {
        heading_rad: heading,
        heading_variance_rad2: variance,
        merit: g,
        d_left_m,
        d_right_m,
        plane_roll_rad: plane.map(|p| p.roll_rad),
    })
}

/// Mark the edges that agree with one (heading, roll) line and return the nosings' plane of the
/// last fit (`None` when no fit could separate roll from heading: then the consensus is the
/// paper's, about the median with zero roll).
fn consensus_with_roll(
    edges: &mut [StairEdge],
    median: f64,
    tol: f64,
    fit: &RollFit,
    merit: impl Fn(&StairEdge) -> f64,
) -> Option<NosingPlane> {
    let mark = |edges: &mut [StairEdge], (heading, roll): (f64, f64), tol: f64| {
        for e in edges.iter_mut() {
            e.used = (e.heading_rad - (heading - e.roll_gain * roll)).abs() <= tol;
        }
    };
    mark(edges, (median, 0.0), FIRST_ROUND_WIDENING * tol);
    let mut line = None;
    for _ in 1..CONSENSUS_ROUNDS {
        match fit_heading_and_roll(edges, &merit, fit) {
            Some(l) => {
                line = Some(l);
                mark(edges, l, tol);
            }
            None => break,
        }
    }
    match line {
        Some((_, roll_rad)) => Some(NosingPlane { roll_rad }),
        None => {
            mark(edges, (median, 0.0), tol);
            None
        }
    }
}

/// Distances of the left and right walls from the used edges' unclipped end points (a dark band's
/// two boundaries counted once, at the band's contacts: [`bands::wall_contacts`]).
///
/// Where a step meets a wall, its end point's lateral position (along the flight's left
/// direction, on the body plane) is the wall's distance, the same for every step; an edge broken
/// off early by a shadow ends somewhere inside instead, each at a different place, and no stair
/// edge extends beyond the wall. So the wall is the outermost lateral position shared by at least
/// `min_wall_contacts` end points (within `wall_cluster_m`), and closer than
/// `min_wall_distance_m` (inside the robot's own width) it cannot be a wall.
///
/// When the wall itself is out of view (the robot near the other wall, or turned away), the
/// unclipped end points are all edges broken off inside, and several of them can agree by chance;
/// but then edges clipped by the image border reach further out than that "wall". So a wall is
/// reported only if no used edge, clipped or not, reaches beyond it by more than twice the
/// cluster width (found on the simulator's frames: without this check a chance cluster of broken
/// edges was taken for the far wall in about one frame in six).
fn wall_distances(
    edges: &[StairEdge],
    polarity: &[Option<bool>],
    heading: f64,
    camera: &CameraModel,
    plane: &NosingPlane,
    params: &VisionParams,
) -> (Option<f64>, Option<f64>) {
    let m = params.border_margin_px;
    let inside = |p: [f64; 2]| {
        p[0] >= m
            && p[0] <= camera.width as f64 - 1.0 - m
            && p[1] >= m
            && p[1] <= camera.height as f64 - 1.0 - m
    };
    // The flight's left direction in the body frame (the edges'), on the nosings' plane.
    let left = plane.edge_direction(heading);
    let normal = plane.normal();
    let lateral = |p: [f64; 2]| camera.to_plane(p[0], p[1], &normal).map(|b| b.dot(&left));
    let mut lefts: Vec<f64> = Vec::new();
    let mut rights: Vec<f64> = Vec::new();
    // How far out any used edge reaches on each side, clipped end points included.
    let (mut reach_left, mut reach_right) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for e in edges.iter().filter(|e| e.used) {
        for p in [e.start, e.end] {
            if let Some(d) = lateral(p) {
                reach_left = reach_left.max(d);
                reach_right = reach_right.max(-d);
            }
        }
    }
    let contacts = bands::wall_contacts(
        edges,
        polarity,
        camera,
        params.band_max_gap_px,
        params.duplicate_angle_deg.to_radians(),
    );
    for (start, end) in contacts {
        if let Some(start) = start
            && let Some(d) = lateral(start)
            && inside(start)
            && d > 0.0
        {
            lefts.push(d);
        }
        if let Some(end) = end
            && let Some(d) = lateral(end)
            && inside(end)
            && d < 0.0
        {
            rights.push(-d);
        }
    }
    lefts.retain(|&d| d >= params.min_wall_distance_m);
    rights.retain(|&d| d >= params.min_wall_distance_m);
    let tol = params.wall_cluster_m;
    let wall = |v: &[f64], reach: f64| {
        outermost_shared(v, tol, params.min_wall_contacts).filter(|&w| reach <= w + 2.0 * tol)
    };
    (wall(&lefts, reach_left), wall(&rights, reach_right))
}

/// The mean of the outermost group of at least `min_support` values within `tol` of one of them.
fn outermost_shared(values: &[f64], tol: f64, min_support: usize) -> Option<f64> {
    let group = |c: f64| values.iter().copied().filter(move |&x| (x - c).abs() <= tol);
    let centre = values
        .iter()
        .copied()
        .filter(|&c| group(c).count() >= min_support)
        .max_by(f64::total_cmp)?;
    let n = group(centre).count();
    Some(group(centre).sum::<f64>() / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_is_the_outermost_place_where_end_points_agree() {
        // Three contacts at 0.65 m, broken edges ending inside at 0.2 .. 0.5 m (two of them
        // together at 0.33 m), one lone outlier outside.
        let v = [0.2, 0.651, 0.33, 0.648, 0.5, 0.652, 0.331, 0.9];
        let d = outermost_shared(&v, 0.03, 2).unwrap();
        assert!((d - 0.65).abs() < 0.002, "{d}");
        assert!(outermost_shared(&[0.2, 0.5], 0.03, 2).is_none());
        assert!(outermost_shared(&[], 0.03, 1).is_none());
    }

    fn shipped() -> (CameraModel, VisionParams) {
        let dir = stair_config::ConfigDir::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
        let robot: stair_config::robot::RobotModel = dir.load("robot.toml").unwrap();
        let p: crate::PerceptionParams = dir.load(crate::PerceptionParams::FILE).unwrap();
        (CameraModel::from_robot(&robot.sensors.camera), p.vision)
    }

    /// A used stair edge between two body-plane points (x forward, y left, from the robot's centre).
    fn edge(camera: &CameraModel, left: [f64; 2], right: [f64; 2]) -> StairEdge {
        let a = camera.project([left[0], left[1], 0.0]).unwrap();
        let b = camera.project([right[0], right[1], 0.0]).unwrap();
        StairEdge {
            start: [a.0, a.1],
            end: [b.0, b.1],
            slope: (b.1 - a.1) / (b.0 - a.0),
            v_at_centre: a.1,
            heading_rad: 0.0,
            sigma: 1.0,
            horizontal_length_px: b.0 - a.0,
            rms_px: 0.1,
            pixels: 100,
            roll_gain: 0.0,
            used: true,
        }
    }

    #[test]
    fn a_chance_cluster_of_broken_edges_is_not_a_wall_when_other_edges_reach_beyond_it() {
        let (cam, p) = shipped();
        let tol = p.wall_cluster_m;
        let walls = |edges: &[StairEdge]| {
            let polarity = vec![None; edges.len()];
            wall_distances(edges, &polarity, 0.0, &cam, &NosingPlane::default(), &p)
        };
        // Edges at 1.0 .. 1.6 m ahead, all ending on the right at a wall 0.6 m away, and broken
        // off on the left at 0.3 m (within the cluster width of one another).
        let mut edges: Vec<StairEdge> = (0..4)
            .map(|k| {
                let x = 1.0 + 0.2 * k as f64;
                edge(&cam, [x, 0.3 + 0.2 * tol * k as f64 / 4.0], [x, -0.6])
            })
            .collect();
        let (l, r) = walls(&edges);
        assert!((r.unwrap() - 0.6).abs() < 1e-6, "{r:?}");
        assert!(
            (l.unwrap() - 0.3).abs() < tol,
            "without other evidence the cluster is the wall"
        );
        // A farther edge runs out of the image on the left, far beyond 0.3 m: the left wall is
        // out of view, and the broken ends are not it.
        let (u_border, v) = (0.0, edges[3].start[1] - 15.0);
        let (x, y) = cam.to_body_plane(u_border + 1.0, v).unwrap();
        assert!(y > 0.3 + 2.0 * tol, "the clipped edge reaches {y} m");
        let mut clipped = edge(&cam, [x, y], [x, -0.6]);
        clipped.start = [u_border + 1.0, v];
        edges.push(clipped);
        let (l, r) = walls(&edges);
        assert_eq!(l, None, "no left wall in view");
        assert!(
            (r.unwrap() - 0.6).abs() < 1e-6,
            "the right wall is unaffected: {r:?}"
        );
    }
}
