//! The process set (`config/processes.toml`): which processes run, where, at what priority, what
//! the runtime inside each of them does (heartbeats, latency snapshots, memory locking), and how the
//! supervisor watches, restarts and sequences them.

use serde::Deserialize;

use crate::{Validate, Validator};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSet {
    /// Settings every process's runtime uses unless its entry overrides them.
    pub runtime: RuntimeSettings,
    /// How the supervisor watches and restarts the set and grants the drive permit.
    pub supervisor: SupervisorSettings,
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

/// The supervisor's own timing and its defaults for the processes it restarts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorSettings {
    /// How often the supervisor reaps children, checks deadlines and node liveness and retries
    /// lifecycle requests: the floor of its reaction time to a dead process.
    pub tick_period_ms: u64,
    /// From start to first heartbeat: a process silent for longer is considered hung.
    pub startup_timeout_ms: u64,
    /// How often the iceoryx2 node list is scanned for dead nodes (their stale resources removed);
    /// also right after a death is seen. Reading the list costs more than the rest of a tick.
    pub node_scan_period_ms: u64,
    /// On start, how long to listen for heartbeats of a set that is still running (adopted, not
    /// started twice) before starting the processes that are missing.
    pub adopt_window_ms: u64,
    /// A lifecycle request not answered within this long is sent again.
    pub lifecycle_retry_ms: u64,
    /// On SIGINT/SIGTERM, how long the set gets to exit after SIGTERM before SIGKILL.
    pub stop_timeout_ms: u64,
    /// Restart limits of every process that does not set its own `restart_limits`.
    pub restart_limits: RestartLimits,
    /// The estimator -> controller chain and the drive permit; without it no permit is granted.
    pub drive_chain: Option<DriveChain>,
    /// Start held, as after an operator's STOP: the controller stays inactive and no permit is
    /// granted until an operator's CLIMB (`system/operator_request`). False: the climb starts as
    /// soon as the chain is up. A robot wants true (a restarted supervisor then also waits for the
    /// operator); needs a `drive_chain`.
    #[serde(default)]
    pub hold_at_start: bool,
    /// The cores the supervisor runs on (empty: unpinned). Off the hot chain's core: an unpinned
    /// process that lands beside spinners takes turns with them. The processes it starts inherit
    /// them until they pin themselves.
    #[serde(default)]
    pub cores: Vec<usize>,
}

/// How often a failing process is restarted before the supervisor gives up on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestartLimits {
    /// Delay before the first restart in the window; doubled for each further one.
    pub backoff_initial_ms: u64,
    /// The doubling stops here.
    pub backoff_max_ms: u64,
    /// Restarts allowed within `window_ms`; one more failure and the supervisor gives up.
    pub max_restarts: u32,
    /// The sliding window the restarts are counted in; a process that stays up that long starts
    /// again from the initial backoff.
    pub window_ms: u64,
}

/// The processes the drive permit depends on, and the permit's timing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveChain {
    /// The estimator's process name (must be a `lifecycle` process).
    pub estimator: String,
    /// The controller's process name (must be a `lifecycle` process); activated only once the
    /// estimator is active and OK.
    pub controller: String,
    /// The estimator counts as lost when no usable attitude (OK or DEGRADED) arrived for this long
    /// after it was OK once: it is silent, hung or INVALID. The controller is deactivated, the
    /// permit revoked, the estimator restarted (warm).
    pub estimator_ok_timeout_ms: u64,
    /// An estimator that is alive but DEGRADED (no absolute heading for a while, tilt disturbed, a
    /// gyro gap) for longer than this gets the robot stopped (permit revoked) until it is OK again;
    /// it is not restarted, since a restart cannot bring a lost sensor back.
    pub estimator_degraded_timeout_ms: u64,
    /// A granted permit expires this long after it was issued unless renewed.
    pub permit_validity_ms: u64,
    /// How often a granted permit is renewed (well inside its validity).
    pub permit_renew_period_ms: u64,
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
    /// Managed through the lifecycle protocol (configure / activate / deactivate / reset) rather
    /// than acting as soon as it runs.
    #[serde(default)]
    pub lifecycle: bool,
    /// This process's own restart limits (default: the supervisor's).
    #[serde(default)]
    pub restart_limits: Option<RestartLimits>,
    /// How the process's event loop waits for its inputs.
    #[serde(default)]
    pub wait: WaitStrategy,
    /// With `wait = "spin_then_block"`: how long the loop keeps polling its inputs after each
    /// wake-up before it blocks again, us. The answer a hot-chain stage waits for (the next stage's
    /// output) comes back well inside it; a window much longer only costs CPU.
    #[serde(default)]
    pub spin_window_us: u64,
}

