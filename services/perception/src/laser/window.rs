//! The sliding window of paper section 4: a window over the scan's points (in beam order) is grown
//! while a line fits it; when the fit fails, the segment found so far is recorded and a fresh window
//! starts just past its last inlier.

use rand::Rng;

use super::lmeds::{Line, SampleSpec, TlsFit, required_inliers, sample_line};
use super::points::ScanPoints;
use crate::laser::LaserParams;

/// A line segment found in one scan, before it is interpreted as a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawSegment {
    pub fit: TlsFit,
    /// First and last beam index of the segment's inliers.
    pub first_beam: u32,
    pub last_beam: u32,
}

/// Reusable buffers, so that a scan allocates nothing once warmed up.
#[derive(Debug, Default, Clone)]
pub struct WindowScratch {
    inliers: Vec<usize>,
}

/// Run the sliding window over `pts` and append every accepted segment to `out`.
pub fn find_segments<R: Rng + ?Sized>(
    pts: &ScanPoints,
    params: &LaserParams,
    rng: &mut R,
    scratch: &mut WindowScratch,
    out: &mut Vec<RawSegment>,
) {
    let (xs, ys) = (&pts.xs[..], &pts.ys[..]);
    let n = xs.len();
    let w0 = params.window_min_points;
    let grow = params.window_grow_points.max(1);
    let spec = SampleSpec {
        mth_fraction: params.mth_error_fraction,
        threshold: params.fit_threshold_m,
        tries: params.fit_tries,
        min_pair_separation: params.min_pair_separation_m,
        keep_fraction: params.refit_keep_fraction,
    };
    let mut start = 0;
    while start + w0 <= n {
        let mut end = start + w0;
        let Some((mut line, mut count)) = sample_line(&xs[start..end], &ys[start..end], None, &spec, rng)
        else {
            start += 1;
            continue;
        };
        while end < n {
            let new_end = (end + grow).min(n);
            let need = required_inliers(new_end - start, spec.mth_fraction);
            let grown = count + line.count_within(&xs[end..new_end], &ys[end..new_end], spec.threshold);
            if grown >= need {
                count = grown;
                end = new_end;
                continue;
            }
            // The current line no longer explains the window: look for another one that does.
            match sample_line(&xs[start..new_end], &ys[start..new_end], Some(&line), &spec, rng) {
                Some((l, c)) => {
                    line = l;
                    count = c;
                    end = new_end;
                }
                None => break,
            }
        }
        let next = record(pts, (start, end), line, params, scratch, out).map_or(start + 1, |last| last + 1);
        start = next.max(start + 1);
    }
}

/// Refine the window's line on its inliers, then cut the inliers into contiguous runs (a line
/// through a box corner and a far wall can hold half a window's points: its inliers come in
/// separate runs, and each run is a segment of its own, fitted alone). Appends the runs that make
/// segments and returns the index of the last inlier (the next window starts after it), or `None`
/// when the window has no usable inliers.
fn record(
    pts: &ScanPoints,
    window: (usize, usize),
    line: Line,
    params: &LaserParams,
    scratch: &mut WindowScratch,
    out: &mut Vec<RawSegment>,
) -> Option<usize> {
    let (xs, ys) = (&pts.xs[..], &pts.ys[..]);
    let (start, end) = window;
    let thr = params.fit_threshold_m;
    let select = |line: &Line, into: &mut Vec<usize>| {
        into.clear();
        into.extend((start..end).filter(|&k| line.distance(xs[k], ys[k]) <= thr));
    };
    select(&line, &mut scratch.inliers);
    let first_fit = TlsFit::fit(xs, ys, &scratch.inliers)?;
    // One refinement round: the sampled pair's line is only as good as its two points.
    select(&first_fit.as_line(), &mut scratch.inliers);
    let last = *scratch.inliers.last()?;
    let max_gap2 = params.max_inlier_gap_m * params.max_inlier_gap_m;
    let mut run_start = 0;
    for i in 1..=scratch.inliers.len() {
        let split = i == scratch.inliers.len() || {
            let (a, b) = (scratch.inliers[i - 1], scratch.inliers[i]);
            let (dx, dy) = (xs[b] - xs[a], ys[b] - ys[a]);
            b - a - 1 > params.max_run_outliers || dx * dx + dy * dy > max_gap2
        };
        if split {
            let run = &scratch.inliers[run_start..i];
            if run.len() >= params.min_segment_points
                && let Some(fit) = TlsFit::fit(xs, ys, run)
                && fit.length() >= params.min_segment_length_m
            {
                out.push(RawSegment {
                    fit,
                    first_beam: pts.beams[run[0]],
                    last_beam: pts.beams[run[run.len() - 1]],
                });
            }
            run_start = i;
        }
    }
    Some(last)
}
