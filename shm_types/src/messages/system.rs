//! Heartbeats, latency snapshots and lifecycle requests: the system's own traffic.

use iceoryx2::prelude::ZeroCopySend;

use crate::{FixedName, SourceId};

/// A process's lifecycle state, as reported in its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.ProcessState.v1")]
#[repr(C)]
pub struct ProcessState(pub u8);

impl ProcessState {
    pub const STARTING: Self = Self(0);
    /// Configured but not acting (estimator not publishing estimates, controller commanding zero).
    pub const INACTIVE: Self = Self(1);
    pub const ACTIVE: Self = Self(2);
    /// Running, but an input is stale or a device is silent.
    pub const DEGRADED: Self = Self(3);
    pub const STOPPING: Self = Self(4);

    pub fn name(self) -> &'static str {
        match self {
            Self::STARTING => "starting",
            Self::INACTIVE => "inactive",
            Self::ACTIVE => "active",
            Self::DEGRADED => "degraded",
            Self::STOPPING => "stopping",
            _ => "unknown",
        }
    }
}

/// A named counter a process reports beside the standard ones (for example "no_edges").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.NamedCounter.v1")]
#[repr(C)]
pub struct NamedCounter {
    pub name: FixedName,
    pub value: u64,
}

/// Samples one subscriber of a process lost from one publisher of a topic: the gaps in that
/// publisher's sequence numbers (each publisher numbers its own samples, so gaps are only
/// meaningful per publisher, never across the publishers of a shared topic such as `can/bus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.PublisherLoss.v1")]
#[repr(C)]
pub struct PublisherLoss {
    pub topic: FixedName,
    /// The publisher (its header's source id: the publishing process's name hashed).
    pub source: SourceId,
    pub _reserved: u32,
    pub lost: u64,
}

/// What a process costs the machine and whether its hot path stays clean: the realtime hygiene
/// an operator checks on a robot (page faults in steady state stall a loop for microseconds to
/// milliseconds; an allocation can take a lock or fault a page).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.ResourceUsage.v1")]
#[repr(C)]
pub struct ResourceUsage {
    /// `getrusage`: page faults served without I/O, since the process started.
    pub page_faults_minor: u64,
    /// `getrusage`: page faults that needed I/O, since the process started.
    pub page_faults_major: u64,
    /// CPU time (user + system) since the process started, ns.
    pub cpu_ns: u64,
    /// Heap allocations made while handling input data (the hot path), since the loop started,
    /// beyond the one iceoryx2 0.10 makes per loaned sample (those are `hot_path_loans`).
    pub hot_path_allocations: u64,
    /// Samples loaned (published) while handling input data, since the loop started.
    pub hot_path_loans: u64,
    /// Heap allocations of the event loop's thread since the loop started, everything included
    /// (heartbeats, latency snapshots, the WaitSet).
    pub loop_allocations: u64,
    /// 1 when the allocation counts are real (the binary installed the runtime's counting
    /// allocator), 0 when they are not measured.
    pub allocations_counted: u8,
    /// 1 when `mlockall` succeeded.
    pub memory_locked: u8,
    /// The event loop's wait strategy: 0 block, 1 spin-then-block, 2 spin.
    pub wait_strategy: u8,
    pub _reserved: [u8; 5],
}

impl ResourceUsage {
    pub fn wait_strategy_name(&self) -> &'static str {
        match self.wait_strategy {
            0 => "block",
            1 => "spin_then_block",
            2 => "spin",
            _ => "unknown",
        }
    }
}

/// Every process's periodic proof of life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.Heartbeat.v4")]
#[repr(C)]
pub struct Heartbeat {
    pub process: FixedName,
    pub pid: u32,
    pub state: ProcessState,
    pub _reserved: [u8; 3],
    /// When the process started, CLOCK_MONOTONIC ns.
    pub started_ns: u64,
    pub samples_in: u64,
    pub samples_out: u64,
    /// Inputs refused as malformed, implausible or out of order.
    pub rejected: u64,
    /// Input deadlines missed (a silent sensor or upstream process).
    pub deadline_misses: u64,
    /// Bit mask of the CPU cores the process is pinned to (0: not pinned).
    pub core_mask: u64,
    /// Process-specific counters; unused slots have an empty name.
    pub counters: [NamedCounter; Heartbeat::MAX_COUNTERS],
    /// Losses by (topic, publisher), the first [`Heartbeat::MAX_LOSSES`] pairs that lost anything;
    /// unused slots have an empty topic. The counter `samples_lost` is the total over every pair,
    /// including any that did not fit here.
    pub losses: [PublisherLoss; Heartbeat::MAX_LOSSES],
    pub resources: ResourceUsage,
}

impl Heartbeat {
    pub const MAX_COUNTERS: usize = 24;
    pub const MAX_LOSSES: usize = 8;

    /// The named counter's value, 0 when this heartbeat carries none of that name (a counter
    /// appears with its first count).
    pub fn counter(&self, name: &str) -> u64 {
        self.counters
            .iter()
            .find(|c| c.name.as_str() == name)
            .map_or(0, |c| c.value)
    }
}

/// What a latency histogram measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.LatencyKind.v1")]
#[repr(C)]
pub struct LatencyKind(pub u8);

