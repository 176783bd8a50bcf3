//! JPL quaternions (Trawny and Roumeliotis, MARS TR 2005-002), the convention of the paper's filter.
//!
//! A [`JplQuat`] `q = [q_v; q4]` is stored vector-first and represents `^L_G q`: it rotates vectors from
//! the global frame G (the staircase frame S on the robot, ENU in the BROAD replay) into the local frame
//! L (the body), `^L p = C(q) ^G p`. Products compose like rotation matrices, `C(q ⊗ p) = C(q) C(p)`.
//!
//! nalgebra's `UnitQuaternion` is Hamilton. The bridge (see `shared/reference/attitude-kf.md`): the JPL
//! `^L_G q` has the same four numbers as the Hamilton `q_GL` (L -> G), so conversions copy components and
//! never invert. Everything that leaves this crate towards other conventions goes through
//! [`JplQuat::to_hamilton_global_from_local`].

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// The skew-symmetric cross-product matrix: `skew(a) b = a × b` (TR eq. 6).
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Wrap an angle into (-π, π], the range in which heading residuals are compared.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

/// A unit quaternion in the JPL convention, `^L_G q`: global-to-local.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JplQuat {
    /// Vector part `k sin(θ/2)`.
    pub v: Vector3<f64>,
    /// Scalar part `cos(θ/2)`.
    pub w: f64,
}

impl Default for JplQuat {
    fn default() -> Self {
        Self::identity()
    }
}

impl JplQuat {
    pub fn identity() -> Self {
        Self {
            v: Vector3::zeros(),
            w: 1.0,
        }
    }

    /// From components in storage order `[x, y, z, w]` (not normalised).
    pub fn new(x: f64, y: f64, z: f64, w: f64) -> Self {
        Self {
            v: Vector3::new(x, y, z),
            w,
        }
    }

    pub fn norm(&self) -> f64 {
        (self.v.norm_squared() + self.w * self.w).sqrt()
    }

    /// Unit length with a non-negative scalar part (the two signs are the same rotation; a fixed
    /// sign keeps logs and comparisons readable).
    pub fn normalized(&self) -> Self {
        let n = self.norm();
        let s = if self.w < 0.0 { -1.0 / n } else { 1.0 / n };
        Self {
            v: self.v * s,
            w: self.w * s,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.w.is_finite() && self.v.iter().all(|x| x.is_finite())
    }

    /// The conjugate, which is the inverse of a unit quaternion.
    pub fn inverse(&self) -> Self {
        Self {
            v: -self.v,
            w: self.w,
        }
    }

    /// JPL product `self ⊗ p = L(self) p`, `L(q) = [[q4 I − ⌊q×⌋, q], [−qᵀ, q4]]` (TR eq. 9).
    #[inline]
    pub fn mul(&self, p: &JplQuat) -> JplQuat {
        JplQuat {
            v: p.v * self.w + self.v * p.w - self.v.cross(&p.v),
            w: self.w * p.w - self.v.dot(&p.v),
        }
    }

    /// `C(q) = (2 q4² − 1) I − 2 q4 ⌊q×⌋ + 2 q qᵀ` (TR eq. 62): maps global vectors into the local frame.
    #[inline]
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        let w = self.w;
        Matrix3::identity() * (2.0 * w * w - 1.0) - skew(&self.v) * (2.0 * w)
            + self.v * self.v.transpose() * 2.0
    }

    /// The quaternion of a global-to-local rotation matrix `C` (any proper rotation).
    pub fn from_rotation_matrix(c: &Matrix3<f64>) -> Self {
        // C_JPL(x,y,z,w) = R_Hamilton(w,x,y,z)ᵀ, and nalgebra's extraction is robust for every angle.
        let r = Rotation3::from_matrix_unchecked(c.transpose());
        Self::from_hamilton_global_from_local(&UnitQuaternion::from_rotation_matrix(&r))
    }

