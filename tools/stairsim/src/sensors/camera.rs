//! The forward camera (robot.toml `sensors.camera`): a 640x480 8-bit rendering of the stairwell from
//! the camera's pose through a pinhole model.
//!
//! The stairwell is a fixed set of planar quads (treads, risers, a dark band along every nosing, the
//! side walls above each tread, the floor, the landing and the top wall), flat-shaded Lambertian
//! under a ceiling light so treads, risers and the two walls differ in brightness. Because every
//! camera ray runs up the flight (x grows along it), drawing the quads from the top of the stairs
//! down (painter's order) resolves visibility exactly, so a frame is a few dozen convex scanline
//! fills plus pixel noise from a pre-drawn Gaussian table: about a millisecond, no ray tracer.
//!
//! Camera frame: x right, y down, z along the optical axis (body x pitched down by `pitch_down_deg`);
//! pixel (u, v) = (cx + f X/Z, cy + f Y/Z) with the projection centre at the image centre.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use stair_config::robot::Camera;

use super::Pose;
use super::raster::fill_convex;
use crate::geometry::Staircase;
use crate::scenario::CameraImperfections;

/// One frame: `width * height` 8-bit pixels, row-major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub captured_s: f64,
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

impl Frame {
    pub fn pixel(&self, u: usize, v: usize) -> u8 {
        self.pixels[v * self.width as usize + u]
    }
}

#[derive(Debug, Clone)]
struct Quad {
    corners: [Vector3<f64>; 4],
    level: u8,
}

const NOISE_TABLE: usize = 1 << 16;
const NEAR_M: f64 = 0.01;

/// The camera and the scene it sees.
#[derive(Debug, Clone)]
pub struct CameraModel {
    pub period_s: f64,
    pub latency_s: f64,
    width: usize,
    height: usize,
    focal: f64,
    mount: Vector3<f64>,
    /// Camera axes in the body frame (columns: x right, y down, z optical axis).
    body_from_camera: Rotation3<f64>,
    scene: Vec<Quad>,
    background: u8,
    noise: Vec<i16>,
    rng: ChaCha8Rng,
}

impl CameraModel {
    pub fn new(cfg: &Camera, imp: &CameraImperfections, stairs: &Staircase, seed: u64) -> Self {
        let p = cfg.pitch_down_deg.to_radians();
        let (sp, cp) = p.sin_cos();
        let axes = Matrix3::from_columns(&[
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(-sp, 0.0, -cp),
            Vector3::new(cp, 0.0, -sp),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = (0..NOISE_TABLE)
            .map(|_| {
                let g: f64 = StandardNormal.sample(&mut rng);
                (g * imp.pixel_noise_std).round().clamp(-127.0, 127.0) as i16
            })
            .collect();
        Self {
            period_s: 1.0 / cfg.rate_hz,
            latency_s: imp.latency_s,
            width: cfg.width_px as usize,
            height: cfg.height_px as usize,
            focal: cfg.focal_length_px,
            mount: Vector3::new(cfg.forward_m, 0.0, cfg.height_m),
            body_from_camera: Rotation3::from_matrix_unchecked(axes),
            scene: build_scene(stairs, imp),
            background: imp.background_level,
            noise,
            rng,
        }
    }

    /// World (S) -> camera rotation and camera centre for a body pose.
    fn extrinsics(&self, pose: &Pose) -> (Rotation3<f64>, Vector3<f64>) {
        (
            (pose.rotation * self.body_from_camera).inverse(),
            pose.point(&self.mount),
        )
    }

    /// Pixel coordinates of a point in S seen from `pose` (`None` behind the camera).
    pub fn project(&self, pose: &Pose, point: &Vector3<f64>) -> Option<(f64, f64)> {
        let (r, c) = self.extrinsics(pose);
        let q = r * (point - c);
        (q.z > NEAR_M).then(|| self.to_pixel(&q))
    }

    fn to_pixel(&self, q: &Vector3<f64>) -> (f64, f64) {
        (
            self.width as f64 / 2.0 + self.focal * q.x / q.z,
            self.height as f64 / 2.0 + self.focal * q.y / q.z,
        )
    }

    /// A frame buffer of the right size.
    pub fn blank_frame(&self) -> Frame {
        Frame {
            captured_s: 0.0,
            width: self.width as u32,
            height: self.height as u32,
            pixels: vec![0; self.width * self.height],
        }
    }

    /// Render the view from `pose` at time `t` into `frame` (reusing its buffer).
    pub fn render(&mut self, t: f64, pose: &Pose, frame: &mut Frame) {
        let (w, h) = (self.width, self.height);
        frame.captured_s = t;
        frame.width = w as u32;
        frame.height = h as u32;
        frame.pixels.resize(w * h, 0);
        frame.pixels.fill(self.background);
        let (r, c) = self.extrinsics(pose);
        let mut cam = [Vector3::zeros(); 4];
        let mut clipped: Vec<Vector3<f64>> = Vec::with_capacity(8);
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(8);
        for quad in &self.scene {
            for (k, p) in quad.corners.iter().enumerate() {
                cam[k] = r * (p - c);
            }
            if cam.iter().all(|q| q.z <= NEAR_M) {
                continue;
            }
            clip_near(&cam, &mut clipped);
            pts.clear();
            pts.extend(clipped.iter().map(|q| self.to_pixel(q)));
            fill_convex(&mut frame.pixels, w, h, &pts, quad.level);
        }
        for row in frame.pixels.chunks_exact_mut(w) {
            let off = self.rng.random_range(0..NOISE_TABLE - w);
            for (px, n) in row.iter_mut().zip(&self.noise[off..off + w]) {
                *px = (*px as i16 + n).clamp(0, 255) as u8;
            }
        }
    }
}

/// Sutherland-Hodgman clip of a polygon against the plane z = NEAR_M.
fn clip_near(poly: &[Vector3<f64>], out: &mut Vec<Vector3<f64>>) {
    out.clear();
    let n = poly.len();
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        let (ina, inb) = (a.z > NEAR_M, b.z > NEAR_M);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let s = (NEAR_M - a.z) / (b.z - a.z);
            out.push(a + (b - a) * s);
        }
    }
}

