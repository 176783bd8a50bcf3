//! Random-sampling least-median-of-squares line fit (paper section 4, after Rousseeuw's LMedS).
//!
//! A pair of points of the window is drawn at random; the line through them is accepted when the
//! m-th smallest distance of the window's points to it is within the threshold. For a fixed line
//! that test is exactly "at least m points lie within the threshold", which is what is computed
//! here: it needs no sort and can be updated one point at a time as the window grows, which is what
//! keeps a 361-point scan well inside its time budget. The accepted line is then refined by an
//! orthogonal (total) least-squares fit of its inliers, whose residuals give the direction's variance.

use rand::Rng;

/// A line `nx * x + ny * y = c` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub nx: f64,
    pub ny: f64,
    pub c: f64,
}

impl Line {
    /// The line through two points, or `None` when they are closer than `min_separation`.
    pub fn through(a: (f64, f64), b: (f64, f64), min_separation: f64) -> Option<Self> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len.is_nan() || len <= min_separation.max(1e-12) {
            return None;
        }
        let (nx, ny) = (-dy / len, dx / len);
        Some(Self {
            nx,
            ny,
            c: nx * a.0 + ny * a.1,
        })
    }

    /// Distance of a point to the line.
    #[inline]
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        (self.nx * x + self.ny * y - self.c).abs()
    }

    /// Number of points of `xs`/`ys` within `threshold` of the line.
    pub fn count_within(&self, xs: &[f64], ys: &[f64], threshold: f64) -> usize {
        xs.iter()
            .zip(ys)
            .filter(|(x, y)| self.distance(**x, **y) <= threshold)
            .count()
    }
}

/// How many of `n` points must lie within the threshold: m = ceil(fraction * n), at least 2.
pub fn required_inliers(n: usize, fraction: f64) -> usize {
    ((fraction * n as f64).ceil() as usize).clamp(2.min(n), n)
}

/// What the sampler needs to know.
#[derive(Debug, Clone, Copy)]
pub struct SampleSpec {
    pub mth_fraction: f64,
    pub threshold: f64,
    pub tries: u32,
    pub min_pair_separation: f64,
    /// Share of the previous line's inliers a re-fitted line must keep.
    pub keep_fraction: f64,
}

/// Draw up to `spec.tries` random pairs from the window `xs`/`ys` and return the first line whose
/// m-th error is within the threshold, with its inlier count. One point of each pair comes from each
/// half of the window, so the pair spans the window and defines its direction well.
///
/// With `keep = Some(line)`, the window has grown past what `line` explains: a new line is accepted
/// only if it also keeps `spec.keep_fraction` of `line`'s inliers, i.e. it is the same wall seen
/// better, not the next wall (a window running past a corner would otherwise switch walls and lose
/// the first one).
pub fn sample_line<R: Rng + ?Sized>(
    xs: &[f64],
    ys: &[f64],
    keep: Option<&Line>,
    spec: &SampleSpec,
    rng: &mut R,
) -> Option<(Line, usize)> {
    let n = xs.len();
    if n < 2 {
        return None;
    }
    let need = required_inliers(n, spec.mth_fraction);
    let old_inliers = keep.map_or(0, |l| l.count_within(xs, ys, spec.threshold));
    let need_kept = (spec.keep_fraction * old_inliers as f64).ceil() as usize;
    let half = n / 2;
    for _ in 0..spec.tries {
        let i = rng.random_range(0..half.max(1));
        let j = rng.random_range(half.max(1)..n);
        let Some(line) = Line::through((xs[i], ys[i]), (xs[j], ys[j]), spec.min_pair_separation) else {
            continue;
        };
        let count = line.count_within(xs, ys, spec.threshold);
        if count < need {
            continue;
        }
        if let Some(old) = keep {
            let kept = xs
                .iter()
                .zip(ys)
                .filter(|(x, y)| {
                    old.distance(**x, **y) <= spec.threshold && line.distance(**x, **y) <= spec.threshold
                })
                .count();
            if kept < need_kept {
                continue;
            }
        }
        return Some((line, count));
    }
    None
}

/// Orthogonal least-squares fit of a set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TlsFit {
    /// Direction of the line, in (-pi/2, pi/2].
    pub direction_rad: f64,
    pub centroid: (f64, f64),
    /// Unit vector along the line (x component >= 0 for directions in (-pi/2, pi/2)).
    pub along: (f64, f64),
    /// Residual variance of the perpendicular distances (divided by n - 2), m^2.
    pub residual_var: f64,
    /// Sum of squared along-line deviations from the centroid, m^2.
    pub spread: f64,
    /// Extreme along-line coordinates of the points relative to the centroid.
    pub t_min: f64,
    pub t_max: f64,
    pub n: usize,
}