/// How a process waits for its inputs: the trade between a hop's wake-up latency and CPU.
///
/// A spinning process polls its inputs and yields the core between polls (`sched_yield`), so
/// the processes that share its core take turns; under SCHED_FIFO a yield hands the core only to
/// processes of the same priority, so every process on a spinning process's cores must have its
/// priority (checked here).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaitStrategy {
    /// Sleep in the WaitSet until a notification, deadline or timer: no CPU while idle, one
    /// scheduler wake-up per hop.
    #[default]
    Block,
    /// After each wake-up, poll for up to `spin_window_us` before blocking again: the replies of
    /// a chain that runs on the same core arrive without a wake-up, at a bounded CPU cost.
    SpinThenBlock,
    /// Poll forever (timers, deadlines and signals checked between polls): the lowest latency,
    /// a whole core. Only on cores given to the hot chain alone.
    Spin,
}

impl WaitStrategy {
    pub fn name(self) -> &'static str {
        match self {
            Self::Block => "block",
            Self::SpinThenBlock => "spin_then_block",
            Self::Spin => "spin",
        }
    }
}

impl ProcessSet {
    /// The process called `name`.
    pub fn process(&self, name: &str) -> Option<&ProcessSpec> {
        self.processes.iter().find(|p| p.name == name)
    }

    /// The restart limits in force for `spec`.
    pub fn restart_limits(&self, spec: &ProcessSpec) -> RestartLimits {
        spec.restart_limits.unwrap_or(self.supervisor.restart_limits)
    }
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
        v.section("supervisor", &self.supervisor);
        v.each("process", &self.processes);
        for (i, p) in self.processes.iter().enumerate() {
            let dup = self.processes[..i].iter().any(|q| q.name == p.name);
            v.ensure(
                &format!("process[{i}].name"),
                !dup,
                format!("{:?} is used twice", p.name),
            );
            if p.wait != WaitStrategy::Block {
                let key = format!("process[{i}].wait");
                v.ensure(
                    &key,
                    !p.cores.is_empty(),
                    format!("{:?} must be pinned (`cores`) to spin", p.name),
                );
                for q in &self.processes {
                    let shared = q.cores.iter().any(|c| p.cores.contains(c));
                    if q.name != p.name && shared && q.priority != p.priority {
                        v.fail(
                            &key,
                            format!(
                                "{:?} spins ({}) on cores {:?} shared with {:?} at priority {} (its own: {}); \
                                 a spinning process yields its core only to processes of its own priority",
                                p.name,
                                p.wait.name(),
                                p.cores,
                                q.name,
                                q.priority,
                                p.priority
                            ),
                        );
                    }
                }
            }
            v.ensure(
                &format!("process[{i}].heartbeat_deadline_ms"),
                p.heartbeat_deadline_ms > self.runtime.heartbeat_period_ms,
                format!(
                    "{} must exceed runtime.heartbeat_period_ms ({})",
                    p.heartbeat_deadline_ms, self.runtime.heartbeat_period_ms
                ),
            );
        }
        if let Some(chain) = &self.supervisor.drive_chain {
            for (key, name) in [("estimator", &chain.estimator), ("controller", &chain.controller)] {
                let key = format!("supervisor.drive_chain.{key}");
                match self.process(name) {
                    None => v.fail(&key, format!("{name:?} is not a process of the set")),
                    Some(p) => v.ensure(&key, p.lifecycle, format!("{name:?} must have lifecycle = true")),
                }
            }
            v.ensure(
                "supervisor.drive_chain.controller",
                chain.estimator != chain.controller,
                "the controller and the estimator must be different processes",
            );
        }
    }
}

impl Validate for SupervisorSettings {
    fn validate(&self, v: &mut Validator) {
        v.range_int("tick_period_ms", self.tick_period_ms, 1, 1_000);
        v.range_int("startup_timeout_ms", self.startup_timeout_ms, 10, 60_000);
        v.range_int("node_scan_period_ms", self.node_scan_period_ms, 1, 10_000);
        v.range_int("adopt_window_ms", self.adopt_window_ms, 0, 10_000);
        v.range_int("lifecycle_retry_ms", self.lifecycle_retry_ms, 5, 10_000);
        v.range_int("stop_timeout_ms", self.stop_timeout_ms, 10, 60_000);
        v.section("restart_limits", &self.restart_limits);
        if let Some(chain) = &self.drive_chain {
            v.section("drive_chain", chain);
        }
        v.ensure(
            "hold_at_start",
            !self.hold_at_start || self.drive_chain.is_some(),
            "needs a [supervisor.drive_chain]: without one there is no climb to hold",
        );
        check_cores(v, &self.cores);
    }
}

