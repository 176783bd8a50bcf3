//! The BROAD paper's orientation error metrics (Laidig et al., Data 2021).
//!
//! The error quaternion `e = q_est ⊗ q_ref⁻¹` (Hamilton) is a rotation expressed in the earth frame.
//! Its inclination part `2 acos(√(e_w² + e_z²))` is the angle between the estimated and the true
//! vertical; its heading part `2 atan(|e_z / e_w|)` the residual rotation about the earth's up axis.
//! Both are invariant to the quaternions' sign.

use nalgebra::UnitQuaternion;

/// (inclination, heading) errors in radians.
pub fn errors(estimate: &UnitQuaternion<f64>, reference: &UnitQuaternion<f64>) -> (f64, f64) {
    let e = estimate * reference.inverse();
    let (w, z) = (e.w, e.k);
    let inclination = 2.0 * (w * w + z * z).sqrt().min(1.0).acos();
    let heading = 2.0 * z.abs().atan2(w.abs());
    (inclination, heading)
}

/// RMS errors over the scored samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BroadMetrics {
    pub inclination_rmse_deg: f64,
    pub heading_rmse_deg: f64,
    /// Movement samples scored (reference valid, estimate present).
    pub scored: usize,
    /// Movement samples with a valid reference but no estimate yet (counted against nothing, reported).
    pub missing_estimate: usize,
}

/// Accumulates squared errors.
#[derive(Debug, Clone, Copy, Default)]
pub struct RmsAccumulator {
    inclination_sq: f64,
    heading_sq: f64,
    n: usize,
    missing: usize,
}

impl RmsAccumulator {
    pub fn add(&mut self, estimate: Option<&UnitQuaternion<f64>>, reference: &UnitQuaternion<f64>) {
        match estimate {
            Some(q) => {
                let (i, h) = errors(q, reference);
                self.inclination_sq += i * i;
                self.heading_sq += h * h;
                self.n += 1;
            }
            None => self.missing += 1,
        }
    }

    pub fn finish(&self) -> BroadMetrics {
        let rms = |s: f64| {
            if self.n == 0 {
                f64::NAN
            } else {
                (s / self.n as f64).sqrt().to_degrees()
            }
        };
        BroadMetrics {
            inclination_rmse_deg: rms(self.inclination_sq),
            heading_rmse_deg: rms(self.heading_sq),
            scored: self.n,
            missing_estimate: self.missing,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn pure_heading_and_pure_tilt_errors_separate() {
        let r = UnitQuaternion::from_euler_angles(0.2, -0.3, 1.0);
        let yawed = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.05) * r;
        let (i, h) = errors(&yawed, &r);
        assert!(i < 1e-7 && (h - 0.05).abs() < 1e-12, "{i} {h}");
        let tilted = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.03) * r;
        let (i, h) = errors(&tilted, &r);
        assert!((i - 0.03).abs() < 1e-12 && h < 1e-12, "{i} {h}");
        // Sign of either quaternion does not matter.
        let neg = UnitQuaternion::new_unchecked(-tilted.into_inner());
        assert!((errors(&neg, &r).0 - 0.03).abs() < 1e-12);
    }
}