    /// Rotation by the vector `φ` (axis `φ/|φ|`, angle `|φ|`) in this convention:
    /// `[φ/|φ| sin(|φ|/2); cos(|φ|/2)]`, with the series near zero so that tiny steps stay exact.
    #[inline]
    pub fn from_rotation_vector(phi: &Vector3<f64>) -> Self {
        let a2 = phi.norm_squared();
        let (half_sinc, cos_half) = if a2 < 1e-4 {
            // sin(a/2)/a and cos(a/2) to O(a^6): the next terms are below 1e-19 for a < 1e-2, and a
            // gyro step is almost always that small (no sin/cos on the hot path).
            let a4 = a2 * a2;
            (
                0.5 - a2 / 48.0 + a4 / 3840.0 - a4 * a2 / 645_120.0,
                1.0 - a2 / 8.0 + a4 / 384.0 - a4 * a2 / 46_080.0,
            )
        } else {
            let a = a2.sqrt();
            ((0.5 * a).sin() / a, (0.5 * a).cos())
        };
        Self {
            v: phi * half_sinc,
            w: cos_half,
        }
        .normalized()
    }

    /// The error quaternion of a small angle `δθ` (TR reset): `[½δθ; √(1 − ¼|δθ|²)]`, or the normalised
    /// `[½δθ; 1]` when that radicand would be negative.
    pub fn from_small_angle(dtheta: &Vector3<f64>) -> Self {
        let half = dtheta * 0.5;
        let r = 1.0 - half.norm_squared();
        if r >= 0.0 {
            Self { v: half, w: r.sqrt() }
        } else {
            Self { v: half, w: 1.0 }.normalized()
        }
    }

    /// The same numbers as the Hamilton `q_GL` (local -> global), which is what nalgebra and BROAD use.
    pub fn to_hamilton_global_from_local(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::new_normalize(Quaternion::new(self.w, self.v.x, self.v.y, self.v.z))
    }

    /// From a Hamilton `q_GL` (local -> global): the same four numbers, no inversion.
    pub fn from_hamilton_global_from_local(q: &UnitQuaternion<f64>) -> Self {
        Self::new(q.i, q.j, q.k, q.w).normalized()
    }

    /// Yaw, pitch and roll of the body in G: the ZYX Euler angles of `R_GL = Cᵀ`, with pitch made
    /// nose-up positive (the project's convention for a body frame x forward, y left, z up).
    ///
    /// yaw = atan2(R10, R00) (counterclockwise about G's z), pitch = asin(R20) (the forward axis' climb),
    /// roll = atan2(R21, R22) (right-handed about the forward axis: left side up is positive).
    pub fn yaw_pitch_roll(&self) -> (f64, f64, f64) {
        let c = self.rotation_matrix();
        // R = Cᵀ, so R_ij = C_ji.
        let yaw = c[(0, 1)].atan2(c[(0, 0)]);
        let pitch = c[(0, 2)].clamp(-1.0, 1.0).asin();
        let roll = c[(1, 2)].atan2(c[(2, 2)]);
        (yaw, pitch, roll)
    }

