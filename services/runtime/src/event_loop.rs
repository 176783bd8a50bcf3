//! The process's event loop: one WaitSet that sleeps until an input has data, an input's deadline
//! passes, or a timer fires; the heartbeat and latency snapshots ride on it too.

use std::cell::{Cell, RefCell};
use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use tracing::{debug, info};

use crate::{Input, Runtime, RuntimeError, clock};

/// Why the handler was called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// `inputs[i]` was notified: receive from it.
    Data(usize),
    /// `inputs[i]` has been silent for longer than its deadline.
    Deadline(usize),
    /// `timers[i]` fired.
    Timer(usize),
}

/// What the handler wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The handler returned [`Flow::Stop`].
    Stopped,
    /// SIGINT or SIGTERM.
    Signal,
}

impl Runtime {
    /// Run until the handler stops, a termination signal arrives, or the handler fails.
    ///
    /// `inputs` are waited on (with their deadlines), `timers` fire periodically, both in world time
    /// (`clock`: slowed by the run's real-time factor, if any). Each wake-up calls
    /// `handler` once; the processing-time histograms measure from that wake-up to each publish.
    pub fn run(
        &self,
        inputs: &[&dyn Input],
        timers: &[Duration],
        mut handler: impl FnMut(Wake) -> anyhow::Result<Flow>,
    ) -> anyhow::Result<Exit> {
        let ws_err = |e: String| RuntimeError::WaitSet(e);
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| ws_err(format!("{e:?}")))?;
        let mut input_guards = Vec::with_capacity(inputs.len());
        for input in inputs {
            let guard = match input.deadline() {
                Some(d) => waitset.attach_deadline(input.listener(), clock::real_duration(d)),
                None => waitset.attach_notification(input.listener()),
            }
            .map_err(|e| ws_err(format!("attaching {}: {e:?}", input.topic())))?;
            input_guards.push(guard);
        }
        let mut timer_guards = Vec::with_capacity(timers.len());
        for t in timers {
            timer_guards.push(
                waitset
                    .attach_interval(clock::real_duration(*t))
                    .map_err(|e| ws_err(format!("timer: {e:?}")))?,
            );
        }
        let heartbeat = waitset
            .attach_interval(clock::real_duration(self.options.heartbeat_period))
            .map_err(|e| ws_err(format!("heartbeat timer: {e:?}")))?;
        let latency = waitset
            .attach_interval(clock::real_duration(self.options.latency_period))
            .map_err(|e| ws_err(format!("latency timer: {e:?}")))?;

        // Samples may already be queued (history, or sent before this process's listener existed and
        // so never notified): offer every input once before sleeping.
        for i in 0..inputs.len() {
            self.telemetry.borrow_mut().cycle_start_ns = clock::monotonic_ns();
            let flow = handler(Wake::Data(i));
            self.telemetry.borrow_mut().cycle_start_ns = 0;
            if flow? == Flow::Stop {
                return Ok(Exit::Stopped);
            }
        }

        // Shared with the callback, which the loop below hands to the WaitSet more than once.
        let failure: RefCell<Option<anyhow::Error>> = RefCell::new(None);
        let stopped = Cell::new(false);
        let mut on_wake = |id: WaitSetAttachmentId<ipc::Service>| {
            self.telemetry.borrow_mut().cycle_start_ns = clock::monotonic_ns();
            let wake = if let Some(i) = input_guards.iter().position(|g| id.has_event_from(g)) {
                // Drain the notifications, or the WaitSet would wake again at once.
                if let Err(e) = inputs[i].listener().try_wait(|_| {}) {
                    *failure.borrow_mut() =
                        Some(ws_err(format!("listener of {}: {e:?}", inputs[i].topic())).into());
                    return CallbackProgression::Stop;
                }
                Some(Wake::Data(i))
            } else if let Some(i) = input_guards.iter().position(|g| id.has_missed_deadline(g)) {
                self.telemetry.borrow_mut().deadline_misses += 1;
                debug!(topic = inputs[i].topic(), "input deadline missed");
                Some(Wake::Deadline(i))
            } else if let Some(i) = timer_guards.iter().position(|g| id.has_event_from(g)) {
                Some(Wake::Timer(i))
            } else {
                let outcome = if id.has_event_from(&heartbeat) {
                    self.publish_heartbeat()
                } else if id.has_event_from(&latency) {
                    self.publish_latency()
                } else {
                    Ok(())
                };
                if let Err(e) = outcome {
                    *failure.borrow_mut() = Some(e.into());
                    return CallbackProgression::Stop;
                }
                None
            };
            let progression = match wake.map(&mut handler) {
                None | Some(Ok(Flow::Continue)) => CallbackProgression::Continue,
                Some(Ok(Flow::Stop)) => {
                    stopped.set(true);
                    CallbackProgression::Stop
                }
                Some(Err(e)) => {
                    *failure.borrow_mut() = Some(e);
                    CallbackProgression::Stop
                }
            };
            self.telemetry.borrow_mut().cycle_start_ns = 0;
            progression
        };
        loop {
            let result = waitset.wait_and_process(&mut on_wake);
            if let Some(e) = failure.borrow_mut().take() {
                return Err(e);
            }
            match result.map_err(|e| ws_err(format!("{e:?}")))? {
                WaitSetRunResult::TerminationRequest => {
                    info!(process = self.name(), "termination requested");
                    return Ok(Exit::Signal);
                }
                // Any other signal (SIGCONT after a SIGSTOP, SIGCHLD, ...) only interrupted the wait.
                WaitSetRunResult::Interrupt => debug!(process = self.name(), "wait interrupted; resuming"),
                _ if stopped.get() => return Ok(Exit::Stopped),
                other => return Err(ws_err(format!("wait ended unexpectedly: {other:?}")).into()),
            }
        }
    }
}
