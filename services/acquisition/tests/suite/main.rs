//! Acquisition's tests: the serial drivers on pseudo-terminals, the CANopen master against
//! simulated drives, the configuration.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod config;
mod master_vs_drives;
mod serial_drivers;
