//! The supervisor of the stair-climbing process set.
//!
//! It starts every process of `config/processes.toml`, watches each through three independent
//! signs of life (its exit, reaped with `waitpid`; its iceoryx2 node's liveness; its heartbeat
//! deadline, which also catches a process that is stopped or stuck rather than dead), restarts by
//! policy with a backoff and a limit, sequences the lifecycle of the estimator and the controller,
//! grants the drive permit only while that chain is healthy, and takes the operator's STOP and
//! CLIMB (`system/operator_request`): a STOP holds the controller inactive and the permit revoked
//! until a CLIMB, which resets the controller's climb sequence and lets the chain come up again.
//!
//! The decisions are a pure library, [`Supervisor`], driven by [`Event`]s with the time passed in
//! and answering with [`Action`]s; [`shell`] is the thin part that spawns, reaps, signals and talks
//! iceoryx2. Killing the supervisor does not stop the set: its children run in their own process
//! groups, and a restarted supervisor adopts the instances still running instead of starting
//! duplicates.

pub mod chain;
mod events;
pub mod managed;
pub mod notify;
pub mod operator;
pub mod permit;
pub mod restart;
mod set;
pub mod shell;

pub use events::Verdict;
pub use restart::Ended;
pub use set::{Action, Event, Instance, Phase, ProcId, Report, Supervisor};

/// Milliseconds (as configured) to nanoseconds (as the clock counts).
pub(crate) const fn ms(v: u64) -> u64 {
    v.saturating_mul(1_000_000)
}
