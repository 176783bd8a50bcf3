//! The TCM2-50's two-axis electrolytic inclinometer (robot.toml `sensors.tilt`).
//!
//! An electrolytic sensor is a fluid pendulum: it measures the direction of the specific force
//! (gravity minus the body's acceleration), not gravity, so braking, bumps and the landing all read
//! as tilt (`acceleration_sensitivity` = 1 is a perfect pendulum). The fluid settles with a
//! first-order lag; the reading carries white noise and a per-unit mounting offset, is rounded to
//! the 0.1 deg of the TCM2's output word, and beyond +-range the unit flags "inclinometer out of
//! range" (its E002 error) with the angles pinned at the limit.

use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use stair_config::robot::{GRAVITY, Tilt};

use crate::scenario::TiltImperfections;

/// The TCM2 output word prints angles with one decimal.
pub const TCM2_RESOLUTION_DEG: f64 = 0.1;
/// Bytes of a `$C...P...R...*cs\r\n` output word with compass, pitch and roll enabled (~30).
pub const TCM2_SENTENCE_BYTES: f64 = 30.0;

/// One inclinometer reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltSample {
    pub measured_s: f64,
    /// Pitch (nose up positive) and roll (left side up positive), rad, at 0.1 deg resolution.
    pub pitch_rad: f64,
    pub roll_rad: f64,
    /// The unit reports its inclinometer out of range: the angles are pinned, do not use them.
    pub out_of_range: bool,
}

/// The inclinometer.
#[derive(Debug, Clone)]
pub struct TiltModel {
    pub period_s: f64,
    /// Time from measurement to the end of the output word on the serial line.
    pub delivery_delay_s: f64,
    lag_s: f64,
    range_rad: f64,
    noise_rad: f64,
    sensitivity: f64,
    bias_rad: [f64; 2],
    /// Low-passed direction of the apparent "down" in the body frame.
    down_body: Option<Vector3<f64>>,
    rng: ChaCha8Rng,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl TiltModel {
    pub fn new(cfg: &Tilt, imp: &TiltImperfections, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bias_rad = [0; 2].map(|_| imp.mounting_bias_sigma_deg.to_radians() * gauss(&mut rng));
        Self {
            period_s: 1.0 / cfg.rate_hz,
            delivery_delay_s: TCM2_SENTENCE_BYTES * 10.0 / cfg.baud as f64,
            lag_s: cfg.lag_s,
            range_rad: cfg.range_deg.to_radians(),
            noise_rad: cfg.noise_deg.to_radians(),
            sensitivity: imp.acceleration_sensitivity,
            bias_rad,
            down_body: None,
            rng,
        }
    }

    /// Let the electrolyte respond for `dt` to orientation `r` (R_SB) and body acceleration `accel`
    /// (S frame, m/s^2). Called every physics step.
    pub fn advance(&mut self, dt: f64, r: &Rotation3<f64>, accel: &Vector3<f64>) {
        let apparent = Vector3::new(0.0, 0.0, -GRAVITY) - self.sensitivity * accel;
        let d = r.inverse() * apparent.normalize();
        match &mut self.down_body {
            None => self.down_body = Some(d),
            Some(f) => {
                let a = if self.lag_s > 0.0 {
                    1.0 - (-dt / self.lag_s).exp()
                } else {
                    1.0
                };
                *f += (d - *f) * a;
            }
        }
    }

    /// Read the sensor at time `t`.
    pub fn sample(&mut self, t: f64) -> TiltSample {
        let d = self.down_body.unwrap_or(Vector3::new(0.0, 0.0, -1.0)).normalize();
        let pitch = (-d.x).clamp(-1.0, 1.0).asin() + self.bias_rad[0] + self.noise_rad * gauss(&mut self.rng);
        let roll = (-d.y).atan2(-d.z) + self.bias_rad[1] + self.noise_rad * gauss(&mut self.rng);
        let out_of_range = pitch.abs() > self.range_rad || roll.abs() > self.range_rad;
        let q = |a: f64| {
            let deg = a.clamp(-self.range_rad, self.range_rad).to_degrees();
            ((deg / TCM2_RESOLUTION_DEG).round() * TCM2_RESOLUTION_DEG).to_radians()
        };
        TiltSample {
            measured_s: t,
            pitch_rad: q(pitch),
            roll_rad: q(roll),
            out_of_range,
        }
    }
}
