//! Pole placement of the augmented discrete heading model by Ackermann's formula.
//!
//! The designer states where the closed loop should be in continuous terms (damping ratio and
//! natural frequency of the dominant pair, one real pole), because that is how the paper states its
//! design (zeta about 0.7, natural frequency close to the open loop's). Those poles are mapped to the
//! z plane exactly with `z = exp(s T)` at the control rate and the gain is computed at start-up, so a
//! change of rate, robot or staircase re-designs the controller instead of silently keeping old gains.

use nalgebra::{Complex, Matrix3, RowVector3, Vector3};

use crate::discretize::AugmentedModel;
use crate::params::HeadingParams;

/// Why a controller could not be designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The controllability matrix is (numerically) singular: no gain can place the poles.
    #[error(
        "the augmented heading model is not controllable (controllability matrix condition {condition:e})"
    )]
    NotControllable { condition: f64 },
    /// The model or the pole specification produced non-finite numbers.
    #[error("the heading design produced non-finite numbers (check robot.toml and controller.toml)")]
    NotFinite,
}

/// The three desired continuous closed-loop poles: `-zeta w +- j w sqrt(1 - zeta^2)` (or two real
/// poles for zeta >= 1) and `-third_pole_rad_s`.
pub fn continuous_poles(spec: &HeadingParams) -> [Complex<f64>; 3] {
    let (z, w) = (spec.damping_ratio, spec.natural_frequency_rad_s);
    let third = Complex::new(-spec.third_pole_rad_s, 0.0);
    if z < 1.0 {
        let wd = w * (1.0 - z * z).sqrt();
        [Complex::new(-z * w, wd), Complex::new(-z * w, -wd), third]
    } else {
        let root = w * (z * z - 1.0).sqrt();
        [
            Complex::new(-z * w + root, 0.0),
            Complex::new(-z * w - root, 0.0),
            third,
        ]
    }
}

/// The desired poles in the z plane at period `period_s`: `z = exp(s T)`.
pub fn discrete_poles(spec: &HeadingParams, period_s: f64) -> [Complex<f64>; 3] {
    continuous_poles(spec).map(|s| (s * period_s).exp())
}

/// Coefficients `[c0, c1, c2]` of the monic `(z - p0)(z - p1)(z - p2) = z^3 + c2 z^2 + c1 z + c0`.
///
/// The poles are a real pole and a real or conjugate pair, so the coefficients are real; the
/// imaginary parts (rounding only) are dropped.
pub fn characteristic_polynomial(p: &[Complex<f64>; 3]) -> [f64; 3] {
    let c2 = -(p[0] + p[1] + p[2]);
    let c1 = p[0] * p[1] + p[0] * p[2] + p[1] * p[2];
    let c0 = -(p[0] * p[1] * p[2]);
    [c0.re, c1.re, c2.re]
}

/// The gain K of `u = -K x` that gives `Phi - Gamma K` the characteristic polynomial of `poles`.
///
/// Ackermann: `K = [0 0 1] C^{-1} phi_d(Phi)`, with `C = [Gamma, Phi Gamma, Phi^2 Gamma]`. The row
/// `[0 0 1] C^{-1}` is obtained by solving `C^T y = e3` (LU) instead of inverting C.
pub fn ackermann(model: &AugmentedModel, poles: &[Complex<f64>; 3]) -> Result<RowVector3<f64>, DesignError> {
    let phi = &model.phi;
    let g = &model.gamma;
    let c = Matrix3::from_columns(&[*g, phi * g, phi * phi * g]);
    if !c.iter().all(|x| x.is_finite()) {
        return Err(DesignError::NotFinite);
    }
    let sv = c.singular_values();
    let condition = sv.max() / sv.min();
    // At 1 kHz the columns are close to parallel (condition ~1e8); beyond 1e13 f64 has no digits left.
    if !condition.is_finite() || condition > 1e13 {
        return Err(DesignError::NotControllable { condition });
    }
    let y = c
        .transpose()
        .lu()
        .solve(&Vector3::new(0.0, 0.0, 1.0))
        .ok_or(DesignError::NotControllable { condition })?;
    let [c0, c1, c2] = characteristic_polynomial(poles);
    let phi2 = phi * phi;
    let phi_d = phi2 * phi + phi2 * c2 + phi * c1 + Matrix3::identity() * c0;
    let k = y.transpose() * phi_d;
    if k.iter().all(|x| x.is_finite()) {
        Ok(k)
    } else {
        Err(DesignError::NotFinite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn spec(z: f64, w: f64, p3: f64) -> HeadingParams {
        HeadingParams {
            damping_ratio: z,
            natural_frequency_rad_s: w,
            third_pole_rad_s: p3,
            max_yaw_rate_deg_s: 60.0,
        }
    }

    #[test]
    fn continuous_pair_has_the_requested_damping_and_frequency() {
        let p = continuous_poles(&spec(0.7, 3.0, 20.0));
        assert!((p[0].norm() - 3.0).abs() < 1e-12);
        assert!((-p[0].re / p[0].norm() - 0.7).abs() < 1e-12);
        assert_eq!(p[1], p[0].conj());
        assert_eq!(p[2], Complex::new(-20.0, 0.0));
        let over = continuous_poles(&spec(1.5, 2.0, 20.0));
        assert!(over[0].im == 0.0 && over[1].im == 0.0);
        assert!(
            (over[0].re * over[1].re - 4.0).abs() < 1e-12,
            "product of the pair is w^2"
        );
    }

    #[test]
    fn polynomial_coefficients_reproduce_the_roots() {
        let p = discrete_poles(&spec(0.7, 3.0, 35.0), 1.0 / 30.0);
        let [c0, c1, c2] = characteristic_polynomial(&p);
        for z in p {
            let v = z * z * z + z * z * c2 + z * c1 + c0;
            assert!(v.norm() < 1e-14, "{v}");
        }
    }

    #[test]
    fn ackermann_places_the_poles_of_a_triple_integrator() {
        // A made-up controllable system, independent of the robot model.
        let t = 0.1;
        let model = AugmentedModel {
            period_s: t,
            phi: Matrix3::new(1.0, t, 0.0, 0.0, 1.0, t, 0.0, 0.0, 1.0),
            gamma: Vector3::new(0.0, 0.0, t),
            gamma_r: Vector3::zeros(),
            gamma_d: Vector3::zeros(),
        };
        let poles = [
            Complex::new(0.5, 0.2),
            Complex::new(0.5, -0.2),
            Complex::new(0.3, 0.0),
        ];
        let k = ackermann(&model, &poles).unwrap();
        let closed = model.phi - model.gamma * k;
        let mut eig: Vec<_> = closed.complex_eigenvalues().iter().copied().collect();
        eig.sort_by(|a, b| a.im.partial_cmp(&b.im).unwrap());
        let mut want = poles.to_vec();
        want.sort_by(|a, b| a.im.partial_cmp(&b.im).unwrap());
        for (e, w) in eig.iter().zip(&want) {
            assert!((e - w).norm() < 1e-9, "{e} vs {w}");
        }
    }

    #[test]
    fn an_uncontrollable_system_is_refused() {
        let model = AugmentedModel {
            period_s: 0.1,
            phi: Matrix3::identity(),
            gamma: Vector3::new(0.0, 0.0, 1.0),
            gamma_r: Vector3::zeros(),
            gamma_d: Vector3::zeros(),
        };
        let poles = [Complex::new(0.5, 0.0); 3];
        assert!(matches!(
            ackermann(&model, &poles),
            Err(DesignError::NotControllable { .. })
        ));
    }
}
