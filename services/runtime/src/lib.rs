//! The runtime every process of the stair-climbing set is built on.
//!
//! A process is thin: it loads its configuration, starts a [`Runtime`], opens its typed ports from
//! the topic definitions of `shm_types`, and hands the runtime a handler for each wake-up. The runtime
//! owns everything the processes must do alike, so they do it the same way:
//! - the iceoryx2 node under the project's prefix ([`ipc`]);
//! - publishers that stamp every header and notify, subscribers that record each hop's latency
//!   ([`port`]);
//! - one WaitSet per process that sleeps until data arrives, reports inputs that fell silent past
//!   their deadline, and runs the periodic heartbeat and latency snapshot ([`event_loop`]);
//! - core pinning, SCHED_FIFO and `mlockall` where the OS allows, with a warning where not
//!   ([`realtime`]);
//! - clean shutdown on SIGINT/SIGTERM (iceoryx2's signal handling ends the WaitSet).

pub mod checkpoint;
pub mod clock;
mod error;
pub mod event_loop;
pub mod iceoryx;
pub mod lifecycle;
pub mod loss;
pub mod port;
pub mod realtime;
mod runtime;
pub mod telemetry;

pub use error::RuntimeError;
pub use event_loop::{Exit, Flow, Wake};
pub use lifecycle::{LifecycleEndpoint, Transition, process_name};
pub use port::{Input, Loan, Publisher, Received, Stamp, Subscriber};
pub use runtime::{Runtime, RuntimeOptions};
pub use telemetry::{HistogramId, LatencySummary, Telemetry};

/// Log to stderr with the filter in `$STAIR_LOG` (tracing syntax, default `info`), the same way in
/// every process so the supervisor's captured output reads alike.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("STAIR_LOG").unwrap_or_else(|_| "info".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
