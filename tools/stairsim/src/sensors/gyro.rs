//! Three Systron-Donner QRS11 rate gyros along body x, y, z (robot.toml `sensors.gyro`).
//!
//! Each sample is the mean body rate over the sample interval (what an integrating, band-limited
//! gyro reports, and exactly what makes the integrated attitude consistent with the truth), times
//! a per-axis scale error, plus a bias doing a random walk and white noise, saturated at the range
//! and quantised to the board's 16-bit words.
//!
//! Noise convention (the estimator's, see reference/attitude-kf.md): white rate noise density
//! sigma_r (deg/s/sqrt(Hz)) gives a per-sample std of sigma_r * sqrt(rate_hz); the bias random walk
//! sigma_w (deg/s/sqrt(s)) gives a step std of sigma_w * sqrt(dt).

use nalgebra::Rotation3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use stair_config::robot::Gyro;

use crate::scenario::GyroImperfections;

/// One gyro board sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroSample {
    /// When the rates were measured (end of the averaging interval), s.
    pub measured_s: f64,
    /// Body rates about x, y, z, rad/s, as the quantised words say.
    pub rate_rad_s: [f64; 3],
    /// The 16-bit words (LSB = robot.toml resolution_deg_s).
    pub counts: [i16; 3],
    /// Axis beyond the +-range (the word is pinned at the limit).
    pub saturated: [bool; 3],
}

/// The gyro triad.
#[derive(Debug, Clone)]
pub struct GyroModel {
    pub period_s: f64,
    range_deg_s: f64,
    resolution_deg_s: f64,
    noise_std_deg_s: f64,
    bias_walk_deg_s_rt_s: f64,
    /// Current true biases, deg/s (exposed for tests and plots, never to algorithms).
    pub bias_deg_s: [f64; 3],
    scale: [f64; 3],
    last: Option<(f64, Rotation3<f64>)>,
    rng: ChaCha8Rng,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl GyroModel {
    pub fn new(cfg: &Gyro, imp: &GyroImperfections, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bias_deg_s = [0; 3].map(|_| cfg.initial_bias_sigma_deg_s * gauss(&mut rng));
        let scale = [0; 3].map(|_| 1.0 + imp.scale_error_sigma * gauss(&mut rng));
        Self {
            period_s: 1.0 / cfg.rate_hz,
            range_deg_s: cfg.range_deg_s,
            resolution_deg_s: cfg.resolution_deg_s,
            noise_std_deg_s: cfg.noise_density_deg_s_rt_hz * cfg.rate_hz.sqrt(),
            bias_walk_deg_s_rt_s: cfg.bias_random_walk_deg_s_rt_s,
            bias_deg_s,
            scale,
            last: None,
            rng,
        }
    }

    /// Per-sample white-noise std, deg/s.
    pub fn noise_std_deg_s(&self) -> f64 {
        self.noise_std_deg_s
    }

    /// Sample at time `t` with the body orientation `r` (R_SB). The first call only primes the
    /// averaging interval and reports zero true rate.
    pub fn sample(&mut self, t: f64, r: &Rotation3<f64>) -> GyroSample {
        let true_rate = match self.last {
            Some((t0, r0)) if t > t0 => (r0.inverse() * r).scaled_axis() / (t - t0),
            _ => nalgebra::Vector3::zeros(),
        };
        let dt = self.last.map_or(self.period_s, |(t0, _)| (t - t0).max(0.0));
        self.last = Some((t, *r));
        let mut out = GyroSample {
            measured_s: t,
            rate_rad_s: [0.0; 3],
            counts: [0; 3],
            saturated: [false; 3],
        };
        let limit_counts = (self.range_deg_s / self.resolution_deg_s)
            .round()
            .min(i16::MAX as f64);
        for k in 0..3 {
            self.bias_deg_s[k] += self.bias_walk_deg_s_rt_s * dt.sqrt() * gauss(&mut self.rng);
            let measured = true_rate[k].to_degrees() * self.scale[k]
                + self.bias_deg_s[k]
                + self.noise_std_deg_s * gauss(&mut self.rng);
            let counts = (measured / self.resolution_deg_s).round();
            out.saturated[k] = counts.abs() > limit_counts;
            let counts = counts.clamp(-limit_counts, limit_counts);
            out.counts[k] = counts as i16;
            out.rate_rad_s[k] = (counts * self.resolution_deg_s).to_radians();
        }
        out
    }
}
