//! Connections the link refused for their credentials, counted.
//!
//! Zenoh closes a connection whose user-password handshake fails (no credentials, an unknown
//! user, a wrong password) and logs it at DEBUG under its accept target, the message beginning
//! `UsrPwd extension`; it exposes no counter. This tracing layer counts those events so the
//! link's heartbeat shows them (`rejected`, reason `auth_refused`).

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing::{Level, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::{Filtered, Targets};
use tracing_subscriber::layer::Context;

const ACCEPT_TARGET: &str = "zenoh_transport::unicast::establishment::accept";

static REFUSED: AtomicU64 = AtomicU64::new(0);

/// Connections refused for their credentials since the link started.
pub fn refused() -> u64 {
    REFUSED.load(Ordering::Relaxed)
}

#[derive(Debug, Clone, Copy)]
pub struct CountRefusals;

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for CountRefusals {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let mut m = Message::default();
        event.record(&mut m);
        if m.0.contains("UsrPwd extension") {
            REFUSED.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The layer, seeing only Zenoh's accept-side handshake events.
pub fn layer() -> Filtered<CountRefusals, Targets, tracing_subscriber::Registry> {
    CountRefusals.with_filter(Targets::new().with_target(ACCEPT_TARGET, Level::DEBUG))
}
