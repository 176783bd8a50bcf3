//! From an edge map to straight pieces: edge pixels are traced into 8-connected chains, and each
//! chain is cut (Douglas-Peucker) where it stops being straight. A piece keeps the moments of its
//! pixels, so that pieces linked later can be re-fitted exactly without revisiting pixels.

use super::edges::EDGE;

/// Sums of a set of pixels, enough for an orthogonal least-squares line fit; pieces merge by adding.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    pub n: f64,
    pub su: f64,
    pub sv: f64,
    pub suu: f64,
    pub suv: f64,
    pub svv: f64,
}

impl Moments {
    pub fn add_point(&mut self, u: f64, v: f64) {
        self.n += 1.0;
        self.su += u;
        self.sv += v;
        self.suu += u * u;
        self.suv += u * v;
        self.svv += v * v;
    }

    pub fn merge(&mut self, o: &Moments) {
        self.n += o.n;
        self.su += o.su;
        self.sv += o.sv;
        self.suu += o.suu;
        self.suv += o.suv;
        self.svv += o.svv;
    }

    /// Orthogonal least-squares line: centroid, unit direction with a non-negative u component,
    /// and RMS perpendicular residual. `None` for fewer than two pixels.
    pub fn fit(&self) -> Option<PixelLineFit> {
        if self.n < 2.0 {
            return None;
        }
        let (mu, mv) = (self.su / self.n, self.sv / self.n);
        let cuu = self.suu / self.n - mu * mu;
        let cuv = self.suv / self.n - mu * mv;
        let cvv = self.svv / self.n - mv * mv;
        let angle = 0.5 * (2.0 * cuv).atan2(cuu - cvv);
        let (s, c) = angle.sin_cos();
        // Variance across the line: the smaller eigenvalue of the covariance.
        let across = (s * s * cuu - 2.0 * s * c * cuv + c * c * cvv).max(0.0);
        let dir = if c < 0.0 { (-c, -s) } else { (c, s) };
        Some(((mu, mv), dir, across.sqrt()))
    }
}

/// Centroid, unit direction and RMS perpendicular residual of a pixel line fit.
pub type PixelLineFit = ((f64, f64), (f64, f64), f64);

/// A straight run of edge pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    pub moments: Moments,
    /// First and last pixel of the run (in chain order), (u, v).
    pub a: (f64, f64),
    pub b: (f64, f64),
}

/// Reusable buffers of the tracer.
#[derive(Debug, Clone, Default)]
pub struct ChainTracer {
    visited: Vec<bool>,
    chain: Vec<(u16, u16)>,
    back: Vec<(u16, u16)>,
    splits: Vec<(usize, usize)>,
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (1, 0),
    (-1, 0),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 1),
    (-1, -1),
    (-1, 1),
];

impl ChainTracer {
    /// Trace every chain of `map` (`width * height`, [`EDGE`] on edge pixels), cut it into straight
    /// pieces of at least `min_px` pixels and append them to `out`.
    pub fn pieces(
        &mut self,
        map: &[u8],
        width: usize,
        height: usize,
        tolerance_px: f64,
        min_px: usize,
        out: &mut Vec<Piece>,
    ) {
        self.visited.clear();
        self.visited.resize(width * height, false);
        for start in 0..map.len() {
            if map[start] != EDGE || self.visited[start] {
                continue;
            }
            self.trace(map, width, height, start);
            if self.chain.len() >= min_px {
                self.split(tolerance_px, min_px, out);
            }
        }
    }

    /// Follow the chain through `start` in both directions into `self.chain`.
    fn trace(&mut self, map: &[u8], width: usize, height: usize, start: usize) {
        let at = |i: usize| ((i % width) as u16, (i / width) as u16);
        self.chain.clear();
        self.back.clear();
        self.visited[start] = true;
        self.chain.push(at(start));
        for pass in 0..2 {
            let mut cur = start;
            loop {
                let (u, v) = ((cur % width) as isize, (cur / width) as isize);
                let next = NEIGHBOURS.iter().find_map(|&(du, dv)| {
                    let (nu, nv) = (u + du, v + dv);
                    if nu < 0 || nv < 0 || nu >= width as isize || nv >= height as isize {
                        return None;
                    }
                    let n = nv as usize * width + nu as usize;
                    (map[n] == EDGE && !self.visited[n]).then_some(n)
                });
                let Some(n) = next else { break };
                self.visited[n] = true;
                if pass == 0 {
                    self.chain.push(at(n));
                } else {
                    self.back.push(at(n));
                }
                cur = n;
            }
        }
        if !self.back.is_empty() {
            self.back.reverse();
            self.back.extend_from_slice(&self.chain);
            std::mem::swap(&mut self.chain, &mut self.back);
        }
    }

    /// Douglas-Peucker: cut the chain where it leaves the chord by more than `tolerance_px`.
    fn split(&mut self, tolerance_px: f64, min_px: usize, out: &mut Vec<Piece>) {
        let chain = &self.chain;
        self.splits.clear();
        self.splits.push((0, chain.len() - 1));
        while let Some((i, j)) = self.splits.pop() {
            let (a, b) = (chain[i], chain[j]);
            let (au, av, bu, bv) = (a.0 as f64, a.1 as f64, b.0 as f64, b.1 as f64);
            let (du, dv) = (bu - au, bv - av);
            let len = (du * du + dv * dv).sqrt().max(1e-9);
            let (mut worst, mut at) = (0.0, i);
            for (k, p) in chain.iter().enumerate().take(j).skip(i + 1) {
                let d = ((p.0 as f64 - au) * dv - (p.1 as f64 - av) * du).abs() / len;
                if d > worst {
                    worst = d;
                    at = k;
                }
            }
            if worst > tolerance_px && at > i && at < j {
                self.splits.push((at, j));
                self.splits.push((i, at));
                continue;
            }
            if j + 1 - i >= min_px {
                let mut m = Moments::default();
                for p in &chain[i..=j] {
                    m.add_point(p.0 as f64, p.1 as f64);
                }
                out.push(Piece {
                    moments: m,
                    a: (au, av),
                    b: (bu, bv),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bent_line_is_cut_at_the_bend() {
        // A chain going right 40 px then down-right at 45 deg for 30 px.
        let (w, h) = (100, 60);
        let mut map = vec![0u8; w * h];
        for u in 10..50 {
            map[10 * w + u] = EDGE;
        }
        for k in 1..30 {
            map[(10 + k) * w + 49 + k] = EDGE;
        }
        let mut t = ChainTracer::default();
        let mut pieces = vec![];
        t.pieces(&map, w, h, 1.5, 5, &mut pieces);
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        let flat = pieces
            .iter()
            .find(|p| p.moments.fit().unwrap().1.1.abs() < 0.05)
            .expect("flat piece");
        assert!(flat.moments.n >= 38.0);
    }

    #[test]
    fn moments_fit_a_sloped_line() {
        let mut m = Moments::default();
        for u in 0..50 {
            m.add_point(u as f64, 10.0 + 0.2 * u as f64);
        }
        let (_, dir, rms) = m.fit().unwrap();
        assert!((dir.1 / dir.0 - 0.2).abs() < 1e-9);
        assert!(rms < 1e-6);
    }
}
