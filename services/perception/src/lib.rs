//! Perception for stair climbing (Helmick et al., IROS 2002, sections 3 and 4).
//!
//! Two plain, deterministic algorithms that turn one sensor sample into an absolute heading
//! relative to the flight (for the attitude Kalman filter) and the wall distances d_L, d_R (for the
//! centring controller):
//! - [`laser`]: straight wall segments in a laser scan (sliding window + random-sampling least
//!   median of squares), heading `mod(theta_wall, pi/2)`;
//! - [`vision`]: stair edges in a camera frame, heading `atan(-k / (y_m - y0))` per edge.
//!
//! Bad input never panics and never yields an invented heading: each algorithm returns either an
//! observation or a "no observation" with its reason. No clock, no I/O (except the log reader in
//! [`carmen`]), randomness seeded from the configuration.

pub mod angle;
pub mod carmen;
pub mod laser;
pub mod params;
pub mod replay;
pub mod task;
pub mod vision;

pub use params::PerceptionParams;
pub mod synth;
