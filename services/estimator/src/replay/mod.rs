//! The filter over a recorded IMU log (BROAD, `stairctl replay imu`).
//!
//! How the log becomes the filter's sensors:
//! - gyros: every sample, as the gyros;
//! - tilt: the accelerometer block-averaged to `tilt_rate_hz` with the block's rotation compensated
//!   by the gyro (see `decimate`), fused as the 3-axis gravity direction at its block's mean time,
//!   i.e. half a block late, through the filter's late-measurement history; its variance is
//!   `tilt_sigma²` plus the block's norm deviation from g squared (in g units), so blocks carrying
//!   body acceleration count less;
//! - heading: the reference orientation's yaw plus seeded Gaussian noise at `heading_rate_hz`,
//!   delivered `heading_delay_s` after it was taken.
//!
//! Frames: for a replay the filter's global frame G is BROAD's ENU earth frame and the body is the
//! IMU. The filter's "heading relative to the staircase" is its yaw about G's z, so here it is the
//! yaw about ENU up (BROAD's heading). The output is `q_ES` (sensor -> ENU, Hamilton, scalar first),
//! which by the JPL/Hamilton bridge has the same numbers as the filter's JPL `^S_E q̄`.

pub mod broad;
mod decimate;
pub mod metrics;

use std::collections::VecDeque;
use std::io::Write;

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::filter::AttitudeFilter;
use crate::measurement::{HeadingMeasurement, HeadingSource, TiltMeasurement, TiltObservation};
use crate::params::{EstimatorParams, FilterSettings, ReplayParams, SensorLimits};
use crate::quat::JplQuat;
use crate::status::Counters;
use crate::update::HeadingModel;

pub use broad::{ImuSample, ReadError, read_log};
pub use metrics::BroadMetrics;

/// One output row: the estimate after the input sample at `t_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayRow {
    pub t_s: f64,
    /// `q_ES` (sensor -> ENU, Hamilton), `None` before the filter initialised.
    pub q_es: Option<UnitQuaternion<f64>>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOutput {
    pub rows: Vec<ReplayRow>,
    pub metrics: BroadMetrics,
    pub counters: Counters,
}

/// The filter settings a replay uses: the file's filter sections, with the logged IMU's ranges and
/// gyro noise from `[replay]`.
pub fn replay_settings(params: &EstimatorParams) -> FilterSettings {
    let mut s = FilterSettings::new(
        params,
        SensorLimits {
            gyro_range_rad_s: params.replay.gyro_range_deg_s.to_radians(),
            tilt_range_rad: std::f64::consts::FRAC_PI_2,
        },
    );
    s.noise.rate_density = params.replay.gyro_rate_density_deg_s_rt_hz.to_radians();
    s.noise.bias_walk_density = params.replay.gyro_bias_walk_deg_s_rt_s.to_radians();
    s
}

/// Run the filter over `samples` and score it against their reference.
pub fn run(samples: &[ImuSample], settings: FilterSettings, replay: &ReplayParams) -> ReplayOutput {
    let mut filter = AttitudeFilter::new(settings);
    let mut rng = ChaCha8Rng::seed_from_u64(replay.seed);
    let noise = Normal::new(0.0, replay.heading_noise_deg.to_radians()).expect("validated positive");
    let heading_var = replay.heading_noise_deg.to_radians().powi(2);
    let tilt_var = replay.tilt_sigma_deg.to_radians().powi(2);
    let heading_period = 1.0 / replay.heading_rate_hz;
    let g = settings.gravity;

    let mut decimator = decimate::TiltDecimator::new(replay.tilt_rate_hz);
    let mut next_heading_t = f64::NEG_INFINITY;
    let mut pending: VecDeque<(f64, HeadingMeasurement)> = VecDeque::new();
    let mut rows = Vec::with_capacity(samples.len());
    let mut rms = metrics::RmsAccumulator::default();

    for s in samples {
        let t = s.t_s;
        let _ = filter.propagate(t, s.gyr_rad_s);

        let bias = filter.estimate().map_or(Vector3::zeros(), |e| e.gyro_bias_rad_s);
        let block = decimator.push(t, &Vector3::from(s.gyr_rad_s), &Vector3::from(s.acc_m_s2), &bias);
        if let Some((t_block, mean)) = block {
            let norm_dev = (mean.norm() - g) / g;
            let _ = filter.update_tilt(&TiltMeasurement {
                t: t_block,
                observation: TiltObservation::SpecificForce {
                    body_m_s2: mean.into(),
                    variance_rad2: tilt_var + norm_dev * norm_dev,
                },
            });
        }

        if t >= next_heading_t
            && let Some(reference) = s.reference
        {
            let (yaw, _, _) = JplQuat::from_hamilton_global_from_local(&reference).yaw_pitch_roll();
            let m = HeadingMeasurement {
                t,
                heading_rad: yaw + noise.sample(&mut rng),
                variance_rad2: heading_var,
                source: HeadingSource::Other,
                model: HeadingModel::Yaw,
            };
            pending.push_back((t + replay.heading_delay_s, m));
            next_heading_t = if next_heading_t.is_finite() {
                (next_heading_t + heading_period).max(t)
            } else {
                t + heading_period
            };
        }
        while pending.front().is_some_and(|(due, _)| *due <= t) {
            let (_, m) = pending.pop_front().expect("checked non-empty");
            let _ = filter.update_heading(&m);
        }

        let q_es = filter.estimate().map(|e| e.q.to_hamilton_global_from_local());
        if s.movement
            && let Some(reference) = &s.reference
        {
            rms.add(q_es.as_ref(), reference);
        }
        rows.push(ReplayRow { t_s: t, q_es });
    }
    ReplayOutput {
        rows,
        metrics: rms.finish(),
        counters: *filter.counters(),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{0}: no samples")]
    Empty(String),
}

/// Read a BROAD log and replay it with the `[replay]` settings of `params` (what `stairctl replay imu`
/// calls).
pub fn run_file(path: &std::path::Path, params: &EstimatorParams) -> Result<ReplayOutput, ReplayError> {
    let samples = read_log(path)?;
    if samples.is_empty() {
        return Err(ReplayError::Empty(path.display().to_string()));
    }
    Ok(run(&samples, replay_settings(params), &params.replay))
}

/// Write rows as `t_s,qw,qx,qy,qz` (BROAD's convention; `nan` before initialisation, as BROAD marks
/// missing orientations).
pub fn write_csv(rows: &[ReplayRow], mut out: impl Write) -> std::io::Result<()> {
    writeln!(out, "t_s,qw,qx,qy,qz")?;
    for r in rows {
        match r.q_es {
            Some(q) => writeln!(out, "{},{:.9},{:.9},{:.9},{:.9}", r.t_s, q.w, q.i, q.j, q.k)?,
            None => writeln!(out, "{},nan,nan,nan,nan", r.t_s)?,
        }
    }
    Ok(())
}
