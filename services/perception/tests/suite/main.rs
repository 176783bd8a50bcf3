//! Perception's tests: the laser and vision estimators on synthetic, simulated and recorded data,
//! bad input, the task.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod bad_input;
mod carmen_accuracy;
mod config_file;
mod laser_synthetic;
mod task;
mod vision_stairsim;
mod vision_synthetic;
