//! The controller's tests: the heading design, the closed loop, the sequencer, bad input, the task.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod bad_inputs;
mod closed_loop;
mod config_file;
mod heading_design;
mod sequencer;
mod task;
