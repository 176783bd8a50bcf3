//! The SICK LMS-200 (robot.toml `sensors.laser`), scanning in the plane perpendicular to the robot's
//! vertical axis at its mounting height: ray-cast against the side walls, the wall at the top of the
//! landing, and the floor, treads and risers wherever the tilted plane meets them.
//!
//! Timing as on the real unit in continuous mode: the mirror sweeps at 75 Hz and the unit sends the
//! latest complete sweep whenever the serial line is free, so scans arrive every telegram time
//! (732 bytes x 10 bits / baud: 0.19 s at 38400) and are that old, plus up to one sweep, on arrival.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use stair_config::robot::Laser;

use super::Pose;
use crate::geometry::Staircase;
use crate::scenario::LaserImperfections;

/// Range code of "no echo / beyond range" in the LMS-200's 13-bit mm values.
pub const NO_ECHO_MM: u16 = 0x1FFF;
/// Bytes of a 361-value 0xB0 measured-values telegram (sick-lms200.md 1.5).
pub const TELEGRAM_BYTES: f64 = 732.0;
/// Mirror revolutions per second.
pub const SWEEP_HZ: f64 = 75.0;

/// One scan. Beam `i` points at `-90 deg + i * resolution` in the scan plane, counter-clockwise,
/// 0 straight ahead (beam 0 to the robot's right).
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub measured_s: f64,
    pub resolution_rad: f64,
    /// Ranges in mm (1 mm resolution), `NO_ECHO_MM` for no echo.
    pub ranges_mm: Vec<u16>,
}

impl Scan {
    pub fn angle_rad(&self, i: usize) -> f64 {
        -std::f64::consts::FRAC_PI_2 + i as f64 * self.resolution_rad
    }

    /// Range of beam `i` in metres, `None` for no echo.
    pub fn range_m(&self, i: usize) -> Option<f64> {
        match self.ranges_mm.get(i) {
            Some(&r) if r != NO_ECHO_MM => Some(r as f64 / 1000.0),
            _ => None,
        }
    }
}

/// The scanner.
#[derive(Debug, Clone)]
pub struct LaserModel {
    beams: usize,
    resolution_rad: f64,
    max_range_m: f64,
    sigma_m: f64,
    dropout: f64,
    mount: Vector3<f64>,
    /// Time to send one telegram: the scan period.
    pub telegram_s: f64,
    rng: ChaCha8Rng,
}

impl LaserModel {
    pub fn new(cfg: &Laser, imp: &LaserImperfections, seed: u64) -> Self {
        Self {
            beams: cfg.beams as usize,
            resolution_rad: cfg.resolution_deg.to_radians(),
            max_range_m: cfg.max_range_m,
            sigma_m: cfg.accuracy_m * imp.noise_scale,
            dropout: imp.dropout_probability,
            mount: Vector3::new(cfg.forward_m, 0.0, cfg.height_m),
            telegram_s: TELEGRAM_BYTES * 10.0 / cfg.baud as f64,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Acquisition time of scan `k` (0-based): the last sweep completed before its telegram starts.
    pub fn acquisition_time(&self, k: u64) -> f64 {
        ((k as f64 * self.telegram_s) * SWEEP_HZ).floor() / SWEEP_HZ
    }

    /// Delivery time of scan `k`: the end of its telegram.
    pub fn delivery_time(&self, k: u64) -> f64 {
        (k + 1) as f64 * self.telegram_s
    }

    /// True (noise-free) range of every beam from `pose`, metres (`None`: nothing within range).
    pub fn true_ranges(&self, stairs: &Staircase, pose: &Pose) -> Vec<Option<f64>> {
        let origin = pose.point(&self.mount);
        (0..self.beams)
            .map(|i| {
                let a = -std::f64::consts::FRAC_PI_2 + i as f64 * self.resolution_rad;
                let dir = pose.rotation * Vector3::new(a.cos(), a.sin(), 0.0);
                raycast(stairs, &origin, &dir).filter(|&r| r <= self.max_range_m)
            })
            .collect()
    }

    /// Take a scan from `pose` at time `t`.
    pub fn scan(&mut self, t: f64, stairs: &Staircase, pose: &Pose) -> Scan {
        let truth = self.true_ranges(stairs, pose);
        let ranges_mm = truth
            .into_iter()
            .map(|r| {
                let noise: f64 = StandardNormal.sample(&mut self.rng);
                let drop = self.rng.random::<f64>() < self.dropout;
                match r {
                    Some(r) if !drop => {
                        let mm = ((r + self.sigma_m * noise) * 1000.0).round();
                        if mm > self.max_range_m * 1000.0 {
                            NO_ECHO_MM
                        } else {
                            mm.clamp(0.0, 8190.0) as u16
                        }
                    }
                    _ => NO_ECHO_MM,
                }
            })
            .collect();
        Scan {
            measured_s: t,
            resolution_rad: self.resolution_rad,
            ranges_mm,
        }
    }
}

/// Distance along the unit ray `dir` from `o` to the first surface of the stairwell, if any.
pub fn raycast(s: &Staircase, o: &Vector3<f64>, dir: &Vector3<f64>) -> Option<f64> {
    let half = s.half_width();
    let mut best = f64::INFINITY;
    let mut consider = |t: f64| {
        if t > 1e-9 && t < best {
            best = t;
        }
    };
    let inside = |y: f64| y.abs() <= half;
    // Side walls (they exist from the start of the approach floor to the top wall, at any height).
    if dir.y.abs() > 1e-12 {
        for wall in [half, -half] {
            let t = (wall - o.y) / dir.y;
            let x = o.x + t * dir.x;
            if x >= s.floor_start_x && x <= s.top_wall_x {
                consider(t);
            }
        }
    }
    if dir.x > 1e-12 {
        let t = (s.top_wall_x - o.x) / dir.x;
        if inside(o.y + t * dir.y) {
            consider(t);
        }
        // Risers face back down the flight.
        for (i, &(rx, top)) in s.nosings.iter().enumerate() {
            let t = (rx - o.x) / dir.x;
            let z = o.z + t * dir.z;
            if z <= top && z >= top - s.rise && inside(o.y + t * dir.y) && i < s.steps {
                consider(t);
            }
        }
    }
    if dir.z < -1e-12 {
        // Floor (i = 0), treads and the landing (i = 1..=steps), each at its height over its x-range.
        for i in 0..=s.steps {
            let (z, x0, x1) = if i == 0 {
                (0.0, s.floor_start_x, 0.0)
            } else {
                let (x0, z) = s.nosings[i - 1];
                (z, x0, if i < s.steps { s.nosings[i].0 } else { s.top_wall_x })
            };
            let t = (z - o.z) / dir.z;
            let x = o.x + t * dir.x;
            if x >= x0 && x <= x1 && inside(o.y + t * dir.y) {
                consider(t);
            }
        }
    }
    best.is_finite().then_some(best)
}
