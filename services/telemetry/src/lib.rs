//! What is said about a running set outside it: `stairctl status` and `stairctl latency` on the
//! robot, and the ground-station link that serves the same objects over Zenoh. One definition, so
//! `stairctl status --json` and `stair/<robot>/status` can never drift apart, and a remote
//! `stairctl status --remote` reads back exactly what a local one prints.
//!
//! Plain code over received samples: no ports, no clock (the time is passed in).

pub mod events;
pub mod latency;
pub mod status;

pub use events::{ProcessEvent, ProcessTracker};
pub use latency::{LatencyBook, LatencyReport, Latest, Percentiles, Row};
pub use status::{HeartbeatWindow, Loss, ProcessStatus, StatusReport};
