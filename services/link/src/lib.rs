//! The ground-station link: the robot's telemetry to Zenoh key expressions under
//! `stair/<robot>/`, and operator commands back to the supervisor.
//!
//! The library is the pure part ([`task::LinkTask`], [`commands::Commands`], [`budget::Budget`])
//! plus what clients share with the link: the key expressions ([`keys`]) and the Zenoh
//! configurations ([`session`]). The `link` binary is the thin shell between iceoryx2 and Zenoh.

pub mod budget;
pub mod commands;
pub mod config;
pub mod keys;
pub mod queue;
pub mod refusals;
pub mod session;
pub mod task;

pub use config::LinkConfig;
pub use keys::RobotKeys;
