//! The runtime every process of the stair-climbing set is built on.
//!
//! A process is thin: it loads its configuration, starts a [`Runtime`], opens its typed ports from
//! the topic definitions of `shm_types`, and hands the runtime a handler for each wake-up. The runtime
//! owns everything the processes must do alike, so they do it the same way:
//! - the iceoryx2 node under the project's prefix ([`ipc`]);
//! - publishers that stamp every header and notify, subscribers that record each hop's latency
//!   ([`port`]);
//! - one event loop per process that waits until data arrives (sleeping in a WaitSet, spinning, or
//!   both, as `processes.toml` says), reports inputs that fell silent past their deadline, and runs
//!   the periodic heartbeat and latency snapshot ([`event_loop`]);
//! - page faults, CPU time and hot-path allocations in every heartbeat ([`resources`]);
//! - core pinning, SCHED_FIFO and `mlockall` where the OS allows, with a warning where not
//!   ([`realtime`]);
//! - clean shutdown on SIGINT/SIGTERM (iceoryx2's signal handling ends the WaitSet).

pub mod checkpoint;
pub mod cli;
pub mod clock;
mod error;
pub mod event_loop;
mod fd_input;
pub mod iceoryx;
pub mod lifecycle;
pub mod loss;
pub mod port;
pub mod realtime;
pub mod resources;
mod runtime;
pub mod telemetry;

pub use error::RuntimeError;
pub use event_loop::{Exit, Flow, InputId, WaitMode, Wake};
pub use fd_input::FdInput;
pub use lifecycle::{LifecycleEndpoint, Transition, process_name};
pub use port::{Input, Loan, Publisher, Received, Stamp, Subscriber, Waitable};
pub use resources::CountingAllocator;
pub use runtime::{Runtime, RuntimeOptions};
pub use telemetry::{HistogramId, LatencySummary, Telemetry};

/// Environment variable with the log filter (`tracing` syntax, e.g. `info` or `warn,estimator=debug`).
pub const LOG_ENV: &str = "STAIR_LOG";
/// The level every binary logs at when `$STAIR_LOG` is unset: warnings and errors only, so a
/// healthy set's journal holds what needs a person's attention and nothing else (Zenoh's own
/// warnings about settings the link chose on purpose, such as no gossip, are left out).
pub const DEFAULT_LOG: &str = "warn,zenoh=error";

/// Log to stderr with the filter in `$STAIR_LOG` (default [`DEFAULT_LOG`]), the same way in every
/// binary so the supervisor's captured output and the journal read alike. ANSI colour only when
/// stderr is a terminal: under systemd or the supervisor it is a pipe or the journal, where escape
/// codes are noise. A filter that does not parse is reported in one line and the default used.
pub fn init_logging() {
    init_logging_with(tracing_subscriber::layer::Identity::new());
}

/// [`init_logging`] plus a layer of the caller's, which sees events whatever `STAIR_LOG` lets
/// through to stderr (give it its own filter: unfiltered, it enables every callsite). `stairctl`
/// counts with one what its libraries only log (the Foxglove server's refusals).
pub fn init_logging_with<L>(extra: L)
where
    L: tracing_subscriber::Layer<tracing_subscriber::Registry> + Send + Sync + 'static,
{
    use std::io::IsTerminal;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::{Layer, fmt};
    let filter = match std::env::var(LOG_ENV) {
        Ok(text) => tracing_subscriber::EnvFilter::try_new(&text).unwrap_or_else(|e| {
            eprintln!("{LOG_ENV}={text:?} is not a log filter ({e}); logging at {DEFAULT_LOG}");
            DEFAULT_LOG.into()
        }),
        Err(_) => DEFAULT_LOG.into(),
    };
    let stderr = fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_filter(filter);
    let _ = tracing_subscriber::registry().with(extra).with(stderr).try_init();
}
