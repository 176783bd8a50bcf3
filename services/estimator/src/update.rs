//! Measurement models and the error-state update (TR section 1.6; `attitude-kf.md` §1.6).
//!
//! Every model linearises about the current estimate with the error `δθ` in the LOCAL (body) frame,
//! `C(q) ≈ (I − ⌊δθ×⌋) C(q̂)`, the one error frame used everywhere in this crate. The update is the
//! standard EKF step with the Joseph form, a Mahalanobis (χ²) gate, and the multiplicative reset
//! `q̂⁺ = δq̂ ⊗ q̂⁻`, `b̂⁺ = b̂⁻ + Δb̂`, `v̂⁺ = v̂⁻ + δv̂`. The error state is `[δθ; Δb; δv]` (9): the
//! body's velocity in the global frame is part of it (see `state`, the tilt sensor's velocity).

use nalgebra::{Matrix3, RowVector3, SMatrix, SVector, Vector3};

use crate::propagation::Matrix9;
use crate::quat::{JplQuat, skew, wrap_angle};

/// A measurement linearised about the current estimate: residual `r = z − h(x̂)`, Jacobian `H` on
/// `[δθ; Δb; δv]`, and noise covariance `R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linearised<const M: usize> {
    pub residual: SVector<f64, M>,
    pub h: SMatrix<f64, M, 9>,
    pub r: SMatrix<f64, M, M>,
}

/// The result of a gate check: the Mahalanobis distance squared of the residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    pub mahalanobis_sq: f64,
}

/// Why an update was not applied by [`apply`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateError {
    /// `H P Hᵀ + R` is not positive definite (a broken R or P): nothing was changed.
    SingularInnovation,
    /// The residual is further from the prediction than the gate allows.
    Gated(Innovation),
}

/// The nominal state an update corrects: attitude `^B_G q̄`, gyro bias (rad/s) and velocity in G (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nominal {
    pub q: JplQuat,
    pub bias: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

/// Gate and apply one linearised measurement to `(x, P)`.
///
/// `gate` is the χ² threshold on `rᵀ S⁻¹ r` (its degrees of freedom are the measurement's); `None`
/// applies without gating. On success the nominal state and covariance are updated in place (P in
/// Joseph form, symmetrised).
pub fn apply<const M: usize>(
    x: &mut Nominal,
    p: &mut Matrix9,
    m: &Linearised<M>,
    gate: Option<f64>,
) -> Result<Innovation, UpdateError> {
    apply_robust(x, p, m, gate, None)
}

/// [`apply`] with the measurement noise adapted to the innovation: when `rᵀ S⁻¹ r` exceeds
/// `inflate_above`, R is scaled by `d² / inflate_above` before the update.
///
/// Why: a residual far beyond what R explains says R was wrong for this sample (a tilt sensor read
/// during an acceleration, a disturbance that its own noise figure cannot know of), not that the
/// sample is worthless. Scaling R makes the correction grow only like `1/d` beyond the threshold, so
/// a wild sample barely moves the state, while a filter that really drifted is still pulled back a
/// little by every sample instead of refusing them all (the hard gate's lock-out). The gate, when
/// given, is checked against the nominal `d²`.
pub fn apply_robust<const M: usize>(
    x: &mut Nominal,
    p: &mut Matrix9,
    m: &Linearised<M>,
    gate: Option<f64>,
    inflate_above: Option<f64>,
) -> Result<Innovation, UpdateError> {
    let hp = m.h * *p; // M x 6
    let hph = hp * m.h.transpose();
    let s = hph + m.r;
    let chol = s.cholesky().ok_or(UpdateError::SingularInnovation)?;
    let s_inv_r = chol.solve(&m.residual);
    let d2 = m.residual.dot(&s_inv_r);
    let innovation = Innovation { mahalanobis_sq: d2 };
    if !d2.is_finite() {
        return Err(UpdateError::SingularInnovation);
    }
    if let Some(g) = gate
        && d2 > g
    {
        return Err(UpdateError::Gated(innovation));
    }
    let (chol, r) = match inflate_above {
        Some(c) if c > 0.0 && d2 > c => {
            let r = m.r * (d2 / c);
            let chol = (hph + r).cholesky().ok_or(UpdateError::SingularInnovation)?;
            (chol, r)
        }
        _ => (chol, m.r),
    };
    // K = P Hᵀ S⁻¹ = (S⁻¹ H P)ᵀ since P and S are symmetric.
    let k: SMatrix<f64, 9, M> = chol.solve(&hp).transpose();
    let dx = k * m.residual;
    let i_kh = Matrix9::identity() - k * m.h;
    let joseph = i_kh * *p * i_kh.transpose() + k * r * k.transpose();
    *p = (joseph + joseph.transpose()) * 0.5;
    let dtheta = Vector3::new(dx[0], dx[1], dx[2]);
    x.q = JplQuat::from_small_angle(&dtheta).mul(&x.q).normalized();
    x.bias += Vector3::new(dx[3], dx[4], dx[5]);
    x.velocity += Vector3::new(dx[6], dx[7], dx[8]);
    Ok(innovation)
}

