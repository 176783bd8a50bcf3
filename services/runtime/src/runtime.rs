use std::cell::{RefCell, RefMut};
use std::rc::Rc;
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use shm_types::{Heartbeat, LatencySnapshot, Message, ProcessState, Topic, topics};
use stair_config::ConfigDir;
use stair_config::ipc::IpcConfig;
use stair_config::processes::ProcessSet;

use crate::error::reason;
use crate::event_loop::WaitMode;
use crate::port::LoansAhead;
use crate::realtime::{self, RealtimeReport};
use crate::resources;
use crate::telemetry::{SharedTelemetry, Telemetry};
use crate::{Publisher, RuntimeError, Stamp, Subscriber, clock};

/// How a process runs: where, at what priority, and how often it reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RuntimeOptions {
    pub cores: Vec<usize>,
    pub priority: u8,
    pub lock_memory: bool,
    pub heartbeat_period: Duration,
    pub latency_period: Duration,
    /// Publish heartbeats and latency snapshots. Off only for observers (the operator's tools), which
    /// must not show up as processes of the set.
    pub publish_telemetry: bool,
    /// How the event loop waits for inputs.
    pub wait: WaitMode,
}

impl Default for RuntimeOptions {
    /// No pinning, the normal scheduler, no memory locking: what a tool or a test wants.
    fn default() -> Self {
        Self {
            cores: Vec::new(),
            priority: 0,
            lock_memory: false,
            heartbeat_period: Duration::from_millis(50),
            latency_period: Duration::from_secs(1),
            publish_telemetry: true,
            wait: WaitMode::Block,
        }
    }
}

impl RuntimeOptions {
    /// The options of process `name` in the process set (defaults for the reporting periods when the
    /// set does not list it, as for tools).
    pub fn for_process(set: &ProcessSet, name: &str) -> Self {
        let spec = set.processes.iter().find(|p| p.name == name);
        Self {
            cores: spec.map(|p| p.cores.clone()).unwrap_or_default(),
            priority: spec.map_or(0, |p| p.priority),
            lock_memory: spec.is_some() && set.runtime.lock_memory,
            heartbeat_period: Duration::from_millis(set.runtime.heartbeat_period_ms),
            latency_period: Duration::from_millis(set.runtime.latency_snapshot_period_ms),
            publish_telemetry: true,
            wait: spec.map_or(WaitMode::Block, |p| WaitMode::of(p.wait, p.spin_window_us)),
        }
    }
}

/// One process's node, ports, telemetry and event loop.
pub struct Runtime {
    name: String,
    // Field order is drop order: ports before the node that owns them.
    heartbeat: Option<Publisher<Heartbeat>>,
    latency: Option<Publisher<LatencySnapshot>>,
    pub(crate) loans_ahead: LoansAhead,
    pub(crate) telemetry: SharedTelemetry,
    pub(crate) options: RuntimeOptions,
    realtime: RealtimeReport,
    config: Config,
    node: Node<ipc::Service>,
}

impl core::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Runtime")
            .field("name", &self.name)
            .field("options", &self.options)
            .finish()
    }
}

impl Runtime {
    /// Start process `name` with the configuration directory's `ipc.toml` and its entry of
    /// `processes.toml` (pinning, priority, reporting periods).
    pub fn from_config(name: &str, dir: &ConfigDir) -> Result<Self, RuntimeError> {
        let ipc = IpcConfig::load(dir)?;
        let set: ProcessSet = dir.load("processes.toml")?;
        Self::start(name, &ipc, RuntimeOptions::for_process(&set, name))
    }

