//! Propagation between gyro samples: the quaternion step and the closed-form Φ and Q_d of the error state
//! `[δθ; Δb]` (TR section 1.6; `shared/reference/attitude-kf.md` §1.4).
//!
//! Error dynamics `Δẋ = F Δx + G n` with `F = [[−⌊ω̂×⌋, −I], [0, 0]]`, `G = [[−I, 0], [0, I]]`,
//! `Q_c = diag(σ_r² I, σ_w² I)`. The closed forms divide by powers of `n = |ω̂|` up to `n⁵`; their
//! numerators cancel catastrophically for small `nΔt`, so below [`SERIES_BELOW`] every coefficient is
//! taken from its Taylor series in `x = nΔt` instead. Unlike the truncated small-angle matrices of the
//! reference (which drop the W terms of Q12), the series keeps the same matrix form, so both branches
//! agree with the matrix exponential to ~1e-13 and the switch is seamless.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::quat::{JplQuat, skew};

/// 6x6 matrices on the attitude and bias errors (`[δθ; Δb]`).
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// 9x9 matrices on the whole error state `[δθ; Δb; δv]`: attitude, gyro bias and the body's
/// velocity in the global frame (see `state`: the velocity the tilt sensor's accelerations
/// integrate to).
pub type Matrix9 = SMatrix<f64, 9, 9>;

/// Below this `|ω̂|Δt` (rad) the coefficients come from their series (see the module docs).
pub const SERIES_BELOW: f64 = 0.1;

/// The white noises the filter assumes for the gyros (continuous-time densities).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroNoise {
    /// σ_r: rate (angle random walk) density, rad/s/√Hz. A discrete sample has std σ_r/√Δt.
    pub rate_density: f64,
    /// σ_w: bias random walk density, rad/s^{3/2}. A discrete bias step has std σ_w √Δt.
    pub bias_walk_density: f64,
}

/// The scalar coefficients of Θ, Ψ and Q_d for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Coefficients {
    /// sin(x)/n
    a1: f64,
    /// (1 − cos x)/n²
    a2: f64,
    /// (x − sin x)/n³
    a3: f64,
    /// (x²/2 + cos x − 1)/n⁴
    a4: f64,
    /// (x³/3 + 2 sin x − 2x)/n⁵
    a5: f64,
}

fn coefficients(n: f64, dt: f64) -> Coefficients {
    let x = n * dt;
    if x < SERIES_BELOW {
        let x2 = x * x;
        let x4 = x2 * x2;
        let x6 = x4 * x2;
        let dt2 = dt * dt;
        let dt3 = dt2 * dt;
        Coefficients {
            a1: dt * (1.0 - x2 / 6.0 + x4 / 120.0 - x6 / 5040.0),
            a2: dt2 * (0.5 - x2 / 24.0 + x4 / 720.0 - x6 / 40320.0),
            a3: dt3 * (1.0 / 6.0 - x2 / 120.0 + x4 / 5040.0 - x6 / 362_880.0),
            a4: dt3 * dt * (1.0 / 24.0 - x2 / 720.0 + x4 / 40320.0 - x6 / 3_628_800.0),
            a5: dt3 * dt2 * 2.0 * (1.0 / 120.0 - x2 / 5040.0 + x4 / 362_880.0 - x6 / 39_916_800.0),
        }
    } else {
        let (s, c) = x.sin_cos();
        let n2 = n * n;
        let n3 = n2 * n;
        Coefficients {
            a1: s / n,
            a2: (1.0 - c) / n2,
            a3: (x - s) / n3,
            a4: (x * x / 2.0 + c - 1.0) / (n2 * n2),
            a5: (x * x * x / 3.0 + 2.0 * s - 2.0 * x) / (n3 * n2),
        }
    }
}