/// Pads a 1x3 or Mx3 attitude Jacobian with zeros on the bias and velocity blocks.
fn pad<const M: usize>(h_theta: &SMatrix<f64, M, 3>) -> SMatrix<f64, M, 9> {
    let mut h = SMatrix::<f64, M, 9>::zeros();
    h.fixed_view_mut::<M, 3>(0, 0).copy_from(h_theta);
    h
}

/// The body's velocity in G measured as `measured` with variance `variance` per axis:
/// `H = [0, 0, I]`. The tilt fusion uses it as its bounded-velocity pseudo-measurement.
pub fn velocity(estimate: &Vector3<f64>, measured: &Vector3<f64>, variance: f64) -> Linearised<3> {
    let mut h = SMatrix::<f64, 3, 9>::zeros();
    h.fixed_view_mut::<3, 3>(0, 6).copy_from(&Matrix3::identity());
    Linearised {
        residual: measured - estimate,
        h,
        r: Matrix3::identity() * variance,
    }
}

/// Gravity direction from a 3-axis accelerometer: `z = a/|a| ≈ C(q) e_up`, `H = [⌊(Ĉ e_up)×⌋, 0]`.
///
/// `Π = I3` (attitude-kf.md): a unit-vector residual has 2 effective degrees of freedom (its radial
/// component is second order), which is what the caller's gate threshold should assume.
pub fn gravity_direction(q: &JplQuat, measured_up_in_body: &Vector3<f64>, sigma_rad: f64) -> Linearised<3> {
    let predicted = q.rotation_matrix() * Vector3::z();
    Linearised {
        residual: measured_up_in_body - predicted,
        h: pad(&skew(&predicted)),
        r: Matrix3::identity() * (sigma_rad * sigma_rad),
    }
}

/// Predicted inclinometer angles: pitch `asin(u_x)` (nose up) and roll `atan2(u_y, u_z)` of the up
/// vector `u = Ĉ e_up` seen in the body, the same angles as [`JplQuat::yaw_pitch_roll`].
pub fn predicted_tilt_angles(q: &JplQuat) -> (f64, f64) {
    let u = q.rotation_matrix() * Vector3::z();
    (u.x.clamp(-1.0, 1.0).asin(), u.y.atan2(u.z))
}

/// Pitch and roll from a 2-axis inclinometer. H is the Jacobian of the two angles through
/// `u = C e_up`: `dh/du · ⌊u×⌋`. Returns `None` where the angles are singular (pitch at ±90°).
pub fn tilt_angles(
    q: &JplQuat,
    pitch: f64,
    roll: f64,
    var_pitch: f64,
    var_roll: f64,
) -> Option<Linearised<2>> {
    let u = q.rotation_matrix() * Vector3::z();
    let cos_pitch_sq = 1.0 - u.x * u.x;
    let yz = u.y * u.y + u.z * u.z;
    if cos_pitch_sq < 1e-6 || yz < 1e-6 {
        return None;
    }
    let (p_hat, r_hat) = (u.x.clamp(-1.0, 1.0).asin(), u.y.atan2(u.z));
    let dpitch_du = RowVector3::new(1.0 / cos_pitch_sq.sqrt(), 0.0, 0.0);
    let droll_du = RowVector3::new(0.0, u.z / yz, -u.y / yz);
    let mut j = SMatrix::<f64, 2, 3>::zeros();
    j.set_row(0, &dpitch_du);
    j.set_row(1, &droll_du);
    // δu = −δθ × u = ⌊u×⌋ δθ.
    let h_theta = j * skew(&u);
    Some(Linearised {
        residual: SVector::<f64, 2>::new(pitch - p_hat, wrap_angle(roll - r_hat)),
        h: pad(&h_theta),
        r: SMatrix::<f64, 2, 2>::new(var_pitch, 0.0, 0.0, var_roll),
    })
}

