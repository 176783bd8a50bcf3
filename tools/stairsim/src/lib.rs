//! The stair-climb simulator (library): physics of the tracked robot on a staircase, the models of
//! its sensors, and a fast in-process mode that runs a whole climb against an [`Autonomy`].
//!
//! Everything is deterministic for a seed, steps at a fixed rate and reads no clock. The robot is
//! the one of `config/robot.toml`; the world (staircase, disturbances, imperfections) comes from a
//! scenario in `config/scenarios/`, which no algorithm may read.

pub mod devices;
pub mod ending;
pub mod fast;
pub mod geometry;
pub mod metrics;
pub mod realtime;
pub mod scenario;
pub mod sensors;
pub mod simulator;
pub mod truth;
pub mod vehicle;

pub use fast::{Autonomy, TrackFeedback, run_climb, run_climb_observed};
pub use geometry::Staircase;
pub use metrics::{ClimbReport, Outcome};
pub use scenario::Scenario;
pub use simulator::{Delivery, Simulator};
pub use truth::Truth;
pub use vehicle::{Command, Phase, Vehicle, VehicleModel};