/// The stairwell as quads in painter's order (farthest up the flight first).
fn build_scene(s: &Staircase, imp: &CameraImperfections) -> Vec<Quad> {
    let l = Vector3::from(imp.light_direction).normalize();
    let shade =
        |albedo: f64, n: Vector3<f64>| (imp.ambient + albedo * n.dot(&l).max(0.0)).clamp(0.0, 255.0) as u8;
    let tread = shade(imp.albedo_treads, Vector3::z());
    let riser = shade(imp.albedo_risers, -Vector3::x());
    let left = shade(imp.albedo_walls, -Vector3::y());
    let right = shade(imp.albedo_walls, Vector3::y());
    let nosing_top = shade(imp.albedo_nosing, Vector3::z()).min(tread);
    let nosing_face = shade(imp.albedo_nosing, -Vector3::x()).min(riser);
    let hw = s.half_width();
    let wh = s.wall_height;
    let v = Vector3::new;
    let horizontal = |x0: f64, x1: f64, z: f64, level: u8| Quad {
        corners: [v(x0, -hw, z), v(x1, -hw, z), v(x1, hw, z), v(x0, hw, z)],
        level,
    };
    let face_x = |x: f64, z0: f64, z1: f64, level: u8| Quad {
        corners: [v(x, -hw, z0), v(x, hw, z0), v(x, hw, z1), v(x, -hw, z1)],
        level,
    };
    let walls = |x0: f64, x1: f64, z: f64| {
        [(hw, left), (-hw, right)].map(|(y, level)| Quad {
            corners: [v(x0, y, z), v(x1, y, z), v(x1, y, z + wh), v(x0, y, z + wh)],
            level,
        })
    };
    let mut q = Vec::new();
    let top_z = s.landing_z();
    q.push(face_x(s.top_wall_x, top_z, top_z + wh, riser));
    for k in (0..s.steps).rev() {
        let (x0, z) = s.nosings[k];
        let x1 = if k + 1 < s.steps {
            s.nosings[k + 1].0
        } else {
            s.top_wall_x
        };
        q.push(horizontal(x0, x1, z, tread));
        q.extend(walls(x0, x1, z));
        q.push(face_x(x0, z - s.rise, z, riser));
        let band = imp.nosing_band_m;
        if band > 0.0 {
            q.push(horizontal(x0, x0 + band, z, nosing_top));
            q.push(face_x(x0, z - band, z, nosing_face));
        }
    }
    q.push(horizontal(s.floor_start_x, 0.0, 0.0, tread));
    q.extend(walls(s.floor_start_x, 0.0, 0.0));
    q
}
