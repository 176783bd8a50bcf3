//! The evaluation harness's tests: climbs, sensor and estimator accuracy, perception in motion, the
//! configuration.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod climbs;
mod config_file;
mod estimator_accuracy;
mod perception_in_motion;
mod sensor_accuracy;
