//! Linking of small collinear edges close to one another (paper section 3): the low threshold
//! breaks a stair edge wherever its contrast dips (a scuff, a shadow); pieces that continue each
//! other's line across a short gap are joined and re-fitted as one edge.

use super::chains::{Moments, Piece};
use super::line::EdgeLine;

/// How close two pieces must be to be linked.
#[derive(Debug, Clone, Copy)]
pub struct LinkRules {
    pub max_gap_px: f64,
    pub max_offset_px: f64,
    pub max_angle_rad: f64,
    /// Pieces steeper than this are not stair edges and are dropped before linking.
    pub max_edge_angle_rad: f64,
}

/// Reusable buffers of the linker.
#[derive(Debug, Clone, Default)]
pub struct Linker {
    lines: Vec<(EdgeLine, usize)>,
    parent: Vec<usize>,
    groups: Vec<Vec<usize>>,
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl Linker {
    /// Fit every piece, link collinear neighbours and append the linked edges to `out`.
    pub fn link(&mut self, pieces: &[Piece], rules: &LinkRules, out: &mut Vec<EdgeLine>) {
        self.lines.clear();
        self.lines.extend(pieces.iter().enumerate().filter_map(|(i, p)| {
            let line = EdgeLine::fit(p.moments, [p.a, p.b])?;
            (line.angle().abs() <= rules.max_edge_angle_rad).then_some((line, i))
        }));
        self.lines.sort_by(|a, b| a.0.left().0.total_cmp(&b.0.left().0));
        let n = self.lines.len();
        self.parent.clear();
        self.parent.extend(0..n);
        for i in 0..n {
            let a = self.lines[i].0;
            let a_right = a.right();
            for j in i + 1..n {
                let b = self.lines[j].0;
                let b_left = b.left();
                if b_left.0 > a_right.0 + rules.max_gap_px {
                    break;
                }
                let gap = (b_left.0 - a_right.0) * a.dir.0 + (b_left.1 - a_right.1) * a.dir.1;
                let turn = (a.dir.0 * b.dir.1 - a.dir.1 * b.dir.0).abs().asin();
                if gap < -rules.max_offset_px
                    || gap > rules.max_gap_px
                    || turn > rules.max_angle_rad
                    || a.offset_of(b_left).abs() > rules.max_offset_px
                    || a.offset_of(b.right()).abs() > rules.max_offset_px + turn.tan() * gap.abs()
                    || b.offset_of(a_right).abs() > rules.max_offset_px
                {
                    continue;
                }
                let (ri, rj) = (find(&mut self.parent, i), find(&mut self.parent, j));
                if ri != rj {
                    self.parent[rj] = ri;
                }
            }
        }
        for g in &mut self.groups {
            g.clear();
        }
        self.groups.resize_with(n, Vec::new);
        for i in 0..n {
            let r = find(&mut self.parent, i);
            self.groups[r].push(i);
        }
        for group in self.groups.iter().filter(|g| !g.is_empty()) {
            if group.len() == 1 {
                out.push(self.lines[group[0]].0);
                continue;
            }
            let mut m = Moments::default();
            for &k in group {
                m.merge(&self.lines[k].0.moments);
            }
            let ends = group
                .iter()
                .flat_map(|&k| [self.lines[k].0.left(), self.lines[k].0.right()]);
            if let Some(line) = EdgeLine::fit(m, ends) {
                out.push(line);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn piece(u0: f64, u1: f64, v0: f64, slope: f64) -> Piece {
        let mut m = Moments::default();
        let mut u = u0;
        while u <= u1 {
            m.add_point(u, v0 + slope * (u - u0));
            u += 1.0;
        }
        Piece {
            moments: m,
            a: (u0, v0),
            b: (u1, v0 + slope * (u1 - u0)),
        }
    }

    fn rules() -> LinkRules {
        LinkRules {
            max_gap_px: 20.0,
            max_offset_px: 2.0,
            max_angle_rad: 3f64.to_radians(),
            max_edge_angle_rad: 50f64.to_radians(),
        }
    }

    #[test]
    fn collinear_pieces_across_a_gap_are_linked_and_others_are_not() {
        let pieces = [
            piece(10.0, 60.0, 100.0, 0.1),
            piece(75.0, 140.0, 106.5, 0.1), // continues the first after a 15 px gap
            piece(160.0, 200.0, 100.0, 0.1), // 20 px gap and 15 px off the line
            piece(10.0, 60.0, 200.0, 0.0),
            piece(100.0, 110.0, 100.0, 3.0), // too steep for a stair edge
        ];
        let mut out = vec![];
        Linker::default().link(&pieces, &rules(), &mut out);
        assert_eq!(out.len(), 3, "{out:?}");
        let long = out
            .iter()
            .find(|l| l.horizontal_length() > 100.0)
            .expect("linked edge");
        assert!((long.left().0 - 10.0).abs() < 0.5 && (long.right().0 - 140.0).abs() < 0.5);
        assert!((long.slope().unwrap() - 0.1).abs() < 1e-3);
    }
}