/// What a heading measurement measures (both relative to the staircase's x axis, counterclockwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingModel {
    /// ψ = atan2(R10, R00) of `R_GL`: the ZYX yaw of the body (the reference's model, with the tan θ
    /// terms). This is also BROAD's "heading" (yaw about ENU up).
    Yaw,
    /// The direction of the staircase's y axis as seen in the body's x-y plane, `atan2(m_x, m_y)` with
    /// `m = C e_y`: what a laser scanning in the body plane sees of walls along the flight, and what the
    /// vision stair edges (lines along S's y, in a plane parallel to the body) give. It equals
    /// `atan(tan ψ cos θ)` at zero roll, so it differs from [`HeadingModel::Yaw`] on a slope.
    BodyPlane,
}

/// Predicted heading under `model`, or `None` where that heading is undefined.
pub fn predicted_heading(q: &JplQuat, model: HeadingModel) -> Option<f64> {
    let c = q.rotation_matrix();
    match model {
        HeadingModel::Yaw => {
            let (r00, r10) = (c[(0, 0)], c[(0, 1)]);
            (r00 * r00 + r10 * r10 > 1e-12).then(|| r10.atan2(r00))
        }
        HeadingModel::BodyPlane => {
            let m = c * Vector3::y();
            (m.x * m.x + m.y * m.y > 1e-12).then(|| m.x.atan2(m.y))
        }
    }
}

