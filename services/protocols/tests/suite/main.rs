//! The wire protocols' tests: recorded byte vectors and property tests of every parser.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod lms200_vectors;
mod prop_can;
mod prop_candump;
mod prop_lms200;
mod prop_tcm2;
mod robot_config;
mod tcm2_vectors;
