//! The accelerometer decimated to the tilt rate, as a tilt sensor.
//!
//! Averaging specific force over a 100 ms block suppresses body acceleration, but averaging it in the
//! BODY frame while the body turns smears gravity with the rotation. So each sample is first rotated
//! into the frame of the block's first sample (by the gyro, integrated over the block with the
//! filter's bias removed), averaged there, and the mean is rotated into the frame of the sample nearest
//! the block's mean time, at which it is stamped. The result is a centred (zero-phase) low-pass of
//! the body acceleration with the gravity direction of one instant: a measurement half a block late,
//! which the filter's history fuses at its own time. This is the same idea as VQF's low-pass in a
//! quasi-inertial frame, done per block.

use nalgebra::Vector3;

use crate::quat::JplQuat;

#[derive(Debug)]
pub(crate) struct TiltDecimator {
    rate_hz: f64,
    index: i64,
    last_t: f64,
    /// `^{B_i}_{B_0} q̄`: the block's first frame to the current one.
    relative: JplQuat,
    /// Sum of the specific forces, in the block's first frame.
    sum: Vector3<f64>,
    samples: Vec<(f64, JplQuat)>,
}

impl TiltDecimator {
    pub(crate) fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            index: i64::MIN,
            last_t: f64::NEG_INFINITY,
            relative: JplQuat::identity(),
            sum: Vector3::zeros(),
            samples: Vec::with_capacity(64),
        }
    }

    /// Add one IMU sample; returns a finished block as (time, mean specific force in the body frame
    /// at that time) when `t` opens the next block.
    pub(crate) fn push(
        &mut self,
        t: f64,
        gyro: &Vector3<f64>,
        acc: &Vector3<f64>,
        bias: &Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>)> {
        let index = (t * self.rate_hz).floor() as i64;
        let mut done = None;
        if index != self.index {
            done = self.finish();
            self.index = index;
            self.relative = JplQuat::identity();
            self.sum = Vector3::zeros();
            self.samples.clear();
        } else if t > self.last_t && gyro.iter().all(|x| x.is_finite()) {
            let w = gyro - bias;
            self.relative = JplQuat::from_rotation_vector(&(w * (t - self.last_t))).mul(&self.relative);
        }
        self.last_t = t;
        if acc.iter().all(|x| x.is_finite()) {
            self.sum += self.relative.rotation_matrix().transpose() * acc;
            self.samples.push((t, self.relative));
        }
        done
    }

    fn finish(&self) -> Option<(f64, Vector3<f64>)> {
        let n = self.samples.len();
        if n == 0 {
            return None;
        }
        let mean_first_frame = self.sum / n as f64;
        let t_mean = self.samples.iter().map(|s| s.0).sum::<f64>() / n as f64;
        let &(t, rel) = self
            .samples
            .iter()
            .min_by(|a, b| (a.0 - t_mean).abs().total_cmp(&(b.0 - t_mean).abs()))
            .expect("non-empty");
        Some((t, rel.rotation_matrix() * mean_first_frame))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_of_a_turning_body_is_not_smeared() {
        // Body rolling at 2 rad/s about x: gravity sweeps through 0.2 rad in a block. The mean in the
        // body frame would shrink and lag; the compensated mean is gravity at the stamped time.
        let w = Vector3::new(2.0, 0.0, 0.0);
        let mut q = JplQuat::identity();
        let mut dec = TiltDecimator::new(10.0);
        let dt = 1.0 / 285.714;
        let mut out = Vec::new();
        let mut truth = Vec::new();
        for k in 0..200 {
            let t = k as f64 * dt;
            if k > 0 {
                q = JplQuat::from_rotation_vector(&(w * dt)).mul(&q);
            }
            let acc = q.rotation_matrix() * Vector3::new(0.0, 0.0, 9.81);
            truth.push((t, acc));
            if let Some(o) = dec.push(t, &w, &acc, &Vector3::zeros()) {
                out.push(o);
            }
        }
        assert!(out.len() >= 5);
        for (t, a) in out {
            let (_, expected) = truth.iter().find(|(tt, _)| *tt == t).unwrap();
            assert!((a - expected).norm() < 1e-9, "{a} vs {expected}");
        }
    }
}
