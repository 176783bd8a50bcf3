//! The set's topics in Foxglove's terms, for the two ways out of the machine: `stairctl view`
//! (the `foxglove` crate's WebSocket server) and `stairctl record` (its MCAP writer). Both put a
//! [`sink::FoxgloveSink`] on a `foxglove::Context` and drain the topics into it through the taps,
//! so a live view and a recording carry the same channels, schemas and times.

pub mod convert;
pub mod sink;

pub use convert::ClockOffset;
pub use sink::{FoxgloveSink, Pacing, ViewHealth};

use std::path::Path;

use stair_config::ConfigDir;

/// The staircase of a scenario file (default: the simulator's default scenario of the
/// configuration directory), to draw when the world is simulated.
pub fn staircase(
    config: Option<&Path>,
    scenario: Option<&Path>,
) -> anyhow::Result<stairsim::scenario::StaircaseParams> {
    let s: stairsim::scenario::Scenario = match scenario {
        Some(p) => stair_config::load(p)?,
        None => ConfigDir::discover(config)?.load("scenarios/paper_staircase.toml")?,
    };
    Ok(s.staircase)
}