/// A heading measurement linearised about `q`. Returns `None` when the heading is ill-conditioned:
/// the horizontal part of the vector it is read from is below `min_horizontal` (for [`HeadingModel::Yaw`]
/// that is cos(pitch); beyond it the tan θ terms explode and the linearisation fails).
pub fn heading(
    q: &JplQuat,
    measured: f64,
    variance: f64,
    model: HeadingModel,
    min_horizontal: f64,
) -> Option<Linearised<1>> {
    let c = q.rotation_matrix();
    let min_sq = min_horizontal * min_horizontal;
    let (predicted, h_theta) = match model {
        HeadingModel::Yaw => {
            // R = Cᵀ. With a global-frame error, dψ = δθ_Gz − R20 (R00 δθ_Gx + R10 δθ_Gy)/(R00² + R10²),
            // which is [tanθ cosψ, tanθ sinψ, 1] for ZYX pitch θ; δθ_G = R δθ_L.
            let (r00, r10, r20) = (c[(0, 0)], c[(0, 1)], c[(0, 2)]);
            let h2 = r00 * r00 + r10 * r10;
            if h2 < min_sq {
                return None;
            }
            let h_global = RowVector3::new(-r20 * r00 / h2, -r20 * r10 / h2, 1.0);
            (r10.atan2(r00), h_global * c.transpose())
        }
        HeadingModel::BodyPlane => {
            let m = c * Vector3::y();
            let h2 = m.x * m.x + m.y * m.y;
            if h2 < min_sq {
                return None;
            }
            let dh_dm = RowVector3::new(m.y / h2, -m.x / h2, 0.0);
            (m.x.atan2(m.y), dh_dm * skew(&m))
        }
    };
    Some(Linearised {
        residual: SVector::<f64, 1>::new(wrap_angle(measured - predicted)),
        h: pad(&SMatrix::<f64, 1, 3>::from(h_theta)),
        r: SMatrix::<f64, 1, 1>::new(variance),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finite-difference Jacobian of `f(q)` with respect to the local error `δθ`.
    fn numeric_jacobian<const M: usize>(
        q: &JplQuat,
        f: impl Fn(&JplQuat) -> SVector<f64, M>,
        wrap: bool,
    ) -> SMatrix<f64, M, 3> {
        let eps = 1e-6;
        let mut j = SMatrix::<f64, M, 3>::zeros();
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = eps;
            let plus = f(&JplQuat::from_small_angle(&d).mul(q));
            let minus = f(&JplQuat::from_small_angle(&-d).mul(q));
            let mut col = (plus - minus) / (2.0 * eps);
            if wrap {
                col = col.map(|x| wrap_angle(x * 2.0 * eps) / (2.0 * eps));
            }
            j.set_column(k, &col);
        }
        j
    }

    fn attitudes() -> Vec<JplQuat> {
        vec![
            JplQuat::identity(),
            JplQuat::from_yaw_pitch_roll(0.3, 0.6, -0.2), // on stairs: pitch 34°
            JplQuat::from_yaw_pitch_roll(-2.9, -0.4, 0.5), // near the ±π wrap of heading
            JplQuat::from_yaw_pitch_roll(1.2, 1.2, 0.9),  // steep
            JplQuat::new(0.3, -0.5, 0.6, 0.2).normalized(), // arbitrary
        ]
    }

    #[test]
    fn gravity_jacobian_matches_finite_differences() {
        for q in attitudes() {
            let lin = gravity_direction(&q, &Vector3::z(), 0.01);
            let num = numeric_jacobian(&q, |x| x.rotation_matrix() * Vector3::z(), false);
            let h: SMatrix<f64, 3, 3> = lin.h.fixed_view::<3, 3>(0, 0).into();
            assert!((h - num).abs().max() < 1e-8, "{q:?}");
            assert!(lin.h.fixed_view::<3, 6>(0, 3).abs().max() == 0.0);
        }
    }

    #[test]
    fn tilt_angle_jacobian_matches_finite_differences() {
        for q in attitudes() {
            let (p, r) = predicted_tilt_angles(&q);
            let lin = tilt_angles(&q, p, r, 1e-4, 1e-4).unwrap();
            let num = numeric_jacobian(
                &q,
                |x| {
                    let (p, r) = predicted_tilt_angles(x);
                    SVector::<f64, 2>::new(p, r)
                },
                true,
            );
            let h: SMatrix<f64, 2, 3> = lin.h.fixed_view::<2, 3>(0, 0).into();
            assert!((h - num).abs().max() < 1e-7, "{q:?}: {h} vs {num}");
            assert!(lin.residual.norm() < 1e-12);
            let (_, pitch, roll) = q.yaw_pitch_roll();
            assert!((p - pitch).abs() < 1e-12 && (r - roll).abs() < 1e-12);
        }
    }

    #[test]
    fn heading_jacobians_match_finite_differences_both_models() {
        for model in [HeadingModel::Yaw, HeadingModel::BodyPlane] {
            for q in attitudes() {
                let Some(lin) = heading(&q, 0.0, 1e-4, model, 0.05) else {
                    panic!("{model:?} ill-conditioned at {q:?}");
                };
                let num = numeric_jacobian(
                    &q,
                    |x| SVector::<f64, 1>::new(predicted_heading(x, model).unwrap()),
                    true,
                );
                let h: SMatrix<f64, 1, 3> = lin.h.fixed_view::<1, 3>(0, 0).into();
                assert!((h - num).abs().max() < 1e-7, "{model:?} {q:?}: {h} vs {num}");
            }
        }
    }

    #[test]
    fn yaw_jacobian_has_the_tan_pitch_terms_on_stairs() {
        // Yawed 0.2 rad and pitched 35° nose up: dψ/dδθ_G = [tanθ cosψ, tanθ sinψ, 1] with the ZYX
        // pitch θ = −35°, so the flat-ground H = [0 0 1] would be wrong by tan 35° ≈ 0.70.
        let (psi, pitch): (f64, f64) = (0.2, 35f64.to_radians());
        let q = JplQuat::from_yaw_pitch_roll(psi, pitch, 0.0);
        let lin = heading(&q, psi, 1e-4, HeadingModel::Yaw, 0.05).unwrap();
        let r_gl = q.rotation_matrix().transpose();
        let h_local = RowVector3::new(lin.h[0], lin.h[1], lin.h[2]);
        let h_global = h_local * r_gl.transpose();
        let t = (-pitch).tan();
        let expected = RowVector3::new(t * psi.cos(), t * psi.sin(), 1.0);
        assert!((h_global - expected).norm() < 1e-12, "{h_global} vs {expected}");
    }

    #[test]
    fn body_plane_heading_is_atan_tan_psi_cos_theta() {
        let (psi, pitch): (f64, f64) = (0.3, 0.6);
        let q = JplQuat::from_yaw_pitch_roll(psi, pitch, 0.0);
        let h = predicted_heading(&q, HeadingModel::BodyPlane).unwrap();
        assert!((h - (psi.tan() * pitch.cos()).atan()).abs() < 1e-12);
        assert!((predicted_heading(&q, HeadingModel::Yaw).unwrap() - psi).abs() < 1e-12);
    }

    #[test]
    fn heading_is_refused_where_ill_conditioned() {
        let q = JplQuat::from_yaw_pitch_roll(0.1, 89.5f64.to_radians(), 0.0);
        assert!(heading(&q, 0.1, 1e-4, HeadingModel::Yaw, 0.1).is_none());
        assert!(heading(&q, 0.1, 1e-4, HeadingModel::Yaw, 0.001).is_some());
    }

    fn nominal(q: JplQuat) -> Nominal {
        Nominal {
            q,
            bias: Vector3::zeros(),
            velocity: Vector3::zeros(),
        }
    }

    #[test]
    fn update_moves_toward_measurement_and_shrinks_covariance() {
        let mut x = nominal(JplQuat::from_yaw_pitch_roll(0.0, 0.1, 0.0));
        let mut p = Matrix9::identity() * 1e-2;
        let lin = heading(&x.q, 0.05, 1e-4, HeadingModel::Yaw, 0.1).unwrap();
        let before = p;
        let inn = apply(&mut x, &mut p, &lin, Some(10.0)).unwrap();
        let (yaw, _, _) = x.q.yaw_pitch_roll();
        assert!(yaw > 0.045 && yaw < 0.05, "{yaw}");
        assert!(inn.mahalanobis_sq > 0.0);
        assert!(p[(2, 2)] < before[(2, 2)]);
        assert!(p.cholesky().is_some());
    }

    #[test]
    fn gate_rejects_outlier_without_touching_state() {
        let mut x = nominal(JplQuat::identity());
        let mut p = Matrix9::identity() * 1e-4;
        let lin = heading(&x.q, 0.5, 1e-4, HeadingModel::Yaw, 0.1).unwrap();
        let (x0, p0) = (x, p);
        let e = apply(&mut x, &mut p, &lin, Some(10.0)).unwrap_err();
        assert!(matches!(e, UpdateError::Gated(i) if i.mahalanobis_sq > 1000.0));
        assert_eq!((x, p), (x0, p0));
    }

    #[test]
    fn inflation_bounds_the_pull_of_a_far_residual() {
        // Beyond the threshold the correction shrinks like 1/d: a residual 10x further moves the
        // state less than the one at the threshold, yet it still moves it (no lock-out).
        let pull = |residual: f64| {
            let mut x = nominal(JplQuat::identity());
            let mut p = Matrix9::identity() * 1e-4;
            let lin = heading(&x.q, residual, 1e-4, HeadingModel::Yaw, 0.1).unwrap();
            let inn = apply_robust(&mut x, &mut p, &lin, None, Some(4.0)).unwrap();
            (x.q.yaw_pitch_roll().0, inn.mahalanobis_sq)
        };
        let (near, d2) = pull(0.02); // d² = 0.02² / 2e-4 = 2: below the threshold, the plain update
        assert!(
            (d2 - 2.0).abs() < 1e-9 && (near - 0.01).abs() < 1e-6,
            "{near} {d2}"
        );
        let (at, _) = pull((8e-4f64).sqrt()); // d² = 4
        let (far, _) = pull(10.0 * (8e-4f64).sqrt()); // d² = 400
        assert!(far > 0.0 && far < at, "{far} vs {at}");
        let mut x = nominal(JplQuat::identity());
        let mut p = Matrix9::identity() * 1e-4;
        let lin = heading(&x.q, 0.3, 1e-4, HeadingModel::Yaw, 0.1).unwrap();
        apply_robust(&mut x, &mut p, &lin, None, Some(4.0)).unwrap();
        assert!(p.cholesky().is_some());
    }

    #[test]
    fn a_velocity_measurement_corrects_the_velocity_and_what_correlates_with_it() {
        let mut x = nominal(JplQuat::identity());
        let mut p = Matrix9::identity() * 1e-2;
        // The velocity error correlated with the pitch-axis attitude error (a tilt error integrates
        // into velocity through gravity).
        p[(1, 6)] = 5e-3;
        p[(6, 1)] = 5e-3;
        let lin = velocity(&x.velocity, &Vector3::new(0.1, 0.0, 0.0), 1e-2);
        apply(&mut x, &mut p, &lin, None).unwrap();
        assert!((x.velocity.x - 0.05).abs() < 1e-12, "{}", x.velocity.x);
        assert!(x.q.v.y.abs() > 1e-3, "the correlated attitude moved too");
        assert!(p[(6, 6)] < 1e-2 && p.cholesky().is_some());
    }
}
