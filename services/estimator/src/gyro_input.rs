//! Checks on the raw gyro stream before a sample may propagate anything: finiteness, range, time
//! order, gaps and stuck axes.

use nalgebra::Vector3;

use crate::params::FilterSettings;
use crate::state::GyroStep;
use crate::status::Rejection;

/// What the input stage remembers between samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GyroInput {
    last_t: Option<f64>,
    last_raw: [f64; 3],
    /// Per axis: consecutive samples whose raw value was bit-identical to the previous one.
    same_count: [u32; 3],
}

impl Default for GyroInput {
    fn default() -> Self {
        Self {
            last_t: None,
            last_raw: [f64::NAN; 3],
            same_count: [0; 3],
        }
    }
}

impl GyroInput {
    pub(crate) fn last_t(&self) -> Option<f64> {
        self.last_t
    }

    /// Validate one sample and turn it into a propagation step. A refused sample leaves this stage
    /// untouched, so the next good one measures its gap from the last good one.
    ///
    /// A stuck axis (one raw value repeated `stuck_samples` times while some other axis changed
    /// within that window) does not refuse the sample: the axis is marked untrusted and the others
    /// are used. Identical values on all three axes are not called stuck (a quantised gyro at rest
    /// can do that; the alternative would be a dead board, which the gap logic handles once it stops).
    pub(crate) fn check(&mut self, t: f64, raw: [f64; 3], s: &FilterSettings) -> Result<GyroStep, Rejection> {
        if !t.is_finite() || !raw.iter().all(|x| x.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        if raw.iter().any(|x| x.abs() > s.limits.gyro_range_rad_s) {
            return Err(Rejection::OutOfRange);
        }
        if let Some(last) = self.last_t
            && t <= last
        {
            return Err(Rejection::TimeNotIncreasing);
        }
        for (i, &r) in raw.iter().enumerate() {
            if r.to_bits() == self.last_raw[i].to_bits() {
                self.same_count[i] = self.same_count[i].saturating_add(1);
            } else {
                self.same_count[i] = 0;
            }
        }
        let n = s.stuck_samples;
        let mut trusted = [true; 3];
        for (i, ok) in trusted.iter_mut().enumerate() {
            let others_moving = (0..3).any(|j| j != i && self.same_count[j] < n);
            *ok = !(self.same_count[i] >= n && others_moving);
        }
        let gap = self.last_t.is_some_and(|last| t - last > s.max_gap_s);
        self.last_t = Some(t);
        self.last_raw = raw;
        Ok(GyroStep {
            t,
            rate: Vector3::from(raw),
            trusted,
            gap,
        })
    }
}
