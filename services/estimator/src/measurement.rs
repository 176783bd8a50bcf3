//! The absolute measurements the filter takes, and their checks before they may touch the state.
//!
//! Every measurement carries the time it was TAKEN (not received) and its own variance: the tilt
//! sensor, the laser and the vision pipeline each know best how good a given sample is.

use nalgebra::Vector3;

use crate::params::FilterSettings;
use crate::quat::wrap_angle;
use crate::status::Rejection;
use crate::update::HeadingModel;

/// What the tilt sensor reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TiltObservation {
    /// A 2-axis inclinometer (the paper's TCM2): pitch `asin(u_x)` (nose up positive) and roll
    /// `atan2(u_y, u_z)` (left side up positive) of the up direction `u` seen in the body; these are
    /// the ZYX Euler pitch and roll of [`crate::JplQuat::yaw_pitch_roll`]. The acquisition maps the
    /// sensor's own sign convention onto this one.
    Angles {
        pitch_rad: f64,
        roll_rad: f64,
        variance_rad2: f64,
    },
    /// A 3-axis accelerometer's specific force in the body frame, m/s² (+g on the up axis at rest).
    /// Its direction is fused as the gravity direction, with `variance_rad2` grown by the norm's
    /// departure from g (`tilt.accel_norm_gain`); samples whose norm is too far from g are refused.
    /// The caller gives the variance of a sample at rest at this rate.
    SpecificForce { body_m_s2: [f64; 3], variance_rad2: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltMeasurement {
    /// Time the sample was taken, s.
    pub t: f64,
    pub observation: TiltObservation,
}

/// Where a heading came from (counted separately).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HeadingSource {
    Laser,
    Vision,
    /// Anything else: a replayed reference, a test.
    Other,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingMeasurement {
    /// Time the scan or frame was taken, s (its processing delay is what the history absorbs).
    pub t: f64,
    /// Heading relative to the staircase's x axis, counterclockwise positive, rad.
    pub heading_rad: f64,
    pub variance_rad2: f64,
    pub source: HeadingSource,
    pub model: HeadingModel,
}

/// A tilt sample that passed its checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ValidTilt {
    Angles {
        pitch: f64,
        roll: f64,
        var: f64,
    },
    /// Unit up direction in the body, and the specific force's magnitude (m/s²).
    Up {
        dir: Vector3<f64>,
        var: f64,
        norm: f64,
    },
}

impl ValidTilt {
    /// The up direction in the body this sample implies.
    pub(crate) fn up_in_body(&self) -> Vector3<f64> {
        match *self {
            ValidTilt::Angles { pitch, roll, .. } => {
                Vector3::new(pitch.sin(), pitch.cos() * roll.sin(), pitch.cos() * roll.cos())
            }
            ValidTilt::Up { dir, .. } => dir,
        }
    }

    /// The specific force this sample implies, body frame, m/s²: an accelerometer's own; for an
    /// inclinometer (which reports a direction only) g along its up direction.
    pub(crate) fn specific_force(&self, gravity: f64) -> Vector3<f64> {
        match *self {
            ValidTilt::Angles { .. } => self.up_in_body() * gravity,
            ValidTilt::Up { dir, norm, .. } => dir * norm,
        }
    }

    pub(crate) fn variance(&self) -> f64 {
        match *self {
            ValidTilt::Angles { var, .. } | ValidTilt::Up { var, .. } => var,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ValidHeading {
    pub heading: f64,
    pub var: f64,
    pub model: HeadingModel,
}

/// Largest variance accepted (1 rad²): beyond it a measurement says nothing and is a caller's bug.
const MAX_VARIANCE: f64 = 1.0;

fn check_variance(v: f64) -> Result<f64, Rejection> {
    if !v.is_finite() {
        Err(Rejection::NonFinite)
    } else if v <= 0.0 || v > MAX_VARIANCE {
        Err(Rejection::InvalidVariance)
    } else {
        Ok(v)
    }
}

pub(crate) fn check_tilt(m: &TiltMeasurement, s: &FilterSettings) -> Result<ValidTilt, Rejection> {
    if !m.t.is_finite() {
        return Err(Rejection::NonFinite);
    }
    match m.observation {
        TiltObservation::Angles {
            pitch_rad,
            roll_rad,
            variance_rad2,
        } => {
            if !(pitch_rad.is_finite() && roll_rad.is_finite()) {
                return Err(Rejection::NonFinite);
            }
            let var = check_variance(variance_rad2)?;
            let range = s.limits.tilt_range_rad;
            let beyond = |a: f64| a.abs() > range * (1.0 + 1e-9);
            let pinned = |a: f64| a.abs() >= range * (1.0 - 1e-9);
            if beyond(pitch_rad) || beyond(roll_rad) {
                return Err(Rejection::OutOfRange);
            }
            // The TCM2 pins its angles at the limit when the fluid is beyond it.
            if pinned(pitch_rad) || pinned(roll_rad) {
                return Err(Rejection::Saturated);
            }
            Ok(ValidTilt::Angles {
                pitch: pitch_rad,
                roll: roll_rad,
                var,
            })
        }
        TiltObservation::SpecificForce {
            body_m_s2,
            variance_rad2,
        } => {
            let a = Vector3::from(body_m_s2);
            if !a.iter().all(|x| x.is_finite()) {
                return Err(Rejection::NonFinite);
            }
            // An axis at full scale: the specific force's direction is unknown.
            if a.iter().any(|x| x.abs() >= s.limits.accel_range_m_s2) {
                return Err(Rejection::Saturated);
            }
            let var = check_variance(variance_rad2)?;
            let norm = a.norm();
            if norm < 1e-9 {
                return Err(Rejection::OutOfRange);
            }
            let deviation = (norm - s.gravity) / s.gravity;
            if deviation.abs() > s.max_accel_norm_error {
                return Err(Rejection::BodyAcceleration);
            }
            // A specific force |f| ≠ g carries a body acceleration of at least | |f| − g |, whose
            // part across gravity tilts the reading by up to that over g (rad): the noise grows
            // with it. (What the norm cannot show, an acceleration across gravity, is the
            // velocity state's business.)
            let grown = var + (s.tilt_accel_norm_gain * deviation).powi(2);
            Ok(ValidTilt::Up {
                dir: a / norm,
                var: grown.min(MAX_VARIANCE),
                norm,
            })
        }
    }
}

pub(crate) fn check_heading(m: &HeadingMeasurement) -> Result<ValidHeading, Rejection> {
    if !(m.t.is_finite() && m.heading_rad.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    let var = check_variance(m.variance_rad2)?;
    Ok(ValidHeading {
        heading: wrap_angle(m.heading_rad),
        var,
        model: m.model,
    })
}
