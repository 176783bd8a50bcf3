//! The attitude estimator of Helmick et al. (IROS 2002), section 5: an indirect (error-state) Kalman
//! filter on a JPL quaternion and the gyro biases, after Trawny and Roumeliotis (MARS TR 2005-002),
//! with the body's velocity added to the state so the tilt sensor's accelerations are integrated
//! rather than read as tilt (`state`'s docs: tilt fusion robust to acceleration).
//!
//! - [`quat`]: JPL quaternion algebra and the bridge to Hamilton / nalgebra.
//! - [`propagation`]: closed-form Φ and Q_d, the quaternion step.
//! - [`update`]: the measurement models (gravity direction, inclinometer angles, heading) and the
//!   Joseph-form, χ²-gated update with the multiplicative reset.
//! - [`AttitudeFilter`]: inputs checked and counted (NaN, saturation, stamps that jump, a frozen
//!   gyro), late measurements fused at their own time through a bounded history, gaps and stuck gyro
//!   axes propagated honestly, status and health (degraded after a faulty input).
//! - [`motion`]: the tracks' acceleration (from their measured speed) taken out of the tilt reading.
//! - [`replay`]: the filter over a BROAD IMU log, with the BROAD paper's error metrics.
//!
//! Conventions: G is the staircase frame S (x up the flight, y left, z up); B is the body (x forward,
//! y left, z up). The state is `^B_G q̄` (JPL: global to body). The attitude error `δθ` lives in the
//! body frame. Angles in radians, time in seconds (f64), no clock is read.

mod filter;
mod gyro_input;
mod history;
mod init;
pub mod measurement;
pub mod motion;
pub mod params;
pub mod propagation;
pub mod quat;
pub mod replay;
mod state;
pub mod status;
pub mod task;
pub mod update;

pub use filter::{AttitudeEstimate, AttitudeFilter, Fused, GyroOutcome};
pub use measurement::{HeadingMeasurement, HeadingSource, TiltMeasurement, TiltObservation};
pub use motion::{Compensated, TrackMotion};
pub use params::{EstimatorParams, FilterSettings, MotionSettings, SensorLimits};
pub use quat::JplQuat;
pub use status::{Counters, Degradation, InputCounters, Rejection, RejectionCounts, Status};
pub use update::HeadingModel;
