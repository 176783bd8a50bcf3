//! Camera frames of a staircase: a per-pixel ray caster of treads, risers, side walls, a landing and
//! the wall at its end, seen through the robot's pitched pinhole camera while the robot lies on the
//! nosings (the body plane parallel to the stair edges' plane, as the paper assumes). Lambertian
//! shading under one light, per-step albedo variation, distance fall-off, optical blur and sensor
//! noise give the low-contrast, shadowy edges the paper's low threshold is meant for.
//!
//! Staircase frame S: x up the flight (horizontal), y left, z up; the first riser at x = 0.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::vision::CameraModel;

/// The staircase (paper: 15 cm rise, 30 cm run, 150 cm wide).
#[derive(Debug, Clone, PartialEq)]
pub struct Staircase {
    pub rise_m: f64,
    pub run_m: f64,
    pub width_m: f64,
    pub steps: usize,
    /// Depth of the landing after the last step (a wall closes it).
    pub landing_m: f64,
}

impl Staircase {
    pub fn paper() -> Self {
        Self {
            rise_m: 0.15,
            run_m: 0.30,
            width_m: 1.5,
            steps: 12,
            landing_m: 1.5,
        }
    }

    /// Inclination of the nosings' plane, rad.
    pub fn slope(&self) -> f64 {
        (self.rise_m / self.run_m).atan()
    }
}

/// The robot on the flight: where its centre is along and across the flight, and its heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairPose {
    /// Horizontal position of the robot's centre up the flight, m.
    pub x_m: f64,
    /// Lateral position, positive left of the centre line, m.
    pub y_m: f64,
    pub heading_rad: f64,
}

/// Look of the scene and the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLook {
    /// Brightness of a fully lit white surface, grey levels.
    pub exposure: f64,
    /// Share of light that is ambient (the rest comes from one direction).
    pub ambient: f64,
    /// Per-step random albedo variation (+- this share).
    pub albedo_jitter: f64,
    /// Gaussian sensor noise, grey levels.
    pub noise: f64,
}

impl FrameLook {
    pub const INDOOR: Self = Self {
        exposure: 210.0,
        ambient: 0.45,
        albedo_jitter: 0.12,
        noise: 3.0,
    };
}

/// The truth of a synthetic frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTruth {
    pub heading_rad: f64,
    pub d_left_m: f64,
    pub d_right_m: f64,
}

#[derive(Clone, Copy)]
enum Surface {
    Riser(usize),
    Tread(usize),
    Floor,
    LeftWall,
    RightWall,
    EndWall,
}