impl Validate for RestartLimits {
    fn validate(&self, v: &mut Validator) {
        v.range_int("backoff_initial_ms", self.backoff_initial_ms, 1, 60_000);
        v.range_int("backoff_max_ms", self.backoff_max_ms, 1, 600_000);
        v.ensure(
            "backoff_max_ms",
            self.backoff_max_ms >= self.backoff_initial_ms,
            format!(
                "{} must be at least backoff_initial_ms ({})",
                self.backoff_max_ms, self.backoff_initial_ms
            ),
        );
        v.range_int("max_restarts", self.max_restarts, 0, 1_000);
        v.range_int("window_ms", self.window_ms, 100, 86_400_000);
    }
}

impl Validate for DriveChain {
    fn validate(&self, v: &mut Validator) {
        v.range_int(
            "estimator_ok_timeout_ms",
            self.estimator_ok_timeout_ms,
            10,
            60_000,
        );
        v.range_int(
            "estimator_degraded_timeout_ms",
            self.estimator_degraded_timeout_ms,
            10,
            60_000,
        );
        v.range_int("permit_validity_ms", self.permit_validity_ms, 10, 10_000);
        v.range_int("permit_renew_period_ms", self.permit_renew_period_ms, 1, 10_000);
        v.ensure(
            "permit_renew_period_ms",
            self.permit_renew_period_ms < self.permit_validity_ms,
            format!(
                "{} must be below permit_validity_ms ({}), or a granted permit lapses between renewals",
                self.permit_renew_period_ms, self.permit_validity_ms
            ),
        );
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

/// Cores are checked against the machine when the process pins itself: a robot's config may name
/// cores this build machine lacks.
fn check_cores(v: &mut Validator, cores: &[usize]) {
    for (i, c) in cores.iter().enumerate() {
        v.ensure(
            &format!("cores[{i}]"),
            *c < 1024,
            format!("{c} is not a plausible core index"),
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
        check_cores(v, &self.cores);
        v.range_int("priority", self.priority, 0, 99);
        v.range_int("heartbeat_deadline_ms", self.heartbeat_deadline_ms, 5, 60_000);
        if self.wait == WaitStrategy::SpinThenBlock {
            v.range_int("spin_window_us", self.spin_window_us, 1, 10_000);
        } else {
            v.ensure(
                "spin_window_us",
                self.spin_window_us == 0,
                format!(
                    "applies only to wait = \"spin_then_block\" (this process: {:?})",
                    self.wait.name()
                ),
            );
        }
        if let Some(limits) = &self.restart_limits {
            v.section("restart_limits", limits);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    const SET: &str = r#"
[runtime]
heartbeat_period_ms = 50
latency_snapshot_period_ms = 1000
lock_memory = false

[supervisor]
tick_period_ms = 10
startup_timeout_ms = 1000
node_scan_period_ms = 100
adopt_window_ms = 100
lifecycle_retry_ms = 100
stop_timeout_ms = 1000
HOLD

[supervisor.restart_limits]
backoff_initial_ms = 20
backoff_max_ms = 160
max_restarts = 3
window_ms = 10000

CHAIN

[[process]]
name = "estimator"
executable = "estimator"
heartbeat_deadline_ms = 100
lifecycle = true

[[process]]
name = "controller"
executable = "controller"
heartbeat_deadline_ms = 150
lifecycle = true
"#;

    const CHAIN: &str = r#"[supervisor.drive_chain]
estimator = "estimator"
controller = "controller"
estimator_ok_timeout_ms = 300
estimator_degraded_timeout_ms = 1500
permit_validity_ms = 200
permit_renew_period_ms = 50"#;

    fn parse(hold: &str, chain: &str) -> Result<ProcessSet, crate::ConfigError> {
        let text = SET.replace("HOLD", hold).replace("CHAIN", chain);
        crate::parse(Path::new("processes.toml"), &text)
    }

    #[test]
    fn hold_at_start_defaults_to_false_and_is_read() {
        assert!(!parse("", CHAIN).unwrap().supervisor.hold_at_start);
        assert!(
            parse("hold_at_start = true", CHAIN)
                .unwrap()
                .supervisor
                .hold_at_start
        );
        assert!(parse("hold_at_start = 1", CHAIN).is_err(), "a boolean");
        assert!(parse("hold_at_start = false", "").is_ok());
    }

    #[test]
    fn hold_at_start_needs_a_drive_chain() {
        let e = parse("hold_at_start = true", "").unwrap_err().to_string();
        assert!(e.contains("supervisor.hold_at_start"), "{e}");
    }
}
