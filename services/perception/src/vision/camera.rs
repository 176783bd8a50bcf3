//! The pinhole camera pitched down from the body's x axis, and the exact mapping from a stair edge
//! in the image to the robot's heading (paper eq. 1).
//!
//! Camera frame: x right, y down, z along the optical axis, which is pitched down by beta from the
//! body's x axis. Normalised image coordinates `x = (u - cx) / f`, `y = (v - cy) / f`.
//!
//! Derivation. The paper assumes the body plane parallel to the plane of the stair edges. In the
//! body frame the flight's axis then points at `-theta` and the stair edges run along
//! `e = (sin theta, cos theta, 0)`; in camera coordinates `e_c = (-cos theta, -sin theta sin beta,
//! sin theta cos beta)`. All edges share the vanishing point `e_c / e_c.z` =
//! `(-cot theta / cos beta, -tan beta)`, which lies on the body plane's horizon `y = -tan beta`.
//! An image line `y = k x + y_m` meets that horizon at `x = (-tan beta - y_m) / k`, so
//!
//! ```text
//!     tan theta = k / (cos beta * (y_m - y0)),   y0 = -tan beta   (normalised), i.e.
//!     theta = atan( f k / (cos beta (v_m - v0)) ),  v0 = cy - f tan beta,  v_m = v at u = cx  (pixels)
//! ```
//!
//! with `k = dv/du` the edge's slope in the image (pixel slope = normalised slope). For a level
//! camera (beta = 0) this is the paper's `theta = atan(-k / (y_m - y0))` in normalised coordinates
//! (f = 1), y0 being the projection centre's y coordinate, up to the sign: written with the image
//! y axis pointing up, the paper's expression equals minus our heading, i.e. the paper counts the
//! heading clockwise (the magnitude is identical; `level_camera_reduces_to_the_papers_formula`
//! checks it). With our pitched camera y0
//! becomes the horizon row and a factor cos(beta) appears. The mapping needs no camera height and
//! holds for any line along `e` (nosings and the concave tread-riser corners alike), because it uses
//! only the vanishing point. The edge's uncertainty is the paper's `sigma = 1 / y_m^2` with y_m
//! measured from the horizon in normalised units, `y_n = cos beta (v_m - v0) / f`: edges near the
//! horizon are far away and say little.

/// What the vision algorithm needs to know about the camera (from `config/robot.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub width: usize,
    pub height: usize,
    pub focal_px: f64,
    /// Principal point (the image centre).
    pub cx: f64,
    pub cy: f64,
    /// Pitch of the optical axis below the body's x axis, rad.
    pub pitch_down_rad: f64,
    /// Height of the camera above the body (track) plane, which the stair nosings touch, m.
    pub height_m: f64,
    /// How far the camera sits ahead of the robot's centre, m.
    pub forward_m: f64,
}

impl CameraModel {
    pub fn from_robot(camera: &stair_config::robot::Camera) -> Self {
        Self {
            width: camera.width_px as usize,
            height: camera.height_px as usize,
            focal_px: camera.focal_length_px,
            cx: (camera.width_px as f64 - 1.0) / 2.0,
            cy: (camera.height_px as f64 - 1.0) / 2.0,
            pitch_down_rad: camera.pitch_down_deg.to_radians(),
            height_m: camera.height_m,
            forward_m: camera.forward_m,
        }
    }

    /// Row of the body plane's horizon at the principal column, v0 = cy - f tan(beta).
    pub fn horizon_row(&self) -> f64 {
        self.cy - self.focal_px * self.pitch_down_rad.tan()
    }

    /// Normalised distance below the horizon of the line's point at the principal column:
    /// y_n = cos(beta) (v_m - v0) / f.
    pub fn below_horizon(&self, v_at_centre: f64) -> f64 {
        self.pitch_down_rad.cos() * (v_at_centre - self.horizon_row()) / self.focal_px
    }

    /// Heading implied by an image line of slope `k = dv/du` crossing the principal column at row
    /// `v_at_centre` (see the module's derivation).
    pub fn heading_of_line(&self, k: f64, v_at_centre: f64) -> f64 {
        (k / self.below_horizon(v_at_centre)).atan()
    }

