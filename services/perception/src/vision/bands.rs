//! Dark nosing bands: where a stair edge meets a wall when its own end fades against a dark wall.
//!
//! Many nosings carry a dark strip (an anti-slip band, or the shadow under the nosing), so one
//! step shows two close parallel edges of opposite polarity: the band's upper boundary, darker
//! below (the nosing itself, occluding the riser behind it: on the body plane the back-projection
//! assumes), and its lower boundary, darker above (a couple of centimetres down the riser face).
//! Back-projected onto the body plane, the lower boundary's wall contacts come out short in
//! proportion to its depth below the plane (2 cm under a camera 20 cm up: about 8 %).
//!
//! Where the wall is as dark as the band, the upper boundary fades out before the wall (band and
//! wall differ by a few grey levels), while the lower one, against the brighter riser, runs to the
//! wall. Both meet the wall on the same corner line, which is vertical in the body and so nearly
//! vertical in the image over the band's few pixels. So a band's contact on each side is taken at
//! the column of whichever boundary reaches further out, on the upper boundary's line: on the body
//! plane, where the wall is. (Found on the simulator's frames: against its dark left wall every
//! upper boundary stopped short, and the walls' contacts came from the lower boundaries, the left
//! one ~8 % short while the right one was exact, so d_L/d_R was off by 8 %.)

use super::StairEdge;
use super::camera::CameraModel;

/// Rows above and below an edge's line where its two sides are sampled, px.
const SIDE_OFFSET_PX: f64 = 3.0;
/// Points sampled along an edge.
const SAMPLES: usize = 9;

/// Which side of the edge is darker: `Some(true)` when the pixels below its line are darker than
/// those above, `None` when the samples do not say (edge too close to the border, no difference).
pub fn darker_below(pixels: &[u8], camera: &CameraModel, e: &StairEdge) -> Option<bool> {
    let (w, h) = (camera.width as f64, camera.height as f64);
    let at = |u: f64, v: f64| -> Option<i64> {
        let (ur, vr) = (u.round(), v.round());
        (ur >= 0.0 && vr >= 0.0 && ur < w && vr < h)
            .then(|| pixels[vr as usize * camera.width + ur as usize] as i64)
    };
    let (mut above, mut below, mut n) = (0i64, 0i64, 0usize);
    for k in 0..SAMPLES {
        let s = (k as f64 + 0.5) / SAMPLES as f64;
        let u = e.start[0] + s * (e.end[0] - e.start[0]);
        let v = e.start[1] + s * (e.end[1] - e.start[1]);
        if let (Some(a), Some(b)) = (at(u, v - SIDE_OFFSET_PX), at(u, v + SIDE_OFFSET_PX)) {
            above += a;
            below += b;
            n += 1;
        }
    }
    (n > 0 && above != below).then_some(below < above)
}

/// An edge's left and right wall contacts, image pixels (`None`: no contact on that side).
pub type Contacts = (Option<[f64; 2]>, Option<[f64; 2]>);

/// The row of an edge's line at column `u`.
fn v_on(e: &StairEdge, cx: f64, u: f64) -> f64 {
    e.v_at_centre + e.slope * (u - cx)
}

