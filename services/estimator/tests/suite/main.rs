//! The estimator's tests: the filter against recorded and synthetic motion, bad input, gating, late
//! measurements, the task.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod bad_input;
mod broad_replay;
mod convergence;
mod covariance_property;
mod gating;
mod late_measurements;
mod task;
