//! The simulator's tests: physics, sensors, the configuration and the realtime binary.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod config;
mod physics;
mod realtime;
mod sensors;
