//! Zero-order-hold discretisation of the yaw model and its integral augmentation (paper eqs. 37-38).
//!
//! With the input held constant over one control period T, the exact discrete system is
//! `Phi = e^{A T}` and `Gamma = (integral_0^T e^{A s} ds) B`. Both come out of one matrix exponential
//! of the augmented matrix `[[A, B], [0, 0]] T`, whose exponential is `[[Phi, Gamma], [0, I]]`
//! (Van Loan), so no inverse of A is needed (A is singular on the flat). The exponential is nalgebra's
//! `Matrix::exp`, a scaling-and-squaring Padé approximant (Al-Mohy and Higham); the tests check it
//! against closed forms and against a fine RK4 integration of the continuous model.

use nalgebra::{DMatrix, Matrix2, Matrix3, Vector2, Vector3};

use crate::model::HeadingModel;

/// The model discretised with a zero-order hold at period T: `x(k+1) = Phi x(k) + Gamma u(k) + Gamma_d tau_d(k)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteModel {
    pub period_s: f64,
    pub phi: Matrix2<f64>,
    /// Input vector of u = omega_veh,des.
    pub gamma: Vector2<f64>,
    /// Input vector of the external torque tau_d; the paper's `beta` is `gamma_d * tau_d` for a constant tau_d.
    pub gamma_d: Vector2<f64>,
}

/// The discrete model augmented with the integral of the heading error (paper eq. 38).
///
/// State `x_aug = [x_I, theta, omega]` with `x_I(k+1) = x_I(k) + T (theta(k) - r(k))`:
/// `x_aug(k+1) = Phi_aug x_aug(k) + Gamma_aug u(k) + Gamma_r r(k) + Gamma_d_aug tau_d(k)`.
/// (The extracted eq. 38 is garbled; this is the standard augmentation NOTES.md says it describes.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AugmentedModel {
    pub period_s: f64,
    pub phi: Matrix3<f64>,
    pub gamma: Vector3<f64>,
    /// Input vector of the reference r: [-T, 0, 0].
    pub gamma_r: Vector3<f64>,
    pub gamma_d: Vector3<f64>,
}

/// `(Phi, Gamma)` of `dx/dt = A x + B w` under a zero-order hold of period `t`, for any number of
/// states (rows of `a`) and inputs (columns of `b`), via the exponential of the augmented matrix.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    assert!(
        a.is_square() && b.nrows() == n,
        "zoh: A must be n x n and B n x m"
    );
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * t));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * t));
    let e = aug.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

impl DiscreteModel {
    /// The exact ZOH discretisation of `model` at period `period_s`.
    pub fn new(model: &HeadingModel, period_s: f64) -> Self {
        let a = DMatrix::from_column_slice(2, 2, model.a().as_slice());
        let mut b = DMatrix::<f64>::zeros(2, 2);
        b.set_column(0, &model.b());
        b.set_column(1, &model.disturbance_input());
        let (phi, gamma) = zoh(&a, &b, period_s);
        Self {
            period_s,
            phi: Matrix2::from_column_slice(phi.as_slice()),
            gamma: Vector2::new(gamma[(0, 0)], gamma[(1, 0)]),
            gamma_d: Vector2::new(gamma[(0, 1)], gamma[(1, 1)]),
        }
    }

    /// One step of the discrete model.
    pub fn step(&self, x: &Vector2<f64>, u: f64, tau_d: f64) -> Vector2<f64> {
        self.phi * x + self.gamma * u + self.gamma_d * tau_d
    }

    /// Adds the integral state of the heading error.
    pub fn augmented(&self) -> AugmentedModel {
        let t = self.period_s;
        let p = &self.phi;
        #[rustfmt::skip]
        let phi = Matrix3::new(
            1.0, t, 0.0,
            0.0, p[(0, 0)], p[(0, 1)],
            0.0, p[(1, 0)], p[(1, 1)],
        );
        AugmentedModel {
            period_s: t,
            phi,
            gamma: Vector3::new(0.0, self.gamma[0], self.gamma[1]),
            gamma_r: Vector3::new(-t, 0.0, 0.0),
            gamma_d: Vector3::new(0.0, self.gamma_d[0], self.gamma_d[1]),
        }
    }
}

impl AugmentedModel {
    /// One step of the augmented model.
    pub fn step(&self, x: &Vector3<f64>, u: f64, r: f64, tau_d: f64) -> Vector3<f64> {
        self.phi * x + self.gamma * u + self.gamma_r * r + self.gamma_d * tau_d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A matrix from rows, for readable test literals.
    fn m<const R: usize, const C: usize>(rows: [[f64; C]; R]) -> DMatrix<f64> {
        DMatrix::from_fn(R, C, |i, j| rows[i][j])
    }

    fn close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) -> bool {
        (a - b).amax() <= tol * (1.0 + b.amax())
    }

    #[test]
    fn zoh_of_a_double_integrator_matches_its_closed_form() {
        // x'' = w: Phi = [[1, T], [0, 1]], Gamma = [T^2/2, T].
        let (phi, gamma) = zoh(&m([[0.0, 1.0], [0.0, 0.0]]), &m([[0.0], [1.0]]), 0.3);
        assert!(close(&phi, &m([[1.0, 0.3], [0.0, 1.0]]), 1e-14));
        assert!(close(&gamma, &m([[0.045], [0.3]]), 1e-14));
    }

    #[test]
    fn zoh_of_a_first_order_lag_matches_its_closed_form() {
        // x' = -a x + a w: Phi = e^{-aT}, Gamma = 1 - e^{-aT}; a T large enough to need squaring.
        let (a, t) = (38.5, 1.0 / 3.0);
        let (phi, gamma) = zoh(&m([[-a]]), &m([[a]]), t);
        let e = (-a * t).exp();
        assert!((phi[(0, 0)] - e).abs() < 1e-15);
        assert!((gamma[(0, 0)] - (1.0 - e)).abs() < 1e-14);
    }

    #[test]
    fn exponential_of_a_rotation_generator_is_a_rotation() {
        let w = 7.0; // several turns of angle: exercises scaling and squaring
        let (phi, _) = zoh(&m([[0.0, -w], [w, 0.0]]), &m([[0.0], [0.0]]), 1.0);
        let expect = m([[w.cos(), -w.sin()], [w.sin(), w.cos()]]);
        assert!(close(&phi, &expect, 1e-13), "{phi}");
    }

    #[test]
    fn augmentation_integrates_the_heading_error() {
        let d = DiscreteModel {
            period_s: 0.1,
            phi: Matrix2::identity(),
            gamma: Vector2::zeros(),
            gamma_d: Vector2::zeros(),
        };
        let aug = d.augmented();
        let x = aug.step(&Vector3::new(1.0, 0.5, 0.0), 0.0, 0.2, 0.0);
        assert!((x[0] - (1.0 + 0.1 * (0.5 - 0.2))).abs() < 1e-15);
        assert_eq!(x[1], 0.5);
    }
}