/// Render one frame of `camera.width x camera.height` pixels.
pub fn render_frame<R: Rng + ?Sized>(
    stairs: &Staircase,
    pose: StairPose,
    camera: &CameraModel,
    look: &FrameLook,
    rng: &mut R,
) -> (Vec<u8>, FrameTruth) {
    let alpha = stairs.slope();
    let (sa, ca) = alpha.sin_cos();
    let (st, ct) = pose.heading_rad.sin_cos();
    // Body axes in S: x = cos(theta) a + sin(theta) l, y = -sin(theta) a + cos(theta) l, z = n.
    let a = [ca, 0.0, sa];
    let n = [-sa, 0.0, ca];
    let bx = [ct * a[0], st, ct * a[2]];
    let by = [-st * a[0], ct, -st * a[2]];
    let bz = n;
    let origin = [
        pose.x_m,
        pose.y_m,
        stairs.rise_m + pose.x_m * stairs.rise_m / stairs.run_m,
    ];
    let (sb, cb) = camera.pitch_down_rad.sin_cos();
    let pos: [f64; 3] =
        std::array::from_fn(|i| origin[i] + camera.forward_m * bx[i] + camera.height_m * bz[i]);
    let optical: [f64; 3] = std::array::from_fn(|i| cb * bx[i] - sb * bz[i]);
    let right: [f64; 3] = std::array::from_fn(|i| -by[i]);
    let down: [f64; 3] = std::array::from_fn(|i| -sb * bx[i] - cb * bz[i]);
    let light = {
        let l: [f64; 3] = [-0.35, 0.25, 1.0];
        let norm = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        [l[0] / norm, l[1] / norm, l[2] / norm]
    };
    let jitter = |rng: &mut R| 1.0 + look.albedo_jitter * (2.0 * rng.random::<f64>() - 1.0);
    let riser_albedo: Vec<f64> = (0..stairs.steps).map(|_| 0.80 * jitter(rng)).collect();
    let tread_albedo: Vec<f64> = (0..stairs.steps).map(|_| 0.85 * jitter(rng)).collect();
    let half = 0.5 * stairs.width_m;
    let top_z = stairs.steps as f64 * stairs.rise_m;
    let end_x = stairs.steps as f64 * stairs.run_m + stairs.landing_m;
    let shade = |s: Surface, dist: f64| -> f64 {
        let (normal, albedo) = match s {
            Surface::Riser(i) => ([-1.0, 0.0, 0.0], riser_albedo[i]),
            Surface::Tread(i) => ([0.0, 0.0, 1.0], tread_albedo[i]),
            Surface::Floor => ([0.0, 0.0, 1.0], 0.7),
            Surface::LeftWall => ([0.0, -1.0, 0.0], 0.75),
            Surface::RightWall => ([0.0, 1.0, 0.0], 0.70),
            Surface::EndWall => ([-1.0, 0.0, 0.0], 0.72),
        };
        let diffuse = (normal[0] * light[0] + normal[1] * light[1] + normal[2] * light[2]).max(0.0);
        let lit = look.ambient + (1.0 - look.ambient) * diffuse;
        look.exposure * albedo * lit / (1.0 + dist / 8.0)
    };
    let (w, h) = (camera.width, camera.height);
    let mut radiance = vec![0.0f64; w * h];
    for v in 0..h {
        let y = (v as f64 - camera.cy) / camera.focal_px;
        for u in 0..w {
            let x = (u as f64 - camera.cx) / camera.focal_px;
            let d: [f64; 3] = std::array::from_fn(|i| optical[i] + x * right[i] + y * down[i]);
            let mut best = (f64::INFINITY, Surface::EndWall);
            let mut hit = |t: f64, s: Surface| {
                if t > 1e-6 && t < best.0 {
                    best = (t, s);
                }
            };
            let at = |t: f64| [pos[0] + t * d[0], pos[1] + t * d[1], pos[2] + t * d[2]];
            for i in 0..stairs.steps {
                let xr = i as f64 * stairs.run_m;
                if d[0].abs() > 1e-12 {
                    let t = (xr - pos[0]) / d[0];
                    let p = at(t);
                    if p[2] >= i as f64 * stairs.rise_m
                        && p[2] <= (i + 1) as f64 * stairs.rise_m
                        && p[1].abs() <= half
                    {
                        hit(t, Surface::Riser(i));
                    }
                }
                if d[2].abs() > 1e-12 {
                    let zt = (i + 1) as f64 * stairs.rise_m;
                    let t = (zt - pos[2]) / d[2];
                    let p = at(t);
                    let x_end = if i + 1 == stairs.steps {
                        end_x
                    } else {
                        xr + stairs.run_m
                    };
                    if p[0] >= xr && p[0] <= x_end && p[1].abs() <= half {
                        hit(t, Surface::Tread(i));
                    }
                }
            }
            if d[2].abs() > 1e-12 {
                let t = -pos[2] / d[2];
                let p = at(t);
                if p[0] < 0.0 && p[1].abs() <= half {
                    hit(t, Surface::Floor);
                }
            }
            if d[1].abs() > 1e-12 {
                hit((half - pos[1]) / d[1], Surface::LeftWall);
                hit((-half - pos[1]) / d[1], Surface::RightWall);
            }
            if d[0].abs() > 1e-12 {
                let t = (end_x - pos[0]) / d[0];
                if at(t)[2] <= top_z + 3.0 {
                    hit(t, Surface::EndWall);
                }
            }
            let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            radiance[v * w + u] = if best.0.is_finite() {
                shade(best.1, best.0 * norm)
            } else {
                40.0
            };
        }
    }
    // Optics: a [1 2 1] x [1 2 1] blur; then sensor noise and quantisation.
    let noise = Normal::new(0.0, look.noise.max(1e-9)).expect("finite sigma");
    let mut out = vec![0u8; w * h];
    for v in 0..h {
        for u in 0..w {
            let mut acc = 0.0;
            for (dv, wv) in [(-1isize, 1.0), (0, 2.0), (1, 1.0)] {
                for (du, wu) in [(-1isize, 1.0), (0, 2.0), (1, 1.0)] {
                    let vv = (v as isize + dv).clamp(0, h as isize - 1) as usize;
                    let uu = (u as isize + du).clamp(0, w as isize - 1) as usize;
                    acc += wv * wu * radiance[vv * w + uu];
                }
            }
            let value = acc / 16.0 + if look.noise > 0.0 { noise.sample(rng) } else { 0.0 };
            out[v * w + u] = value.round().clamp(0.0, 255.0) as u8;
        }
    }
    let truth = FrameTruth {
        heading_rad: pose.heading_rad,
        d_left_m: half - pose.y_m,
        d_right_m: half + pose.y_m,
    };
    (out, truth)
}
