//! The estimator against the simulator's truth in a realtime climb (`summary.json` `estimator`):
//! the RMS of its body-plane heading, pitch and roll errors over the ascent, as `stair_eval`
//! reports them for the fast mode (issue 14 asks for pitch and roll beside the heading).
//!
//! What is compared with what. Each published estimate is placed on the simulator's clock by its
//! origin time (the gyro sample it was computed from, `watch`) and compared with the truth
//! interpolated to that instant (truth comes every few milliseconds; a pair further apart than
//! [`MAX_TRUTH_GAP_S`] is not interpolated across). The heading the estimator publishes is the
//! one in the body plane; the truth's is the support-plane yaw θ, whose body-plane heading is
//! `atan2(sin θ, cos θ cos roll)` (stair_eval `accuracy`, exact for its rotation sequence, with
//! the truth's roll). The ascent is taken from the simulator's phases: from the foot of the first
//! riser (`progress_m ≥ 0`) while mounting or on the flight, which is the fast mode's interval up to
//! the crest (there it ends when O passes the last nosing).

use std::collections::VecDeque;

use serde::Serialize;

/// Truth samples further apart than this are not interpolated between.
pub const MAX_TRUTH_GAP_S: f64 = 0.1;
/// Truth kept for estimates that arrive late, s.
const KEEP_S: f64 = 2.0;

/// One truth sample as the scorer needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPoint {
    pub t_s: f64,
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub in_ascent: bool,
}

/// One estimate: its time on the simulator's clock, body-plane heading, pitch and roll (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatePoint {
    pub t_s: f64,
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
}

/// summary.json `estimator`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorErrors {
    pub heading_rms_deg: f64,
    pub pitch_rms_deg: f64,
    pub roll_rms_deg: f64,
    /// Estimates compared during the ascent.
    pub comparisons: u64,
}

#[derive(Debug, Default)]
pub struct Scorer {
    truth: VecDeque<TruthPoint>,
    pending: VecDeque<EstimatePoint>,
    sum_sq: [f64; 3],
    n: u64,
}

fn wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w.is_finite() { w } else { a }
}

impl Scorer {
    pub fn add_truth(&mut self, p: TruthPoint) {
        if self.truth.back().is_some_and(|b| p.t_s <= b.t_s) {
            return;
        }
        self.truth.push_back(p);
        while self.truth.front().is_some_and(|f| p.t_s - f.t_s > KEEP_S) {
            self.truth.pop_front();
        }
        self.drain();
    }

    pub fn add_estimate(&mut self, e: EstimatePoint) {
        self.pending.push_back(e);
        self.drain();
    }

    /// Compare every pending estimate the truth now covers.
    fn drain(&mut self) {
        let Some(newest) = self.truth.back().map(|b| b.t_s) else {
            return;
        };
        while let Some(e) = self.pending.front().copied() {
            if e.t_s > newest {
                break;
            }
            self.pending.pop_front();
            if let Some(t) = self.truth_at(e.t_s)
                && t.in_ascent
            {
                let body_plane = t.heading_rad.sin().atan2(t.heading_rad.cos() * t.roll_rad.cos());
                let errors = [
                    wrap(e.heading_rad - body_plane),
                    e.pitch_rad - t.pitch_rad,
                    wrap(e.roll_rad - t.roll_rad),
                ];
                for (s, x) in self.sum_sq.iter_mut().zip(errors) {
                    *s += x * x;
                }
                self.n += 1;
            }
        }
    }

    /// The truth interpolated to `t`; `None` outside what is kept or across a gap.
    fn truth_at(&self, t: f64) -> Option<TruthPoint> {
        let i = self.truth.partition_point(|p| p.t_s < t);
        let b = *self.truth.get(i)?;
        if b.t_s == t || i == 0 {
            return (b.t_s == t).then_some(b);
        }
        let a = self.truth[i - 1];
        if b.t_s - a.t_s > MAX_TRUTH_GAP_S {
            return None;
        }
        let f = (t - a.t_s) / (b.t_s - a.t_s);
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        Some(TruthPoint {
            t_s: t,
            heading_rad: a.heading_rad + wrap(b.heading_rad - a.heading_rad) * f,
            pitch_rad: lerp(a.pitch_rad, b.pitch_rad),
            roll_rad: lerp(a.roll_rad, b.roll_rad),
            in_ascent: a.in_ascent && b.in_ascent,
        })
    }

    /// The RMS errors, `None` when no estimate was compared during the ascent.
    pub fn finish(&self) -> Option<EstimatorErrors> {
        (self.n > 0).then(|| {
            let rms = |s: f64| (s / self.n as f64).sqrt().to_degrees();
            EstimatorErrors {
                heading_rms_deg: rms(self.sum_sq[0]),
                pitch_rms_deg: rms(self.sum_sq[1]),
                roll_rms_deg: rms(self.sum_sq[2]),
                comparisons: self.n,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(t: f64, pitch_deg: f64, in_ascent: bool) -> TruthPoint {
        TruthPoint {
            t_s: t,
            heading_rad: 0.0,
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: 0.0,
            in_ascent,
        }
    }

    fn estimate(t: f64, pitch_deg: f64) -> EstimatePoint {
        EstimatePoint {
            t_s: t,
            heading_rad: 0.01f64.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: 0.0,
        }
    }

    #[test]
    fn estimates_are_compared_with_the_truth_at_their_own_time_during_the_ascent_only() {
        let mut s = Scorer::default();
        // An estimate that arrives before the truth that covers it waits for it.
        s.add_estimate(estimate(0.015, 11.5));
        s.add_truth(truth(0.0, 10.0, true));
        assert_eq!(s.finish(), None);
        s.add_truth(truth(0.02, 12.0, true));
        // At 0.015 s the truth is 11.5°: no pitch error.
        let e = s.finish().unwrap();
        assert_eq!(e.comparisons, 1);
        assert!(
            e.pitch_rms_deg < 1e-9 && (e.heading_rms_deg - 0.01).abs() < 1e-9,
            "{e:?}"
        );
        // 1° off, once: the RMS over both.
        s.add_estimate(estimate(0.02, 13.0));
        let e = s.finish().unwrap();
        assert!((e.pitch_rms_deg - 0.5f64.sqrt()).abs() < 1e-9, "{e:?}");
        // Outside the ascent, across a gap in the truth, or older than what is kept: not scored.
        s.add_truth(truth(0.04, 0.0, false));
        s.add_estimate(estimate(0.03, 50.0));
        s.add_truth(truth(1.0, 12.0, true));
        s.add_estimate(estimate(0.5, 50.0));
        s.add_truth(truth(10.0, 12.0, true));
        s.add_estimate(estimate(0.02, 50.0));
        assert_eq!(s.finish().unwrap().comparisons, 2);
    }

    #[test]
    fn the_heading_is_compared_in_the_body_plane_and_wrapped() {
        let mut s = Scorer::default();
        let roll = 0.2f64;
        let theta = 3.1f64;
        for t in [0.0, 0.01] {
            s.add_truth(TruthPoint {
                t_s: t,
                heading_rad: theta,
                pitch_rad: 0.0,
                roll_rad: roll,
                in_ascent: true,
            });
        }
        let body_plane = theta.sin().atan2(theta.cos() * roll.cos());
        s.add_estimate(EstimatePoint {
            t_s: 0.005,
            heading_rad: body_plane - std::f64::consts::TAU + 0.001,
            pitch_rad: 0.0,
            roll_rad: roll,
        });
        let e = s.finish().unwrap();
        assert!((e.heading_rms_deg - 0.001f64.to_degrees()).abs() < 1e-9, "{e:?}");
    }
}