/// Φ(t+Δt, t) and Q_d for a step of `dt` seconds at the bias-compensated rate `omega_hat` (rad/s).
pub fn transition(omega_hat: &Vector3<f64>, dt: f64, noise: &GyroNoise) -> (Matrix6, Matrix6) {
    let k = coefficients(omega_hat.norm(), dt);
    let w = skew(omega_hat);
    let w2 = w * w;
    let i3 = Matrix3::identity();

    let theta = i3 - w * k.a1 + w2 * k.a2;
    let psi = -i3 * dt + w * k.a2 - w2 * k.a3;
    let mut phi = Matrix6::identity();
    phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&theta);
    phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&psi);

    let sr2 = noise.rate_density * noise.rate_density;
    let sw2 = noise.bias_walk_density * noise.bias_walk_density;
    let dt2 = dt * dt;
    let q11 = i3 * (sr2 * dt + sw2 * dt2 * dt / 3.0) + w2 * (sw2 * k.a5);
    let q12 = -(i3 * (dt2 / 2.0) - w * k.a3 + w2 * k.a4) * sw2;
    let mut qd = Matrix6::zeros();
    qd.fixed_view_mut::<3, 3>(0, 0).copy_from(&q11);
    qd.fixed_view_mut::<3, 3>(0, 3).copy_from(&q12);
    qd.fixed_view_mut::<3, 3>(3, 0).copy_from(&q12.transpose());
    qd.fixed_view_mut::<3, 3>(3, 3).copy_from(&(i3 * (sw2 * dt)));
    (phi, qd)
}

/// The zeroth-order quaternion step (ω̂ constant over Δt): `q_{k+1} = [ω̂/|ω̂| sin(|ω̂|Δt/2); cos] ⊗ q_k`.
#[inline]
pub fn rotate(q: &JplQuat, omega_hat: &Vector3<f64>, dt: f64) -> JplQuat {
    JplQuat::from_rotation_vector(&(omega_hat * dt))
        .mul(q)
        .normalized()
}

/// `P ← Φ P Φᵀ + Q_d`, written out on the blocks of Φ = [[Θ, Ψ], [0, I]] (a third of the flops of the
/// dense product), then symmetrised so rounding never makes P lopsided.
pub fn propagate_covariance(p: &Matrix6, phi: &Matrix6, qd: &Matrix6) -> Matrix6 {
    let theta: Matrix3<f64> = phi.fixed_view::<3, 3>(0, 0).into();
    let psi: Matrix3<f64> = phi.fixed_view::<3, 3>(0, 3).into();
    let a: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into();
    let b: Matrix3<f64> = p.fixed_view::<3, 3>(0, 3).into();
    let d: Matrix3<f64> = p.fixed_view::<3, 3>(3, 3).into();
    // Top row of Φ P: [Θ A + Ψ Bᵀ, Θ B + Ψ D].
    let top_left = theta * a + psi * b.transpose();
    let top_right = theta * b + psi * d;
    // (Φ P Φᵀ)_11 = (Θ A + Ψ Bᵀ) Θᵀ + (Θ B + Ψ D) Ψᵀ; _12 = Θ B + Ψ D; _22 = D.
    let p11 = top_left * theta.transpose() + top_right * psi.transpose();
    let mut out = *qd;
    let q11: Matrix3<f64> = qd.fixed_view::<3, 3>(0, 0).into();
    let q12: Matrix3<f64> = qd.fixed_view::<3, 3>(0, 3).into();
    let q22: Matrix3<f64> = qd.fixed_view::<3, 3>(3, 3).into();
    let n11 = p11 + q11;
    let n11 = (n11 + n11.transpose()) * 0.5;
    let n12 = top_right + q12;
    let n22 = d + q22;
    let n22 = (n22 + n22.transpose()) * 0.5;
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&n11);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&n12);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&n12.transpose());
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&n22);
    out
}

