//! The process's event loop: it waits until an input has data, an input's deadline passes, or a
//! timer fires, and calls the process's handler once per wake-up; the heartbeat and latency
//! snapshots ride on it too.
//!
//! How it waits is the process's [`WaitMode`] (`wait` in `processes.toml`):
//! - [`blocking`]: one WaitSet that sleeps (no CPU while idle, a scheduler wake-up per hop), and
//!   optionally a bounded spin after each wake-up, for a chain whose next stage answers within it;
//! - [`spinning`]: poll every input and keep the timers by the clock, never sleeping.
//!
//! Either way the handler sees the same [`Wake`]s, so a process does not know how it waits.

mod anticipate;
mod blocking;
mod spinning;
mod timer_fd;
mod turns;

use std::cell::RefCell;
use std::time::Duration;

use stair_config::processes::WaitStrategy;

use crate::{Input, Runtime, clock, resources};

/// Why the handler was called.
///
/// An input's wake-up names the input itself, not its place in the list handed to
/// [`Runtime::run`]: a handler routes with `Wake::Data(id) if id.is(&attitude)`, so reordering the
/// list can never send samples to the wrong arm, and a wake-up no arm claims is an error
/// ([`Wake::unrouted`]) rather than someone else's data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// This input was notified: receive from it.
    Data(InputId),
    /// This input has been silent for longer than its deadline.
    Deadline(InputId),
    /// `timers[i]` fired.
    Timer(usize),
}

impl Wake {
    /// The error for a wake-up no arm of the handler routes (a programming fault of the process,
    /// reported instead of silently dropped).
    pub fn unrouted(self) -> anyhow::Error {
        anyhow::anyhow!("wake-up {self:?} is routed to no handler")
    }
}

/// Which input woke the loop: the input's own address, stable while [`Runtime::run`] borrows it.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct InputId(usize);

impl InputId {
    pub fn of(input: &dyn Input) -> Self {
        Self(std::ptr::from_ref(input).cast::<()>().addr())
    }

    /// This id is `input`'s.
    pub fn is(self, input: &dyn Input) -> bool {
        self == Self::of(input)
    }
}

impl std::fmt::Debug for InputId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "InputId({:#x})", self.0)
    }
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

/// How the loop waits for its inputs (from [`WaitStrategy`] and `spin_window_us`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WaitMode {
    #[default]
    Block,
    /// Block, but after each wake-up poll the inputs for this long (machine time) first.
    SpinThenBlock {
        window: Duration,
    },
    Spin,
}

impl WaitMode {
    pub fn of(strategy: WaitStrategy, spin_window_us: u64) -> Self {
        match strategy {
            WaitStrategy::Block => Self::Block,
            WaitStrategy::SpinThenBlock => Self::SpinThenBlock {
                window: Duration::from_micros(spin_window_us),
            },
            WaitStrategy::Spin => Self::Spin,
        }
    }

    /// The code the heartbeat reports (`ResourceUsage::wait_strategy`).
    pub fn code(self) -> u8 {
        match self {
            Self::Block => 0,
            Self::SpinThenBlock { .. } => 1,
            Self::Spin => 2,
        }
    }
}

/// Calls the handler for one wake-up, with the cycle's bookkeeping around it.
type Dispatch<'a> = dyn Fn(Wake) -> anyhow::Result<Flow> + 'a;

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
        handler: impl FnMut(Wake) -> anyhow::Result<Flow>,
    ) -> anyhow::Result<Exit> {
        let handler = RefCell::new(handler);
        self.telemetry
            .borrow_mut()
            .loop_started(resources::thread_allocations());
        let dispatch = |wake: Wake| -> anyhow::Result<Flow> {
            if matches!(wake, Wake::Data(_)) && self.options.wait != WaitMode::Spin {
                // Outside the hot path's accounting: a new publisher's connection allocates (a
                // spinner connects between rounds instead).
                inputs.iter().for_each(|i| i.connect_publishers());
            }
            {
                let mut t = self.telemetry.borrow_mut();
                t.cycle_start_ns = clock::monotonic_ns();
                t.cycle_newest_wait_ns = None;
            }
            let (before, loans_before) = (resources::thread_allocations(), resources::thread_loans());
            let data = matches!(wake, Wake::Data(_));
            resources::set_hot_path(data);
            let flow = (handler.borrow_mut())(wake);
            resources::set_hot_path(false);
            let mut t = self.telemetry.borrow_mut();
            t.cycle_start_ns = 0;
            if let (true, Some(before), Some(after)) = (data, before, resources::thread_allocations()) {
                let loans = resources::thread_loans() - loans_before;
                t.resources.hot_path_loans += loans;
                t.resources.hot_path_allocations += (after - before).saturating_sub(loans);
            }
            flow
        };

        // Samples may already be queued (history, or sent before this process's listener existed and
        // so never notified): offer every input once before waiting.
        for input in inputs {
            if dispatch(Wake::Data(InputId::of(*input)))? == Flow::Stop {
                return Ok(Exit::Stopped);
            }
        }
        match self.options.wait {
            WaitMode::Block => blocking::run(self, inputs, timers, &dispatch, None),
            WaitMode::SpinThenBlock { window } => {
                blocking::run(self, inputs, timers, &dispatch, Some(window))
            }
            WaitMode::Spin => spinning::run(self, inputs, timers, &dispatch),
        }
    }
}
