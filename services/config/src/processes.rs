//! The process set (`config/processes.toml`): which processes run, where, at what priority, and
//! what the runtime inside each of them does (heartbeats, latency snapshots, memory locking).

use serde::Deserialize;

use crate::{Validate, Validator};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSet {
    /// Settings every process's runtime uses unless its entry overrides them.
    pub runtime: RuntimeSettings,
    #[serde(rename = "process")]
    pub processes: Vec<ProcessSpec>,
}

/// What the shared runtime does inside each process.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeSettings {
    pub heartbeat_period_ms: u64,
    pub latency_snapshot_period_ms: u64,
    /// `mlockall` so page faults never stall the hot path (warns where the OS refuses).
    pub lock_memory: bool,
}

/// One process of the set.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    /// Unique name; also the iceoryx2 node name and the source of its heartbeats.
    pub name: String,
    /// The executable (looked up beside the supervisor's own binary, then on PATH).
    pub executable: String,
    #[serde(default)]
    pub args: Vec<String>,
    /// CPU cores the process is pinned to; empty = no pinning.
    #[serde(default)]
    pub cores: Vec<usize>,
    /// SCHED_FIFO priority 1..=99; 0 = the normal scheduler.
    #[serde(default)]
    pub priority: u8,
    #[serde(default)]
    pub restart: RestartPolicy,
    /// A process not heard from (heartbeat) for this long is considered hung.
    pub heartbeat_deadline_ms: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    #[default]
    OnFailure,
    Always,
    Never,
}

impl Validate for ProcessSet {
    fn validate(&self, v: &mut Validator) {
        v.section("runtime", &self.runtime);
        v.each("process", &self.processes);
        for (i, p) in self.processes.iter().enumerate() {
            let dup = self.processes[..i].iter().any(|q| q.name == p.name);
            v.ensure(
                &format!("process[{i}].name"),
                !dup,
                format!("{:?} is used twice", p.name),
            );
        }
    }
}

impl Validate for RuntimeSettings {
    fn validate(&self, v: &mut Validator) {
        v.range_int("heartbeat_period_ms", self.heartbeat_period_ms, 1, 10_000);
        v.range_int(
            "latency_snapshot_period_ms",
            self.latency_snapshot_period_ms,
            10,
            60_000,
        );
    }
}

impl Validate for ProcessSpec {
    fn validate(&self, v: &mut Validator) {
        v.ensure(
            "name",
            crate::ipc::prefix_is_valid(&self.name),
            format!("{:?} must be 1 to 32 characters of [A-Za-z0-9_-]", self.name),
        );
        v.ensure("executable", !self.executable.is_empty(), "must not be empty");
        // Cores are checked against the machine when the process pins itself: a robot's config may
        // name cores this build machine lacks.
        for (i, c) in self.cores.iter().enumerate() {
            v.ensure(
                &format!("cores[{i}]"),
                *c < 1024,
                format!("{c} is not a plausible core index"),
            );
        }
        v.range_int("priority", self.priority, 0, 99);
        v.range_int("heartbeat_deadline_ms", self.heartbeat_deadline_ms, 5, 60_000);
    }
}
