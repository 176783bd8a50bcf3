//! The supervisor's vocabulary: what the shell tells the decisions ([`Event`]), what the decisions
//! ask of the shell ([`Action`]), and what is told to the operator ([`Report`]).

use shm_types::{DrivePermit, EstimatorStatus, FixedName, LifecycleCommand, OperatorCommand, ProcessState};

use crate::restart::Ended;

/// Index of a process in the set (its order in `processes.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ProcId(pub usize);

/// Something the shell observed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The process was started as `pid` (after an [`Action::Start`]).
    Spawned { id: ProcId, pid: u32 },
    /// The process could not be started (after an [`Action::Start`]).
    SpawnFailed { id: ProcId },
    /// A process found running when the supervisor started (its iceoryx2 node is alive).
    Adopt { id: ProcId, pid: u32 },
    /// Instance `pid` of the process ended.
    Ended { id: ProcId, pid: u32, how: Ended },
    /// A heartbeat, published at `at_ns`.
    Heartbeat {
        id: ProcId,
        pid: u32,
        state: ProcessState,
        core_mask: u64,
        at_ns: u64,
    },
    /// An answer to a lifecycle request, published at `at_ns`.
    Answer {
        id: ProcId,
        request_id: u64,
        state: ProcessState,
        accepted: bool,
        at_ns: u64,
    },
    /// An attitude estimate's status, published at `at_ns`.
    Attitude { status: EstimatorStatus, at_ns: u64 },
    /// An operator's request (`system/operator_request`) from `origin`, published at `at_ns`.
    Operator {
        origin: FixedName,
        request_id: u64,
        command: OperatorCommand,
        at_ns: u64,
    },
}

/// Something the shell must do, in the order given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Start the process; `restart` is false only for its first start.
    Start { id: ProcId, restart: bool },
    /// SIGKILL instance `pid` (it hung, or the estimator was lost).
    Kill { id: ProcId, pid: u32 },
    /// Publish a lifecycle request for the process (a retry keeps its id).
    Request {
        id: ProcId,
        request_id: u64,
        command: LifecycleCommand,
        retry: bool,
    },
    /// Publish this drive permit.
    Permit(DrivePermit),
    /// Answer an operator's request (`system/operator_response`); a repeated request is answered
    /// again, alike.
    OperatorAnswer {
        request_id: u64,
        command: OperatorCommand,
        accepted: bool,
        /// The operator's hold is in force after the request.
        held: bool,
    },
    /// Tell the operator.
    Report(Report),
}

/// What the supervisor tells the operator (logs, counters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    /// First heartbeat of an instance, `startup_ns` after it was started or adopted.
    Up {
        id: ProcId,
        pid: u32,
        core_mask: u64,
        startup_ns: u64,
    },
    Adopted {
        id: ProcId,
        pid: u32,
    },
    Ended {
        id: ProcId,
        pid: u32,
        how: Ended,
    },
    /// The supervisor itself did not run for `gap_ns` (the machine paused it): the time is not
    /// counted against any process's deadline.
    Stalled {
        gap_ns: u64,
    },
    /// No heartbeat for `silent_ns`: killed.
    Hung {
        id: ProcId,
        pid: u32,
        silent_ns: u64,
    },
    RestartScheduled {
        id: ProcId,
        delay_ns: u64,
        count: u32,
    },
    /// Too many restarts within the window: left stopped.
    GaveUp {
        id: ProcId,
        restarts: u32,
    },
    /// Ended and not restarted by its policy.
    Finished {
        id: ProcId,
        how: Ended,
    },
    /// A second instance of the process (not the one supervised) is heartbeating.
    Foreign {
        id: ProcId,
        pid: u32,
    },
    /// The estimator's attitude became OK / stopped being OK (the controller follows).
    EstimatorOk(bool),
    /// The estimator was OK and has not been for `not_ok_ns`: restarted.
    EstimatorLost {
        not_ok_ns: u64,
    },
    Refused {
        id: ProcId,
        command: LifecycleCommand,
        state: ProcessState,
    },
    Permit {
        granted: bool,
    },
    /// An operator's request and what became of it (`held`: the hold in force after it).
    Operator {
        origin: FixedName,
        request_id: u64,
        command: OperatorCommand,
        verdict: Verdict,
        held: bool,
        /// A request seen before (a client's retry): answered again, not carried out again.
        repeat: bool,
        /// From its publication to its handling, ns.
        delay_ns: u64,
    },
}

/// What the supervisor made of an operator's request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Carried out.
    Accepted,
    /// Not a command the supervisor knows: refused, and counted as a rejected input.
    UnknownCommand,
    /// The set has no drive chain: there is no climb to stop or start.
    NoDriveChain,
}

impl Verdict {
    pub fn accepted(self) -> bool {
        self == Self::Accepted
    }
}