impl LatencyKind {
    /// Publish-to-receive time of one input topic.
    pub const HOP: Self = Self(0);
    /// From the wake-up that started a cycle to the publication of one output.
    pub const PROCESSING: Self = Self(1);
    /// Sensor acquisition to actuation (at the actuator gate).
    pub const LOOP: Self = Self(2);
    /// Intervals between successive cycles (period jitter).
    pub const PERIOD: Self = Self(3);
    /// What one publish costs its publisher: the sample's send plus the notification of its
    /// readers (a syscall per reader that has drained its last one; nothing for one still
    /// notified).
    pub const NOTIFY: Self = Self(4);
    /// From a sample's publication to the wake-up (or the poll) of the cycle that received it:
    /// the publish, the notification and the scheduler's wake-up. A hop less this is the
    /// subscriber's own dispatch and receive.
    pub const WAKE: Self = Self(5);

    pub fn name(self) -> &'static str {
        match self {
            Self::HOP => "hop",
            Self::PROCESSING => "processing",
            Self::LOOP => "loop",
            Self::PERIOD => "period",
            Self::NOTIFY => "notify",
            Self::WAKE => "wake",
            _ => "unknown",
        }
    }
}

/// One HdrHistogram (nanoseconds), cumulative since the process started, serialised in the standard
/// V2 compressed format so the tools can merge snapshots and write standard histogram logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("stair.LatencySnapshot.v2")]
#[repr(C)]
pub struct LatencySnapshot {
    pub process: FixedName,
    /// The topic or hop the histogram is about (for example "estimator/attitude").
    pub channel: FixedName,
    pub kind: LatencyKind,
    pub _reserved: [u8; 3],
    pub pid: u32,
    /// When the process started: a new value means the histogram restarted from zero.
    pub started_ns: u64,
    /// When the histogram began to accumulate (created with its port), CLOCK_MONOTONIC ns: with
    /// `taken_ns`, the window the cumulative histogram covers.
    pub since_ns: u64,
    pub taken_ns: u64,
    /// Number of valid bytes of `encoded`.
    pub encoded_len: u32,
    pub _reserved2: u32,
    pub encoded: [u8; LatencySnapshot::CAPACITY],
}

impl LatencySnapshot {
    pub const CAPACITY: usize = 8192;
}

/// A supervisor command to a managed process (estimator, controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.LifecycleRequest.v1")]
#[repr(C)]
pub struct LifecycleRequest {
    /// The process the request is for.
    pub target: FixedName,
    pub request_id: u64,
    pub command: LifecycleCommand,
    pub _reserved: [u8; 7],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.LifecycleCommand.v1")]
#[repr(C)]
pub struct LifecycleCommand(pub u8);

impl LifecycleCommand {
    pub const CONFIGURE: Self = Self(0);
    pub const ACTIVATE: Self = Self(1);
    pub const DEACTIVATE: Self = Self(2);
    /// Drop all state and start over (the estimator re-converges from nothing).
    pub const RESET: Self = Self(3);
}

/// The managed process's answer to a [`LifecycleRequest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.LifecycleResponse.v1")]
#[repr(C)]
pub struct LifecycleResponse {
    pub process: FixedName,
    pub request_id: u64,
    /// The state after handling the request.
    pub state: ProcessState,
    /// 1 when the request was carried out.
    pub accepted: u8,
    pub _reserved: [u8; 6],
}

/// An operator's command to the set, from the ground station (the `link` process) or a local
/// tool. It goes to the supervisor, which alone decides: a command never reaches the controller
/// or the actuator gate directly, and a climb is only driven under a granted drive permit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.OperatorRequest.v1")]
#[repr(C)]
pub struct OperatorRequest {
    /// Unique per sender (the answer carries it back; a repeated id is answered, not redone).
    pub request_id: u64,
    /// Who sent it (the ground station's user, or the tool's name), for the log.
    pub origin: FixedName,
    pub command: OperatorCommand,
    pub _reserved: [u8; 7],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.OperatorCommand.v1")]
#[repr(C)]
pub struct OperatorCommand(pub u8);

impl OperatorCommand {
    /// Revoke the drive permit and deactivate the controller, and keep them so until a CLIMB.
    pub const STOP: Self = Self(0);
    /// Lift a STOP and begin a climb from where the robot stands: the controller's sequence is
    /// reset, then activated, and the permit is granted once the chain is healthy.
    pub const CLIMB: Self = Self(1);

    pub fn name(self) -> &'static str {
        match self {
            Self::STOP => "stop",
            Self::CLIMB => "climb",
            _ => "unknown",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Self::STOP, Self::CLIMB].into_iter().find(|c| c.name() == name)
    }
}

/// The supervisor's answer to an [`OperatorRequest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.OperatorResponse.v1")]
#[repr(C)]
pub struct OperatorResponse {
    pub request_id: u64,
    pub command: OperatorCommand,
    /// 1 when the command was taken (0: unknown command, or the set has no drive chain).
    pub accepted: u8,
    /// 1 while the operator's STOP holds the permit revoked.
    pub held: u8,
    pub _reserved: [u8; 5],
}

/// The small payload of `stairctl bench ipc`: 64 bytes, the size of a typical sensor sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("stair.BenchSmall.v1")]
#[repr(C)]
pub struct BenchSmall {
    pub seq: u64,
    pub data: [u64; 7],
}