    /// Back-project a pixel onto the body plane (the nosings' plane, `height_m` below the camera):
    /// body-frame (x forward, y left) position relative to the robot's centre, or `None` at or
    /// above the horizon.
    pub fn to_body_plane(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let (x, y) = ((u - self.cx) / self.focal_px, (v - self.cy) / self.focal_px);
        let (sb, cb) = self.pitch_down_rad.sin_cos();
        let q = y * cb + sb;
        if q <= 1e-9 {
            return None;
        }
        let forward = self.height_m * (cb - y * sb) / q;
        let left = -x * self.height_m / q;
        Some((forward + self.forward_m, left))
    }

    /// Project a body-frame point (relative to the robot's centre, z up from the body plane) into
    /// the image, or `None` behind the camera. The inverse of [`Self::to_body_plane`] for z = 0.
    pub fn project(&self, body: [f64; 3]) -> Option<(f64, f64)> {
        let (px, py, pz) = (body[0] - self.forward_m, body[1], body[2] - self.height_m);
        let (sb, cb) = self.pitch_down_rad.sin_cos();
        let zc = px * cb - pz * sb;
        if zc <= 1e-9 {
            return None;
        }
        let xc = -py;
        let yc = -px * sb - pz * cb;
        Some((
            self.cx + self.focal_px * xc / zc,
            self.cy + self.focal_px * yc / zc,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            focal_px: 500.0,
            cx: 319.5,
            cy: 239.5,
            pitch_down_rad: 15f64.to_radians(),
            height_m: 0.2,
            forward_m: 0.25,
        }
    }

    #[test]
    fn heading_formula_recovers_the_heading_of_projected_stair_edges() {
        let cam = camera();
        for theta_deg in [-40.0f64, -10.0, 0.0, 3.0, 25.0, 44.0] {
            let theta = theta_deg.to_radians();
            // A nosing line in the body plane (z = 0), s metres ahead along the flight's axis.
            for s in [0.6, 1.0, 2.5] {
                let axis = (theta.cos(), -theta.sin());
                let e = (theta.sin(), theta.cos());
                let p = |t: f64| [s * axis.0 + t * e.0, s * axis.1 + t * e.1, 0.0];
                let (Some(a), Some(b)) = (cam.project(p(-0.3)), cam.project(p(0.3))) else {
                    panic!("visible")
                };
                let k = (b.1 - a.1) / (b.0 - a.0);
                let v_m = a.1 + k * (cam.cx - a.0);
                let got = cam.heading_of_line(k, v_m).to_degrees();
                assert!((got - theta_deg).abs() < 1e-9, "theta {theta_deg} s {s}: {got}");
                // Back-projection inverts the projection.
                let (x, y) = cam.to_body_plane(a.0, a.1).unwrap();
                assert!((x - p(-0.3)[0]).abs() < 1e-9 && (y - p(-0.3)[1]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_line_below_the_body_plane_gives_the_same_heading() {
        // The concave tread/riser corner lies below the nosing plane: same vanishing point.
        let cam = camera();
        let theta = 12f64.to_radians();
        let (axis, e) = ((theta.cos(), -theta.sin()), (theta.sin(), theta.cos()));
        let p = |t: f64| [1.4 * axis.0 + t * e.0, 1.4 * axis.1 + t * e.1, -0.13];
        let (a, b) = (cam.project(p(-0.4)).unwrap(), cam.project(p(0.4)).unwrap());
        let k = (b.1 - a.1) / (b.0 - a.0);
        let got = cam.heading_of_line(k, a.1 + k * (cam.cx - a.0));
        assert!((got - theta).abs() < 1e-9);
    }

    #[test]
    fn level_camera_reduces_to_the_papers_formula() {
        let mut cam = camera();
        cam.pitch_down_rad = 0.0;
        assert_eq!(cam.horizon_row(), cam.cy);
        // theta = atan(f k / (y_m - y0)): with image y up and f = 1 this is atan(-k / (y_m - y0)).
        let (k, v_m) = (0.1, 300.0);
        let paper = (-(-k) / (-(v_m - cam.cy) / cam.focal_px)).atan();
        assert!((cam.heading_of_line(k, v_m) + paper).abs() < 1e-12);
        assert!(cam.to_body_plane(100.0, cam.cy - 1.0).is_none());
    }
}