/// [`propagate_covariance`] on the whole error state. A gyro step does not move the velocity error
/// (velocity is integrated from the tilt sensor's accelerations, at its own samples), so Φ is
/// `[[Θ, Ψ, 0], [0, I, 0], [0, 0, I]]`: besides the attitude and bias blocks only the attitude's
/// correlation with the velocity follows, `P_θv ← Θ P_θv + Ψ P_bv`.
pub fn propagate_covariance_full(p: &Matrix9, phi: &Matrix6, qd: &Matrix6) -> Matrix9 {
    let theta: Matrix3<f64> = phi.fixed_view::<3, 3>(0, 0).into();
    let psi: Matrix3<f64> = phi.fixed_view::<3, 3>(0, 3).into();
    let p6: Matrix6 = p.fixed_view::<6, 6>(0, 0).into();
    let n6 = propagate_covariance(&p6, phi, qd);
    let p_tv: Matrix3<f64> = p.fixed_view::<3, 3>(0, 6).into();
    let p_bv: Matrix3<f64> = p.fixed_view::<3, 3>(3, 6).into();
    let n_tv = theta * p_tv + psi * p_bv;
    let mut out = *p;
    out.fixed_view_mut::<6, 6>(0, 0).copy_from(&n6);
    out.fixed_view_mut::<3, 3>(0, 6).copy_from(&n_tv);
    out.fixed_view_mut::<3, 3>(6, 0).copy_from(&n_tv.transpose());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    type Matrix12 = SMatrix<f64, 12, 12>;

    /// exp(A) by its Taylor series summed until the terms vanish (A is small here: ‖A‖ ≤ ~3).
    fn expm_series(a: &Matrix12) -> Matrix12 {
        let mut sum = Matrix12::identity();
        let mut term = Matrix12::identity();
        for k in 1..200 {
            term = term * a / k as f64;
            sum += term;
            if term.abs().max() < 1e-40 {
                break;
            }
        }
        sum
    }

    /// Van Loan (1978): exp([[−F, G Q Gᵀ], [0, Fᵀ]] Δt) = [[·, B12], [0, B22]], Φ = B22ᵀ, Q_d = Φ B12.
    fn van_loan(omega_hat: &Vector3<f64>, dt: f64, noise: &GyroNoise) -> (Matrix6, Matrix6) {
        let mut f = Matrix6::zeros();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(omega_hat)));
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-Matrix3::identity()));
        let mut gqg = Matrix6::zeros();
        for i in 0..3 {
            gqg[(i, i)] = noise.rate_density.powi(2);
            gqg[(i + 3, i + 3)] = noise.bias_walk_density.powi(2);
        }
        let mut a = Matrix12::zeros();
        a.fixed_view_mut::<6, 6>(0, 0).copy_from(&(-f * dt));
        a.fixed_view_mut::<6, 6>(0, 6).copy_from(&(gqg * dt));
        a.fixed_view_mut::<6, 6>(6, 6).copy_from(&(f.transpose() * dt));
        let e = expm_series(&a);
        let b12: Matrix6 = e.fixed_view::<6, 6>(0, 6).into();
        let b22: Matrix6 = e.fixed_view::<6, 6>(6, 6).into();
        let phi = b22.transpose();
        (phi, phi * b12)
    }

    fn rel_err(a: &Matrix6, b: &Matrix6) -> f64 {
        (a - b).abs().max() / b.abs().max()
    }

    /// Relative error of one 3x3 block, so the tiny Q12 and Q22 blocks are held to the same standard
    /// as the σ_r-dominated Q11.
    fn block_err(a: &Matrix6, b: &Matrix6, r: usize, c: usize) -> f64 {
        let x: Matrix3<f64> = a.fixed_view::<3, 3>(r, c).into();
        let y: Matrix3<f64> = b.fixed_view::<3, 3>(r, c).into();
        (x - y).abs().max() / y.abs().max()
    }

    const NOISE: GyroNoise = GyroNoise {
        rate_density: 2e-3,
        bias_walk_density: 4e-4,
    };

    fn check(omega: Vector3<f64>, dt: f64) {
        let (phi, qd) = transition(&omega, dt, &NOISE);
        let (phi_ref, qd_ref) = van_loan(&omega, dt, &NOISE);
        let x = omega.norm() * dt;
        assert!(
            rel_err(&phi, &phi_ref) < 1e-9,
            "Φ at x = {x}: {}",
            rel_err(&phi, &phi_ref)
        );
        for (r, c) in [(0, 0), (0, 3), (3, 3)] {
            let e = block_err(&qd, &qd_ref, r, c);
            assert!(e < 1e-9, "Q_d block ({r},{c}) at x = {x}: {e}");
        }
    }

    #[test]
    fn closed_forms_match_van_loan_on_both_branches() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        // x = |ω|Δt from deep in the series branch, across the switch, to large steps.
        for x in [0.0, 1e-7, 1e-4, 1e-3, 0.02, 0.0999, 0.1001, 0.3, 1.0, 2.5] {
            for dt in [0.005, 0.1, 1.0] {
                check(axis * (x / dt), dt);
            }
        }
    }

    #[test]
    fn series_and_closed_forms_agree_at_the_switch() {
        let dt = 0.01;
        let n = SERIES_BELOW / dt;
        let lo = coefficients(n * (1.0 - 1e-9), dt);
        let hi = coefficients(n * (1.0 + 1e-9), dt);
        for (a, b) in [
            (lo.a1, hi.a1),
            (lo.a2, hi.a2),
            (lo.a3, hi.a3),
            (lo.a4, hi.a4),
            (lo.a5, hi.a5),
        ] {
            assert!(((a - b) / b).abs() < 1e-7, "{a} vs {b}");
        }
    }

    #[test]
    fn theta_is_the_error_transition_of_the_quaternion_step() {
        // Perturb the true attitude by δθ (local frame), propagate both with the same rate, and compare
        // the propagated error with Θ δθ.
        let q = JplQuat::from_yaw_pitch_roll(0.3, 0.5, -0.1);
        let omega = Vector3::new(0.4, -1.1, 0.7);
        let dt = 0.05;
        let dtheta = Vector3::new(1e-6, -2e-6, 0.5e-6);
        let q_true = JplQuat::from_small_angle(&dtheta).mul(&q);
        let a = rotate(&q, &omega, dt);
        let b = rotate(&q_true, &omega, dt);
        let err = b.mul(&a.inverse());
        let err = if err.w < 0.0 { -err.v * 2.0 } else { err.v * 2.0 };
        let (phi, _) = transition(&omega, dt, &NOISE);
        let theta: Matrix3<f64> = phi.fixed_view::<3, 3>(0, 0).into();
        assert!((err - theta * dtheta).norm() < 1e-11, "{err:?}");
    }

    #[test]
    fn block_covariance_product_equals_dense() {
        let omega = Vector3::new(0.4, -1.1, 0.7);
        let (phi, qd) = transition(&omega, 0.01, &NOISE);
        let m = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 });
        let p = m * m.transpose();
        let dense = phi * p * phi.transpose() + qd;
        assert!(rel_err(&propagate_covariance(&p, &phi, &qd), &dense) < 1e-14);
    }

    #[test]
    fn full_state_block_product_equals_dense() {
        let omega = Vector3::new(0.4, -1.1, 0.7);
        let (phi, qd) = transition(&omega, 0.01, &NOISE);
        let mut phi9 = Matrix9::identity();
        phi9.fixed_view_mut::<6, 6>(0, 0).copy_from(&phi);
        let mut qd9 = Matrix9::zeros();
        qd9.fixed_view_mut::<6, 6>(0, 0).copy_from(&qd);
        let m = Matrix9::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 });
        let p = m * m.transpose();
        let dense = phi9 * p * phi9.transpose() + qd9;
        let out = propagate_covariance_full(&p, &phi, &qd);
        assert!((out - dense).abs().max() / dense.abs().max() < 1e-14);
    }
}
