//! What the Foxglove server refused, counted.
//!
//! The `foxglove` crate answers a malformed or impossible client message (not JSON, an unknown
//! operation, a subscription to a channel that does not exist, a binary frame of an unknown opcode)
//! with an error status to that client, and logs it at ERROR under
//! `foxglove::websocket::connected_client`; a client whose outbox is full has its oldest messages
//! dropped, logged at INFO (at most every 30 s). It exposes no counter of either, so this tracing
//! layer counts those events: the refusals one for one, the outbox reports as reports.

use std::sync::atomic::{AtomicU64, Ordering};

use tracing::{Level, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::{Filtered, Targets};
use tracing_subscriber::layer::Context;

const CLIENT_TARGET: &str = "foxglove::websocket::connected_client";
const OUTBOX_TARGET: &str = "foxglove::websocket::connected_client::send_lossy";

/// The counts, process-wide (the server's tasks log from its own threads).
#[derive(Debug)]
pub struct ServerCounters {
    refused: AtomicU64,
    outbox_full_reports: AtomicU64,
}

pub static SERVER: ServerCounters = ServerCounters {
    refused: AtomicU64::new(0),
    outbox_full_reports: AtomicU64::new(0),
};

impl ServerCounters {
    /// Client messages the server refused with an error status.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// Times the server reported a client's outbox full (throttled by the server: a lower bound
    /// of the episodes, not a count of the messages dropped).
    pub fn outbox_full_reports(&self) -> u64 {
        self.outbox_full_reports.load(Ordering::Relaxed)
    }
}

/// Counts the server's refusal and outbox events.
#[derive(Debug, Clone, Copy)]
pub struct CountServerEvents;

impl<S: Subscriber> Layer<S> for CountServerEvents {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        if meta.target() == OUTBOX_TARGET {
            SERVER.outbox_full_reports.fetch_add(1, Ordering::Relaxed);
        } else if *meta.level() == Level::ERROR && meta.target() == CLIENT_TARGET {
            SERVER.refused.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The layer, seeing only the server's events (anything else would enable every callsite).
pub fn layer() -> Filtered<CountServerEvents, Targets, tracing_subscriber::Registry> {
    CountServerEvents.with_filter(Targets::new().with_target("foxglove::websocket", Level::INFO))
}
