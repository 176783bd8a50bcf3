//! The filter over a recorded IMU log (BROAD, `stairctl replay imu`).
//!
//! How the log becomes the filter's sensors:
//! - gyros: every sample, as the gyros;
//! - tilt: the accelerometer block-averaged to `tilt_rate_hz` with the block's rotation compensated
//!   by the gyro (see `decimate`: averaging, not sampling), fused as the 3-axis specific force at
//!   its block's mean time, i.e. half a block late, through the filter's late-measurement history;
//!   or, with [`TiltRate::Full`], every accelerometer sample at its own time. The variance of a
//!   sample at rest is `tilt_noise_density²` times its rate (a block of N samples is N times
//!   quieter than one); the filter grows it with the norm's departure from g and integrates the
//!   specific force into its velocity state (`estimator::state`'s docs), with the hand-held IMU's
//!   velocity figures from `[replay]` in place of the robot's;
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

/// How the accelerometer becomes the tilt sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TiltRate {
    /// Block-averaged to this rate (the robot's tilt sensor rate: `[replay] tilt_rate_hz`).
    Hz(f64),
    /// Every accelerometer sample, at the log's own rate.
    Full,
}

impl std::str::FromStr for TiltRate {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "full" {
            return Ok(TiltRate::Full);
        }
        match s.parse::<f64>() {
            Ok(hz) if hz.is_finite() && hz > 0.0 => Ok(TiltRate::Hz(hz)),
            _ => Err(format!("`{s}`: expected `full` or a rate in Hz above 0")),
        }
    }
}

impl std::fmt::Display for TiltRate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TiltRate::Hz(hz) => write!(f, "{hz} Hz"),
            TiltRate::Full => f.write_str("full"),
        }
    }
}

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
/// gyro noise and the hand-held motion's velocity figures from `[replay]`.
pub fn replay_settings(params: &EstimatorParams) -> FilterSettings {
    let mut s = FilterSettings::new(
        params,
        SensorLimits {
            gyro_range_rad_s: params.replay.gyro_range_deg_s.to_radians(),
            tilt_range_rad: std::f64::consts::FRAC_PI_2,
            accel_range_m_s2: params.replay.accel_range_m_s2,
        },
    );
    s.noise.rate_density = params.replay.gyro_rate_density_deg_s_rt_hz.to_radians();
    s.noise.bias_walk_density = params.replay.gyro_bias_walk_deg_s_rt_s.to_radians();
    s.velocity_sigma = params.replay.velocity_sigma_m_s;
    s.velocity_tau_s = params.replay.velocity_tau_s;
    s.velocity_walk = params.replay.velocity_walk_m_s_rt_s;
    s
}

/// The log's sample rate: the median interval's inverse (BROAD logs are uniform).
fn log_rate_hz(samples: &[ImuSample]) -> f64 {
    let mut dts: Vec<f64> = samples
        .windows(2)
        .map(|w| w[1].t_s - w[0].t_s)
        .filter(|dt| dt.is_finite() && *dt > 0.0)
        .collect();
    if dts.is_empty() {
        return 1.0;
    }
    let mid = dts.len() / 2;
    let (_, median, _) = dts.select_nth_unstable_by(mid, f64::total_cmp);
    1.0 / *median
}

/// Run the filter over `samples` and score it against their reference, the accelerometer taken as
/// the tilt sensor at `tilt`.
pub fn run(
    samples: &[ImuSample],
    settings: FilterSettings,
    replay: &ReplayParams,
    tilt: TiltRate,
) -> ReplayOutput {
    let mut filter = AttitudeFilter::new(settings);
    let mut rng = ChaCha8Rng::seed_from_u64(replay.seed);
    let noise = Normal::new(0.0, replay.heading_noise_deg.to_radians()).expect("validated positive");
    let heading_var = replay.heading_noise_deg.to_radians().powi(2);
    let tilt_rate_hz = match tilt {
        TiltRate::Hz(hz) => hz,
        TiltRate::Full => log_rate_hz(samples),
    };
    let tilt_var = replay.tilt_noise_density_deg_rt_hz.to_radians().powi(2) * tilt_rate_hz;
    let heading_period = 1.0 / replay.heading_rate_hz;

    let mut decimator = match tilt {
        TiltRate::Hz(hz) => Some(decimate::TiltDecimator::new(hz)),
        TiltRate::Full => None,
    };
    let mut next_heading_t = f64::NEG_INFINITY;
    let mut pending: VecDeque<(f64, HeadingMeasurement)> = VecDeque::new();
    let mut rows = Vec::with_capacity(samples.len());
    let mut rms = metrics::RmsAccumulator::default();

    for s in samples {
        let t = s.t_s;
        let _ = filter.propagate(t, s.gyr_rad_s);

        let sample = match &mut decimator {
            Some(d) => {
                let bias = filter.estimate().map_or(Vector3::zeros(), |e| e.gyro_bias_rad_s);
                d.push(t, &Vector3::from(s.gyr_rad_s), &Vector3::from(s.acc_m_s2), &bias)
            }
            None => Some((t, Vector3::from(s.acc_m_s2))),
        };
        if let Some((t_tilt, force)) = sample {
            let _ = filter.update_tilt(&TiltMeasurement {
                t: t_tilt,
                observation: TiltObservation::SpecificForce {
                    body_m_s2: force.into(),
                    variance_rad2: tilt_var,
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

/// Read a BROAD log and replay it with the `[replay]` settings of `params`, the tilt sensor at the
/// robot's rate (`tilt_rate_hz`).
pub fn run_file(path: &std::path::Path, params: &EstimatorParams) -> Result<ReplayOutput, ReplayError> {
    run_file_at(path, params, TiltRate::Hz(params.replay.tilt_rate_hz))
}

/// [`run_file`] with the tilt sensor at `tilt` (what `stairctl replay imu --tilt-rate` calls).
pub fn run_file_at(
    path: &std::path::Path,
    params: &EstimatorParams,
    tilt: TiltRate,
) -> Result<ReplayOutput, ReplayError> {
    let samples = read_log(path)?;
    if samples.is_empty() {
        return Err(ReplayError::Empty(path.display().to_string()));
    }
    Ok(run(&samples, replay_settings(params), &params.replay, tilt))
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
