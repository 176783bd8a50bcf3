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

use nalgebra::{Matrix3, Vector3};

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

    /// Rotation taking body-frame vectors (x forward, y left, z up) into the camera frame.
    fn body_to_camera(&self) -> Matrix3<f64> {
        let (sb, cb) = self.pitch_down_rad.sin_cos();
        Matrix3::new(0.0, -1.0, 0.0, -sb, 0.0, -cb, cb, 0.0, -sb)
    }

    /// The body-frame direction (pointing left) of the stair edge seen as the image line of slope
    /// `k` crossing the principal column at row `v_at_centre`, given that the edge lies in a plane
    /// of body-frame normal `normal` (the nosings' plane, [`super::plane::NosingPlane`]): the
    /// intersection of that plane's direction with the plane through the projection centre and the
    /// image line. `None` when the two are parallel.
    ///
    /// In normalised coordinates the image line through `(0, y_m)` and `(1, y_m + k)` spans a plane
    /// of camera-frame normal `(0, y_m, 1) x (1, y_m + k, 1) = (-k, 1, -y_m)`. With `normal` the
    /// body's z axis, `atan2(m_x, m_y)` of the result is [`Self::heading_of_line`] exactly.
    pub fn edge_direction(&self, k: f64, v_at_centre: f64, normal: &Vector3<f64>) -> Option<Vector3<f64>> {
        let y_m = (v_at_centre - self.cy) / self.focal_px;
        let line_plane = self.body_to_camera().transpose() * Vector3::new(-k, 1.0, -y_m);
        let m = line_plane.cross(normal);
        let norm = m.norm();
        if !norm.is_finite() || norm < 1e-9 {
            return None;
        }
        Some(if m.y < 0.0 { -m / norm } else { m / norm })
    }

    /// Where the projection centre is in the body frame (relative to the robot's centre).
    fn centre_in_body(&self) -> Vector3<f64> {
        Vector3::new(self.forward_m, 0.0, self.height_m)
    }

    /// Intersect a pixel's ray with the plane through the robot's centre (the body origin, on the
    /// nosings) of body-frame normal `normal`: the body-frame point, or `None` when the ray misses
    /// the plane ahead of the camera. With `normal` the body's z axis this is
    /// [`Self::to_body_plane`].
    pub fn to_plane(&self, u: f64, v: f64, normal: &Vector3<f64>) -> Option<Vector3<f64>> {
        let ray_c = Vector3::new((u - self.cx) / self.focal_px, (v - self.cy) / self.focal_px, 1.0);
        let ray = self.body_to_camera().transpose() * ray_c;
        let centre = self.centre_in_body();
        let along = normal.dot(&ray);
        if along.abs() < 1e-12 {
            return None;
        }
        let t = -normal.dot(&centre) / along;
        (t > 1e-9).then(|| centre + t * ray)
    }

    /// Back-project a pixel onto the body plane (the nosings' plane, `height_m` below the camera):
    /// body-frame (x forward, y left) position relative to the robot's centre, or `None` at or
    /// above the horizon.
    pub fn to_body_plane(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        self.to_plane(u, v, &Vector3::z()).map(|p| (p.x, p.y))
    }

    /// Project a body-frame point (relative to the robot's centre, z up from the body plane) into
    /// the image, or `None` behind the camera. The inverse of [`Self::to_body_plane`] for z = 0.
    pub fn project(&self, body: [f64; 3]) -> Option<(f64, f64)> {
        let q = self.body_to_camera() * (Vector3::from(body) - self.centre_in_body());
        (q.z > 1e-9).then(|| {
            (
                self.cx + self.focal_px * q.x / q.z,
                self.cy + self.focal_px * q.y / q.z,
            )
        })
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

    /// The image line of a stair edge through `p(t)` (body-frame points), as (k, v_m).
    fn image_line(cam: &CameraModel, p: impl Fn(f64) -> [f64; 3]) -> (f64, f64) {
        let (a, b) = (cam.project(p(-0.3)).unwrap(), cam.project(p(0.3)).unwrap());
        let k = (b.1 - a.1) / (b.0 - a.0);
        (k, a.1 + k * (cam.cx - a.0))
    }

    #[test]
    fn edge_direction_under_the_body_plane_assumption_is_the_papers_heading() {
        let cam = camera();
        for theta_deg in [-40.0f64, -3.0, 0.0, 17.0, 44.0] {
            let theta = theta_deg.to_radians();
            let (axis, e) = ((theta.cos(), -theta.sin()), (theta.sin(), theta.cos()));
            let (k, v_m) = image_line(&cam, |t| [1.2 * axis.0 + t * e.0, 1.2 * axis.1 + t * e.1, 0.0]);
            let m = cam.edge_direction(k, v_m, &Vector3::z()).unwrap();
            assert!((m.x.atan2(m.y) - cam.heading_of_line(k, v_m)).abs() < 1e-12);
        }
        let p = cam.to_plane(200.0, 400.0, &Vector3::z()).unwrap();
        let (x, y) = cam.to_body_plane(200.0, 400.0).unwrap();
        assert!((p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12 && p.z.abs() < 1e-12);
    }

    #[test]
    fn edges_seen_from_a_body_rolled_on_the_nosings_give_the_true_heading_in_their_plane() {
        use nalgebra::Rotation3;
        let cam = camera();
        for (theta_deg, roll_deg) in [(0.0f64, 1.0f64), (12.0, -2.0), (-30.0, 3.0)] {
            // Body relative to the nosings' plane P (x up the flight, z its normal): heading theta,
            // then rolled.
            let r_pb = Rotation3::from_axis_angle(&Vector3::z_axis(), theta_deg.to_radians())
                * Rotation3::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians());
            let body = |p: Vector3<f64>| {
                let b = r_pb.inverse() * p;
                [b.x, b.y, b.z]
            };
            // A nosing 1.1 m ahead of the robot's centre, in the plane, along P's y.
            let (k, v_m) = image_line(&cam, |t| body(Vector3::new(1.1, t, 0.0)));
            let normal = r_pb.inverse() * Vector3::z();
            let m = cam.edge_direction(k, v_m, &normal).unwrap();
            let truth = r_pb.inverse() * Vector3::y();
            assert!(
                (m - truth).norm() < 1e-9,
                "{theta_deg} {roll_deg}: {m} vs {truth}"
            );
            // The paper's assumption reads the roll as heading.
            let paper = cam.heading_of_line(k, v_m);
            assert!((paper - truth.x.atan2(truth.y)).abs() > 0.5f64.to_radians());
            // Back-projection onto that plane finds the nosing's points.
            let (u, v) = cam.project(body(Vector3::new(1.1, 0.2, 0.0))).unwrap();
            let p = cam.to_plane(u, v, &normal).unwrap();
            assert!((r_pb * p - Vector3::new(1.1, 0.2, 0.0)).norm() < 1e-9);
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