/// Each used edge's wall contacts (none for unused edges): its own end points, except for a dark
/// band's two boundaries on a side where the lower one reaches further out: there the band has
/// one contact, the lower one's column on the upper one's line (see the module's doc), given to
/// the upper boundary. Elsewhere both keep their own (the lower one's back-project a little inside
/// the wall, so they never make the outermost cluster the wall is taken from when the upper ones
/// are there). `polarity[i]` is [`darker_below`] of `edges[i]`.
pub fn wall_contacts(
    edges: &[StairEdge],
    polarity: &[Option<bool>],
    camera: &CameraModel,
    max_gap_px: f64,
    max_angle_rad: f64,
) -> Vec<Contacts> {
    let mut contacts: Vec<Contacts> = edges
        .iter()
        .map(|e| {
            if e.used {
                (Some(e.start), Some(e.end))
            } else {
                (None, None)
            }
        })
        .collect();
    // Candidate (gap, upper, lower) pairs: upper darker below, lower darker above, parallel, the
    // lower one below the upper within the gap where they overlap.
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, up) in edges.iter().enumerate() {
        if !up.used || polarity[i] != Some(true) {
            continue;
        }
        for (j, low) in edges.iter().enumerate() {
            if !low.used || polarity[j] != Some(false) {
                continue;
            }
            if (up.slope.atan() - low.slope.atan()).abs() > max_angle_rad {
                continue;
            }
            let (a, b) = (up.start[0].max(low.start[0]), up.end[0].min(low.end[0]));
            if b <= a {
                continue;
            }
            let mid = 0.5 * (a + b);
            let gap = v_on(low, camera.cx, mid) - v_on(up, camera.cx, mid);
            if gap > 0.0 && gap <= max_gap_px {
                pairs.push((gap, i, j));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut taken = vec![false; edges.len()];
    for (_, i, j) in pairs {
        if taken[i] || taken[j] {
            continue;
        }
        taken[i] = true;
        taken[j] = true;
        let (up, low) = (&edges[i], &edges[j]);
        let lift = |u: f64| [u, v_on(up, camera.cx, u)];
        let (mut up_ends, mut low_ends) = ((Some(up.start), Some(up.end)), (Some(low.start), Some(low.end)));
        if low.start[0] < up.start[0] {
            up_ends.0 = Some(lift(low.start[0]));
            low_ends.0 = None;
        }
        if low.end[0] > up.end[0] {
            up_ends.1 = Some(lift(low.end[0]));
            low_ends.1 = None;
        }
        contacts[i] = up_ends;
        contacts[j] = low_ends;
    }
    contacts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            focal_px: 500.0,
            cx: 319.5,
            cy: 239.5,
            pitch_down_rad: 15f64.to_radians(),
            height_m: 0.2,
            forward_m: 0.25,
        }
    }

    fn edge(u0: f64, u1: f64, v: f64) -> StairEdge {
        StairEdge {
            start: [u0, v],
            end: [u1, v],
            slope: 0.0,
            v_at_centre: v,
            heading_rad: 0.0,
            sigma: 1.0,
            horizontal_length_px: u1 - u0,
            rms_px: 0.1,
            pixels: 100,
            roll_gain: 0.0,
            used: true,
        }
    }

    #[test]
    fn the_side_that_is_darker_is_found() {
        let cam = camera();
        // Rows 0..200 bright, 200..208 a dark band, below bright again.
        let img: Vec<u8> = (0..640 * 480)
            .map(|i| if (200..208).contains(&(i / 640)) { 40 } else { 120 })
            .collect();
        assert_eq!(darker_below(&img, &cam, &edge(10.0, 600.0, 199.5)), Some(true));
        assert_eq!(darker_below(&img, &cam, &edge(10.0, 600.0, 207.5)), Some(false));
        assert_eq!(darker_below(&img, &cam, &edge(10.0, 600.0, 100.0)), None);
    }

    #[test]
    fn a_band_meets_the_wall_where_its_longer_boundary_ends_on_the_upper_line() {
        let cam = camera();
        // The upper boundary fades 60 px before the left wall; the lower one reaches it. On the
        // right both reach the wall. A third edge far below is not part of the band.
        let edges = [
            edge(80.0, 600.0, 190.0),
            edge(20.0, 601.0, 198.0),
            edge(30.0, 500.0, 300.0),
        ];
        let polarity = [Some(true), Some(false), Some(true)];
        let c = wall_contacts(&edges, &polarity, &cam, 12.0, 3f64.to_radians());
        let own = |e: &StairEdge| (Some(e.start), Some(e.end));
        assert_eq!(
            c[0],
            (Some([20.0, 190.0]), Some([601.0, 190.0])),
            "on the upper line, at the lower one's columns"
        );
        assert_eq!(c[1], (None, None), "the band's contacts are given once");
        assert_eq!(c[2], own(&edges[2]));
        // Where the upper boundary reaches as far, both keep their own contact.
        let near = [edge(20.0, 600.0, 190.0), edge(20.0, 590.0, 198.0)];
        let c = wall_contacts(&near, &polarity[..2], &cam, 12.0, 3f64.to_radians());
        assert_eq!(c[0], own(&near[0]));
        assert_eq!(c[1], own(&near[1]));
        // Same polarity on both, or too far apart: no band.
        let c = wall_contacts(&edges, &[Some(true); 3], &cam, 12.0, 3f64.to_radians());
        assert_eq!(c[1], own(&edges[1]));
        let c = wall_contacts(&edges, &polarity, &cam, 5.0, 3f64.to_radians());
        assert_eq!(c[0], own(&edges[0]));
    }
}
