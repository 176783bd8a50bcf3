//! stairctl's tests: the binary as an operator runs it (exit codes, recording, IMU replay, the
//! Foxglove view against a Python client).
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod exit_codes;
mod record;
mod replay_imu;
mod view;