impl TlsFit {
    /// Fit the points selected by `keep` (indices into `xs`/`ys`). `None` below two points or for a
    /// degenerate (all coincident) set.
    pub fn fit(xs: &[f64], ys: &[f64], keep: &[usize]) -> Option<Self> {
        let n = keep.len();
        if n < 2 {
            return None;
        }
        let (mut mx, mut my) = (0.0, 0.0);
        for &k in keep {
            mx += xs[k];
            my += ys[k];
        }
        mx /= n as f64;
        my /= n as f64;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &k in keep {
            let (dx, dy) = (xs[k] - mx, ys[k] - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        if sxx + syy <= 1e-18 {
            return None;
        }
        // Principal axis of the scatter matrix: direction = atan2(2 sxy, sxx - syy) / 2.
        let direction = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let (s, c) = direction.sin_cos();
        let (mut ss_perp, mut ss_along, mut t_min, mut t_max) = (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        for &k in keep {
            let (dx, dy) = (xs[k] - mx, ys[k] - my);
            let t = c * dx + s * dy;
            let d = -s * dx + c * dy;
            ss_perp += d * d;
            ss_along += t * t;
            t_min = t_min.min(t);
            t_max = t_max.max(t);
        }
        let dof = (n as f64 - 2.0).max(1.0);
        Some(Self {
            direction_rad: direction,
            centroid: (mx, my),
            along: (c, s),
            residual_var: ss_perp / dof,
            spread: ss_along,
            t_min,
            t_max,
            n,
        })
    }

    /// Variance of the fitted direction: sigma_perp^2 / sum(t^2) (the slope variance of a
    /// regression along the line).
    pub fn direction_var(&self) -> f64 {
        if self.spread > 0.0 {
            self.residual_var / self.spread
        } else {
            f64::INFINITY
        }
    }

    pub fn length(&self) -> f64 {
        self.t_max - self.t_min
    }

    pub fn as_line(&self) -> Line {
        let (nx, ny) = (-self.along.1, self.along.0);
        Line {
            nx,
            ny,
            c: nx * self.centroid.0 + ny * self.centroid.1,
        }
    }

    /// The segment's end points (the extreme inliers projected onto the line).
    pub fn end_points(&self) -> [(f64, f64); 2] {
        let p = |t: f64| {
            (
                self.centroid.0 + t * self.along.0,
                self.centroid.1 + t * self.along.1,
            )
        };
        [p(self.t_min), p(self.t_max)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn wall(n: usize, outliers: usize) -> (Vec<f64>, Vec<f64>) {
        // A wall y = 0.5 + 0.1 x, with every few points replaced by clutter 0.3 m in front.
        let (mut xs, mut ys) = (vec![], vec![]);
        for i in 0..n {
            let x = i as f64 * 0.02;
            let clutter = i % (n / outliers.max(1)).max(1) == 0 && outliers > 0;
            xs.push(x);
            ys.push(
                0.5 + 0.1 * x - if clutter { 0.3 } else { 0.0 } + if i % 2 == 0 { 0.002 } else { -0.002 },
            );
        }
        (xs, ys)
    }

    #[test]
    fn required_inliers_is_ceil_of_fraction() {
        assert_eq!(required_inliers(10, 0.5), 5);
        assert_eq!(required_inliers(11, 0.5), 6);
        assert_eq!(required_inliers(3, 0.1), 2);
        assert_eq!(required_inliers(4, 1.0), 4);
    }

    #[test]
    fn sampler_finds_a_wall_despite_clutter() {
        let (xs, ys) = wall(60, 10);
        let spec = SampleSpec {
            mth_fraction: 0.5,
            threshold: 0.01,
            tries: 30,
            min_pair_separation: 0.05,
            keep_fraction: 0.9,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (line, count) = sample_line(&xs, &ys, None, &spec, &mut rng).expect("a line fits");
        assert!(count >= 45, "{count}");
        let keep: Vec<usize> = (0..xs.len())
            .filter(|&k| line.distance(xs[k], ys[k]) <= 0.01)
            .collect();
        let fit = TlsFit::fit(&xs, &ys, &keep).unwrap();
        assert!(
            (fit.direction_rad - 0.1f64.atan()).abs() < 0.01,
            "{}",
            fit.direction_rad
        );
        assert!(fit.direction_var().sqrt() < 0.01);
    }

    #[test]
    fn sampler_refuses_a_corner() {
        // Two perpendicular walls of equal size: no line holds 80 % of the points.
        let (mut xs, mut ys) = (vec![], vec![]);
        for i in 0..30 {
            xs.push(i as f64 * 0.02);
            ys.push(1.0);
        }
        for i in 0..30 {
            xs.push(0.6);
            ys.push(1.0 - i as f64 * 0.02);
        }
        let spec = SampleSpec {
            mth_fraction: 0.8,
            threshold: 0.01,
            tries: 50,
            min_pair_separation: 0.05,
            keep_fraction: 0.9,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        assert!(sample_line(&xs, &ys, None, &spec, &mut rng).is_none());
    }

    #[test]
    fn tls_fit_of_coincident_points_is_none() {
        assert!(TlsFit::fit(&[1.0, 1.0], &[2.0, 2.0], &[0, 1]).is_none());
        assert!(TlsFit::fit(&[1.0], &[2.0], &[0]).is_none());
    }
}
