//! Sensor models. Each produces plain values in the units and resolution the device reports
//! (gyro counts, tilt in 0.1 deg, laser millimetres with the LMS no-echo code, 8-bit pixels), so the
//! wire-level device emulation can encode them byte for byte later. All noise is seeded.

pub mod camera;
pub mod gyro;
pub mod laser;
mod raster;
pub mod tilt;

use nalgebra::{Rotation3, Vector3};

/// Pose of the body in S: `position` of O and `rotation` R_SB (body -> S).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: Rotation3<f64>,
    pub position: Vector3<f64>,
}

impl Pose {
    /// A body-fixed point (metres, body frame from O) in S.
    pub fn point(&self, body: &Vector3<f64>) -> Vector3<f64> {
        self.position + self.rotation * body
    }
}

/// Pitch (nose up positive) and roll (left side up positive) of a body orientation, rad:
/// pitch = asin(x_B . z_S), roll = atan2(y_B . z_S, z_B . z_S).
pub fn pitch_roll(r: &Rotation3<f64>) -> (f64, f64) {
    let m = r.matrix();
    let (xz, yz, zz) = (m[(2, 0)], m[(2, 1)], m[(2, 2)]);
    (xz.clamp(-1.0, 1.0).asin(), yz.atan2(zz))
}
