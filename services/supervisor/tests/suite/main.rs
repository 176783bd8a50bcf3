//! The supervisor's pure decisions, from events to actions, and the operator's hold.
//!
//! One test binary for the crate: every file here was a binary of its own, each linking and
//! monomorphising the same dependencies again (minutes of CI on two cores).

mod common;

mod decisions;
mod operator;
