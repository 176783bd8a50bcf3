//! The filters of paper section 3 that thin out what the low threshold lets through: straight
//! line (the re-fitted edge must still be a line), length (horizontal length L_h), and parallel and
//! close (of two nearly parallel edges a few pixels apart, typically the two sides of a nosing's
//! highlight or a shadow line along it, only the longer is kept, so one physical edge is not
//! counted twice in the figure of merit).

use super::line::EdgeLine;

/// Thresholds of the filters.
#[derive(Debug, Clone, Copy)]
pub struct FilterRules {
    pub max_rms_px: f64,
    pub max_edge_angle_rad: f64,
    pub min_length_px: f64,
    pub duplicate_distance_px: f64,
    pub duplicate_angle_rad: f64,
}

/// How many edges each filter removed (for diagnostics).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct FilterCounts {
    pub not_straight: usize,
    pub too_steep: usize,
    pub too_short: usize,
    pub duplicate: usize,
}

/// Apply the filters to `edges` in place (the survivors stay, longest first).
pub fn apply(edges: &mut Vec<EdgeLine>, rules: &FilterRules) -> FilterCounts {
    let mut counts = FilterCounts::default();
    edges.retain(|e| {
        if e.rms_px > rules.max_rms_px {
            counts.not_straight += 1;
            false
        } else if e.angle().abs() > rules.max_edge_angle_rad {
            counts.too_steep += 1;
            false
        } else if e.horizontal_length() < rules.min_length_px {
            counts.too_short += 1;
            false
        } else {
            true
        }
    });
    edges.sort_by(|a, b| b.horizontal_length().total_cmp(&a.horizontal_length()));
    let mut kept = 0;
    for i in 0..edges.len() {
        let e = edges[i];
        let duplicate = edges[..kept].iter().any(|longer| is_duplicate(&e, longer, rules));
        if duplicate {
            counts.duplicate += 1;
        } else {
            edges[kept] = e;
            kept += 1;
        }
    }
    edges.truncate(kept);
    counts
}

fn is_duplicate(e: &EdgeLine, longer: &EdgeLine, rules: &FilterRules) -> bool {
    let turn = (e.dir.0 * longer.dir.1 - e.dir.1 * longer.dir.0).abs().asin();
    if turn > rules.duplicate_angle_rad {
        return false;
    }
    let mid = e.point(0.5 * (e.t_min + e.t_max));
    if longer.offset_of(mid).abs() > rules.duplicate_distance_px {
        return false;
    }
    let overlap = e.right().0.min(longer.right().0) - e.left().0.max(longer.left().0);
    overlap >= 0.5 * e.horizontal_length()
}

#[cfg(test)]
mod tests {
    use super::super::chains::Moments;
    use super::*;

    fn edge(u0: f64, u1: f64, v0: f64, slope: f64, jitter: f64) -> EdgeLine {
        let mut m = Moments::default();
        let mut u = u0;
        let mut k = 0;
        while u <= u1 {
            m.add_point(
                u,
                v0 + slope * (u - u0) + if k % 2 == 0 { jitter } else { -jitter },
            );
            u += 1.0;
            k += 1;
        }
        EdgeLine::fit(m, [(u0, v0), (u1, v0 + slope * (u1 - u0))]).unwrap()
    }

    #[test]
    fn each_filter_removes_what_it_should() {
        let rules = FilterRules {
            max_rms_px: 1.0,
            max_edge_angle_rad: 45f64.to_radians(),
            min_length_px: 40.0,
            duplicate_distance_px: 3.0,
            duplicate_angle_rad: 3f64.to_radians(),
        };
        let mut edges = vec![
            edge(0.0, 200.0, 100.0, 0.05, 0.2),  // kept
            edge(20.0, 150.0, 102.0, 0.05, 0.2), // 2 px below the first: duplicate
            edge(0.0, 200.0, 150.0, 0.05, 3.0),  // ragged: not straight
            edge(0.0, 30.0, 200.0, 0.0, 0.2),    // too short
            edge(0.0, 100.0, 250.0, 1.5, 0.2),   // too steep
            edge(0.0, 200.0, 300.0, -0.1, 0.2),  // kept
        ];
        let c = apply(&mut edges, &rules);
        assert_eq!(
            c,
            FilterCounts {
                not_straight: 1,
                too_steep: 1,
                too_short: 1,
                duplicate: 1
            }
        );
        assert_eq!(edges.len(), 2);
    }
}