    /// Create the node, apply the realtime settings and open the system topics.
    pub fn start(name: &str, ipc: &IpcConfig, options: RuntimeOptions) -> Result<Self, RuntimeError> {
        // iceoryx2 installs its SIGINT/SIGTERM capture lazily, on the first wait; install it now so a
        // signal that arrives before the event loop starts ends the process cleanly, not abruptly.
        let _ = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
        // The run's time scale first: every stamp from here on is world time.
        crate::clock::init()?;
        resources::init_tracing();
        let realtime = realtime::apply(name, &options.cores, options.priority, options.lock_memory);
        let config = crate::iceoryx::iceoryx2_config(ipc)?;
        let node_err = |e: String| RuntimeError::Node {
            name: name.to_string(),
            reason: e,
        };
        let node_name: NodeName = name.try_into().map_err(|e| node_err(reason(e)))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|e| node_err(reason(e)))?;
        let mut t = Telemetry::new(name, clock::monotonic_ns());
        t.core_mask = realtime.core_mask();
        t.resources.memory_locked = u8::from(realtime.memory_locked);
        t.resources.wait_strategy = options.wait.code();
        let telemetry = Rc::new(RefCell::new(t));
        let (heartbeat, latency) = if options.publish_telemetry {
            (
                Some(Publisher::create(
                    &node,
                    &topics::HEARTBEAT,
                    name,
                    telemetry.clone(),
                    None,
                )?),
                Some(Publisher::create(
                    &node,
                    &topics::LATENCY,
                    name,
                    telemetry.clone(),
                    None,
                )?),
            )
        } else {
            (None, None)
        };
        Ok(Self {
            name: name.to_string(),
            heartbeat,
            latency,
            loans_ahead: LoansAhead::default(),
            telemetry,
            options,
            realtime,
            config,
            node,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The iceoryx2 configuration in force (prefix, root path), for `Node::list` and friends.
    pub fn ipc_config(&self) -> &Config {
        &self.config
    }

    pub fn realtime(&self) -> &RealtimeReport {
        &self.realtime
    }

    pub fn options(&self) -> &RuntimeOptions {
        &self.options
    }

    pub fn publisher<T: Message>(&self, topic: &Topic<T>) -> Result<Publisher<T>, RuntimeError> {
        Publisher::create(
            &self.node,
            topic,
            &self.name,
            self.telemetry.clone(),
            Some(&self.loans_ahead),
        )
    }

    /// Loan every publisher's next sample now, between data, so that the next publication does
    /// not pay for the loan (see `port::LoanPort`). The spinning loops call it in their rounds
    /// without data; a blocking process loans on demand, since a loan before it sleeps would
    /// delay the stage it just woke on its core.
    pub fn loan_ahead(&self) {
        self.loans_ahead.borrow_mut().retain(|port| match port.upgrade() {
            Some(port) => {
                port.loan_ahead();
                true
            }
            None => false,
        });
    }

    /// A subscriber; `deadline` is the longest silence tolerated before the loop reports it.
    pub fn subscriber<T: Message>(
        &self,
        topic: &Topic<T>,
        deadline: Option<Duration>,
    ) -> Result<Subscriber<T>, RuntimeError> {
        Subscriber::create(
            &self.node,
            topic,
            deadline,
            topic.qos.subscriber_buffer,
            self.telemetry.clone(),
        )
    }

    /// A recorder's subscriber: the topic's `recorder_buffer` deep, so a recorder that drains in
    /// batches loses nothing (a replay needs every sample).
    pub fn recorder_subscriber<T: Message>(&self, topic: &Topic<T>) -> Result<Subscriber<T>, RuntimeError> {
        Subscriber::create(
            &self.node,
            topic,
            None,
            topic.qos.recorder_buffer,
            self.telemetry.clone(),
        )
    }

    /// Counters and histograms, to record what only the process knows (rejections, loop latency).
    pub fn telemetry(&self) -> RefMut<'_, Telemetry> {
        self.telemetry.borrow_mut()
    }

    pub fn set_state(&self, state: ProcessState) {
        self.telemetry.borrow_mut().state = state;
    }

    pub fn state(&self) -> ProcessState {
        self.telemetry.borrow().state
    }

    /// Start an observer: a node with subscribers for the operator's tools, publishing nothing of its
    /// own, so it never appears among the set's processes.
    pub fn observer(name: &str, ipc: &IpcConfig) -> Result<Self, RuntimeError> {
        Self::start(
            name,
            ipc,
            RuntimeOptions {
                publish_telemetry: false,
                ..RuntimeOptions::default()
            },
        )
    }

    /// Publish a heartbeat now (the event loop does so periodically).
    pub fn publish_heartbeat(&self) -> Result<(), RuntimeError> {
        let Some(p) = &self.heartbeat else { return Ok(()) };
        let hb = {
            let mut t = self.telemetry.borrow_mut();
            t.update_resources(resources::usage(), resources::thread_allocations());
            t.heartbeat()
        };
        let now = clock::monotonic_ns();
        self.send_untimed(p, &hb, now)
    }

    /// Publish one latency snapshot per histogram now (the event loop does so periodically).
    pub fn publish_latency(&self) -> Result<(), RuntimeError> {
        let Some(p) = &self.latency else { return Ok(()) };
        let now = clock::monotonic_ns();
        let mut snaps = Vec::new();
        self.telemetry.borrow_mut().snapshots(now, |s| snaps.push(*s));
        for s in &snaps {
            self.send_untimed(p, s, now)?;
        }
        Ok(())
    }

    /// System traffic must not count as the cycle's processing time.
    fn send_untimed<T: Message + Copy>(&self, p: &Publisher<T>, v: &T, now: u64) -> Result<(), RuntimeError> {
        let start = core::mem::take(&mut self.telemetry.borrow_mut().cycle_start_ns);
        let result = p.send(Stamp::sensor(now), v);
        let mut t = self.telemetry.borrow_mut();
        t.cycle_start_ns = start;
        t.samples_out -= u64::from(result.is_ok());
        result
    }
}
