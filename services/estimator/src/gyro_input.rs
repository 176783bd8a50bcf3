//! Checks on the raw gyro stream before a sample may propagate anything: finiteness, range, time
//! order and jumps, gaps and stuck axes.

use nalgebra::Vector3;

use crate::params::FilterSettings;
use crate::state::GyroStep;
use crate::status::Rejection;

/// Samples refused for their stamps that agree among themselves: a time line that may be the new one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    first_t: f64,
    last_t: f64,
    n: u32,
}

/// What the input stage remembers between samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GyroInput {
    last_t: Option<f64>,
    last_raw: [f64; 3],
    /// Per axis: consecutive samples whose raw value was bit-identical to the previous one.
    same_count: [u32; 3],
    candidate: Option<Candidate>,
    /// How far the shell coasted the filter through a silence: a returning gyro is measured
    /// against it for jumps.
    coasted_t: f64,
}

impl Default for GyroInput {
    fn default() -> Self {
        Self {
            last_t: None,
            last_raw: [f64::NAN; 3],
            same_count: [0; 3],
            candidate: None,
            coasted_t: f64::NEG_INFINITY,
        }
    }
}

/// A sample that passed, and whether it starts a new time line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Checked {
    pub step: GyroStep,
    /// `Some(span)`: the stamps jumped and `gyro.rebase_after` samples since agree on the new time
    /// line, which this sample adopts; `span` is how long those refused samples cover (s), time
    /// whose rotation was never integrated.
    pub rebased: Option<f64>,
}

impl GyroInput {
    pub(crate) fn last_t(&self) -> Option<f64> {
        self.last_t
    }

    /// The filter was coasted to `t` through a silence of the gyro.
    pub(crate) fn coasted_to(&mut self, t: f64) {
        self.coasted_t = self.coasted_t.max(t);
    }

    /// Validate one sample and turn it into a propagation step. A refused sample leaves this stage
    /// untouched (but for the time-line candidate below), so the next good one measures its gap
    /// from the last good one.
    ///
    /// Stamps. A sample not after the previous one is refused (`TimeNotIncreasing`), as is one more
    /// than `gyro.max_time_jump_s` after it (`TimeJump`): such a stamp is not believed. A gyro that
    /// really fell silent is coasted by the shell meanwhile, so its return is no jump. But a clock
    /// that really jumped would otherwise lock the filter out for good (every later sample refused
    /// as not increasing, or as a jump): once `gyro.rebase_after` refused samples agree among
    /// themselves (increasing, no gap between them), the next is taken as the new time line.
    ///
    /// A stuck axis (one raw value repeated `stuck_samples` times) does not refuse the sample: the
    /// axis is marked untrusted and the others are used. All three axes repeating their values is a
    /// frozen board (the same frame re-sent), stuck too: a real gyro's noise spans many steps of its
    /// quantiser (the QRS11: 0.14 deg/s per sample at 200 Hz against 0.00625 deg/s steps; the BROAD
    /// IMU: 0.1 deg/s per sample), so 100 identical readings in a row are not noise.
    pub(crate) fn check(&mut self, t: f64, raw: [f64; 3], s: &FilterSettings) -> Result<Checked, Rejection> {
        if !t.is_finite() || !raw.iter().all(|x| x.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        if raw.iter().any(|x| x.abs() > s.limits.gyro_range_rad_s) {
            return Err(Rejection::OutOfRange);
        }
        let mut rebased = None;
        if let Some(last) = self.last_t {
            let refused = if t <= last {
                Some(Rejection::TimeNotIncreasing)
            } else if t - last.max(self.coasted_t) > s.max_time_jump_s {
                Some(Rejection::TimeJump)
            } else {
                None
            };
            match refused {
                Some(r) => {
                    let c = match self.candidate {
                        Some(c) if t > c.last_t && t - c.last_t <= s.max_gap_s => Candidate {
                            last_t: t,
                            n: c.n + 1,
                            ..c
                        },
                        _ => Candidate {
                            first_t: t,
                            last_t: t,
                            n: 1,
                        },
                    };
                    if c.n <= s.gyro_rebase_after {
                        self.candidate = Some(c);
                        return Err(r);
                    }
                    // This sample is one more on the new time line: adopt it.
                    rebased = Some(c.last_t - c.first_t);
                    self.candidate = None;
                    self.last_raw = [f64::NAN; 3];
                    self.same_count = [0; 3];
                }
                None => self.candidate = None,
            }
        }
        for (i, &r) in raw.iter().enumerate() {
            if r.to_bits() == self.last_raw[i].to_bits() {
                self.same_count[i] = self.same_count[i].saturating_add(1);
            } else {
                self.same_count[i] = 0;
            }
        }
        let n = s.stuck_samples;
        let trusted = self.same_count.map(|c| c < n);
        let gap = rebased.is_none() && self.last_t.is_some_and(|last| t - last > s.max_gap_s);
        self.last_t = Some(t);
        self.last_raw = raw;
        Ok(Checked {
            step: GyroStep {
                t,
                rate: Vector3::from(raw),
                trusted,
                gap,
            },
            rebased,
        })
    }
}
