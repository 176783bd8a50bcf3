//! The supervisor's wait loop: one WaitSet over its inputs, its tick, and its heartbeat and
//! latency timers, like the runtime's `Runtime::run`, with one difference that matters here.
//!
//! A WaitSet reports *any* interrupted wait (EINTR) as `Interrupt`: a SIGSTOP/SIGCONT of the
//! process (`stairctl fault stop`/`cont`), or a debugger attaching, not only SIGINT. `Runtime::run`
//! ends on it; for the supervisor that would stop the whole set. This loop ends only on a real
//! termination request (SIGINT/SIGTERM) and carries on after any other interruption.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use iceoryx2_bb_posix::signal::SignalHandler;
use stair_runtime::{Input, Runtime, clock};
use tracing::{debug, warn};

/// Wait until SIGINT/SIGTERM; `on_wake(timer)` runs for every input notification (`false`) and
/// every tick (`true`), and once at the start (queued samples are never notified).
pub fn run_until_terminated(
    rt: &Runtime,
    inputs: &[&dyn Input],
    tick: Duration,
    mut on_wake: impl FnMut(bool),
) -> anyhow::Result<()> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let mut guards = Vec::with_capacity(inputs.len());
    for input in inputs {
        guards.push(
            waitset
                .attach_notification(input.waitable())
                .map_err(|e| anyhow::anyhow!("attaching {}: {e:?}", input.name()))?,
        );
    }
    let attach = |d: Duration| {
        waitset
            .attach_interval(clock::real_duration(d))
            .map_err(|e| anyhow::anyhow!("timer: {e:?}"))
    };
    let tick_guard = attach(tick)?;
    let heartbeat = attach(rt.options().heartbeat_period)?;
    let latency = attach(rt.options().latency_period)?;

    let mut wake = |timer: bool| {
        rt.telemetry().cycle_start_ns = clock::monotonic_ns();
        on_wake(timer);
        rt.telemetry().cycle_start_ns = 0;
    };
    wake(true);
    loop {
        let result = waitset.wait_and_process(|id| {
            if let Some(i) = guards.iter().position(|g| id.has_event_from(g)) {
                // Drain the notifications, or the WaitSet would wake again at once.
                if let Err(e) = inputs[i].clear_wake() {
                    warn!("input {}: {e}", inputs[i].name());
                }
                wake(false);
            } else if id.has_event_from(&tick_guard) {
                // A tick drains every input anyway; one with data whose notification iceoryx2
                // lost (see stair_runtime's event loop) gets its listener reset here too.
                for input in inputs.iter().filter(|i| i.has_data()) {
                    if let Err(e) = input.clear_wake() {
                        warn!("input {}: {e}", input.name());
                    }
                }
                wake(true);
            } else if id.has_event_from(&heartbeat) {
                if let Err(e) = rt.publish_heartbeat() {
                    warn!("{e}");
                }
            } else if id.has_event_from(&latency)
                && let Err(e) = rt.publish_latency()
            {
                warn!("{e}");
            }
            CallbackProgression::Continue
        });
        match result.map_err(|e| anyhow::anyhow!("wait: {e:?}"))? {
            WaitSetRunResult::TerminationRequest => return Ok(()),
            WaitSetRunResult::Interrupt if SignalHandler::termination_requested() => return Ok(()),
            WaitSetRunResult::Interrupt => {
                debug!("wait interrupted without a termination request; continuing")
            }
            other => anyhow::bail!("wait ended unexpectedly: {other:?}"),
        }
    }
}
