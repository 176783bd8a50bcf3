//! Synthetic sensor data with known truth, for tests, benches and the accuracy figures.
//!
//! These are small, exact models (a ray caster of straight walls; a pinhole ray caster of a
//! staircase), not the simulator: they exist so the algorithms can be checked against ground truth
//! without any other crate. Everything is deterministic given the generator passed in.

pub mod frame;
pub mod scan;
