//! The attitude estimate and the estimator's warm-restart checkpoint.

use iceoryx2::prelude::ZeroCopySend;

/// The estimator's state, as the controller and the tools see it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("stair.AttitudeEstimate.v2")]
#[repr(C)]
pub struct AttitudeEstimate {
    /// JPL quaternion [x, y, z, w] rotating staircase-frame vectors into the body frame.
    pub q_jpl: [f64; 4],
    /// Estimated gyro biases, rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Bias-corrected body rates, rad/s (the controller's yaw-rate state is z).
    pub rates_rad_s: [f64; 3],
    /// Error-state covariance (attitude error, bias error), row-major 6x6.
    pub covariance: [f64; 36],
    /// Heading relative to the staircase, rad, CCW positive.
    pub heading_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub status: EstimatorStatus,
    pub _reserved: [u8; 7],
    /// Gyro samples this estimator instance has taken, this one included: where in the gyro
    /// stream the instance began, so a replay of a recording starts its filter where the
    /// process's started (and a restart shows as the count starting over).
    pub gyro_samples: u64,
}

/// The estimator's health, as one byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.EstimatorStatus.v1")]
#[repr(C)]
pub struct EstimatorStatus(pub u8);

impl EstimatorStatus {
    pub const INITIALISING: Self = Self(0);
    /// Converged and receiving absolute updates.
    pub const OK: Self = Self(1);
    /// Running on gyros alone for too long, or after a gap: usable with care.
    pub const DEGRADED: Self = Self(2);
    /// Inactive or failed: must not be acted upon.
    pub const INVALID: Self = Self(3);
}

/// What the estimator writes to shared memory every cycle so a restarted estimator resumes warm.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("stair.EstimatorCheckpoint.v1")]
#[repr(C)]
pub struct EstimatorCheckpoint {
    /// The time the state is valid at, CLOCK_MONOTONIC ns; 0 when nothing was written yet.
    pub valid_at_ns: u64,
    pub q_jpl: [f64; 4],
    pub gyro_bias_rad_s: [f64; 3],
    pub covariance: [f64; 36],
    /// Incremented on every write, so a reader can tell a fresh checkpoint from a stale one.
    pub generation: u64,
}