    /// Inverse of [`JplQuat::yaw_pitch_roll`]: `R_GL = Rz(yaw) Ry(−pitch) Rx(roll)`.
    pub fn from_yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> Self {
        let r_gl = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -pitch)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), roll);
        Self::from_hamilton_global_from_local(&UnitQuaternion::from_rotation_matrix(&r_gl))
    }

    /// The angle of the rotation `self ⊗ other⁻¹`, in [0, π].
    pub fn angle_to(&self, other: &JplQuat) -> f64 {
        let d = self.mul(&other.inverse());
        2.0 * d.v.norm().atan2(d.w.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(x: f64, y: f64, z: f64, w: f64) -> JplQuat {
        JplQuat::new(x, y, z, w).normalized()
    }

    fn close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) -> bool {
        (a - b).abs().max() < tol
    }

    #[test]
    fn jpl_units_follow_ji_equals_k() {
        // −ij = ji = k: i ⊗ j = −k in JPL.
        let i = JplQuat::new(1.0, 0.0, 0.0, 0.0);
        let j = JplQuat::new(0.0, 1.0, 0.0, 0.0);
        let ij = i.mul(&j);
        assert_eq!((ij.v.x, ij.v.y, ij.v.z, ij.w), (0.0, 0.0, -1.0, 0.0));
        let ji = j.mul(&i);
        assert_eq!((ji.v.x, ji.v.y, ji.v.z, ji.w), (0.0, 0.0, 1.0, 0.0));
    }

    #[test]
    fn products_compose_like_matrices() {
        let a = q(0.1, -0.4, 0.3, 0.8);
        let b = q(-0.7, 0.2, 0.1, 0.3);
        let lhs = a.mul(&b).rotation_matrix();
        let rhs = a.rotation_matrix() * b.rotation_matrix();
        assert!(close(&lhs, &rhs, 1e-14));
    }

    #[test]
    fn inverse_is_identity_under_product() {
        let a = q(0.3, 0.5, -0.2, 0.6);
        let e = a.mul(&a.inverse());
        assert!((e.w - 1.0).abs() < 1e-15 && e.v.norm() < 1e-15);
        assert!(close(
            &a.inverse().rotation_matrix(),
            &a.rotation_matrix().transpose(),
            1e-14
        ));
    }

    #[test]
    fn rotation_matrix_is_global_to_local() {
        // Body yawed +90 deg about G's z: G's x axis appears as −y in the body.
        let body = JplQuat::from_yaw_pitch_roll(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        let x_in_body = body.rotation_matrix() * Vector3::x();
        assert!((x_in_body - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn hamilton_bridge_has_same_numbers_and_reversed_products() {
        let a = q(0.1, -0.4, 0.3, 0.8);
        let b = q(-0.7, 0.2, 0.1, 0.3);
        let ha = a.to_hamilton_global_from_local();
        let hb = b.to_hamilton_global_from_local();
        assert!(close(
            &a.rotation_matrix(),
            &ha.to_rotation_matrix().matrix().transpose(),
            1e-14
        ));
        // JPL a ⊗ b equals Hamilton b * a (same components).
        let jpl = a.mul(&b);
        let ham = hb * ha;
        let back = JplQuat::from_hamilton_global_from_local(&ham);
        assert!(jpl.angle_to(&back) < 1e-14);
        assert!((ham.w - jpl.w).abs() < 1e-14 || (ham.w + jpl.w).abs() < 1e-14);
    }

    #[test]
    fn rotation_matrix_round_trip_at_all_angles() {
        for &(x, y, z, w) in &[
            (0.0, 0.0, 0.0, 1.0),
            (1.0, 0.0, 0.0, 0.0),
            (0.0, 1.0, 0.0, 1e-9),
            (0.5, 0.5, 0.5, -0.5),
            (0.2, -0.9, 0.1, 0.3),
        ] {
            let a = q(x, y, z, w);
            let b = JplQuat::from_rotation_matrix(&a.rotation_matrix());
            assert!(a.angle_to(&b) < 1e-12, "{a:?} -> {b:?}");
        }
    }

    #[test]
    fn euler_round_trip_and_signs() {
        let (yaw, pitch, roll) = (0.4, 0.6, -0.2);
        let a = JplQuat::from_yaw_pitch_roll(yaw, pitch, roll);
        let (y2, p2, r2) = a.yaw_pitch_roll();
        assert!((y2 - yaw).abs() < 1e-13 && (p2 - pitch).abs() < 1e-13 && (r2 - roll).abs() < 1e-13);
        // Nose up: the body's forward axis has a positive global z component.
        let nose_up = JplQuat::from_yaw_pitch_roll(0.0, 0.3, 0.0);
        let fwd_in_g = nose_up.rotation_matrix().transpose() * Vector3::x();
        assert!(fwd_in_g.z > 0.29);
        // Positive roll lifts the left side.
        let left_up = JplQuat::from_yaw_pitch_roll(0.0, 0.0, 0.3);
        let left_in_g = left_up.rotation_matrix().transpose() * Vector3::y();
        assert!(left_in_g.z > 0.29);
    }

    #[test]
    fn rotation_vector_matches_matrix_exponential_and_small_series() {
        for phi in [
            Vector3::new(0.3, -0.2, 0.9),
            Vector3::new(1e-6, 2e-6, -1e-6),
            Vector3::zeros(),
        ] {
            let c = JplQuat::from_rotation_vector(&phi).rotation_matrix();
            // JPL: the rotation of the frame by φ maps vectors by exp(−⌊φ×⌋).
            let expected = Rotation3::new(-phi).into_inner();
            assert!(close(&c, &expected, 1e-14), "{phi:?}");
        }
    }

    #[test]
    fn small_angle_error_quaternion_is_unit_and_first_order() {
        let d = Vector3::new(0.01, -0.02, 0.005);
        let e = JplQuat::from_small_angle(&d);
        assert!((e.norm() - 1.0).abs() < 1e-15);
        // C(δq) ≈ I − ⌊δθ×⌋.
        assert!(close(
            &e.rotation_matrix(),
            &(Matrix3::identity() - skew(&d)),
            5e-4
        ));
        let big = JplQuat::from_small_angle(&Vector3::new(3.0, 0.0, 0.0));
        assert!((big.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.1 - 4.0 * PI) - 0.1).abs() < 1e-12);
    }
}
