//! One wake-up of the supervisor: take in what happened, let the decisions decide, carry them out.

use std::collections::BTreeMap;

use iceoryx2::config::Config;
use shm_types::{FixedName, Heartbeat, LifecycleRequest, Message, OperatorResponse, ProcessState};
use stair_config::processes::ProcessSet;
use stair_runtime::{Received, Runtime, Stamp, Subscriber, clock};
use tracing::{error, info, warn};

use super::ipc::{self, Ports};
use super::procs;
use crate::{Action, Ended, Event, ProcId, Report, Supervisor, Verdict};

/// The environment every process of the set is started with.
#[derive(Debug, Clone)]
pub struct ChildEnv {
    pub prefix: String,
    pub config_dir: String,
    pub sim: bool,
}

/// Hand every sample waiting on `sub` to `each`; a receive error is logged and ends the drain (the
/// rest waits for the next wake-up).
fn receive_all<T: Message>(sub: &Subscriber<T>, mut each: impl FnMut(&Received<T>)) {
    loop {
        match sub.receive() {
            Ok(Some(s)) => each(&s),
            Ok(None) => break,
            Err(e) => {
                warn!("{e}");
                break;
            }
        }
    }
}

/// Counters of the supervisor's heartbeat besides `restart:<process>`, in order of registration
/// (a heartbeat has room for [`Heartbeat::MAX_COUNTERS`]; the last ones may not fit).
const COUNTERS: [&str; 6] = [
    "adopted",
    "gave_up",
    "dead_nodes_cleaned",
    "lifecycle_retries",
    "permit_revocations",
    // Operators' requests taken in (a client's retry of one is not counted again).
    "operator_commands",
];

/// The reason an operator's request with a command the supervisor does not know is counted under
/// (besides the heartbeat's `rejected`).
const UNKNOWN_OPERATOR_COMMAND: &str = "operator_unknown_command";

/// The supervisor's mutable state between wake-ups.
#[derive(Debug)]
pub struct Shell {
    pub core: Supervisor,
    set: ProcessSet,
    env: ChildEnv,
    iox: Config,
    /// Our own children (reaped with waitpid): pid -> process.
    children: BTreeMap<u32, ProcId>,
    node_scan_period_ns: u64,
    next_node_scan: u64,
}

impl Shell {
    pub fn new(set: &ProcessSet, env: ChildEnv, iox: Config, now_ns: u64) -> Self {
        Self {
            core: Supervisor::new(set, now_ns),
            set: set.clone(),
            env,
            iox,
            children: BTreeMap::new(),
            node_scan_period_ns: set.supervisor.node_scan_period_ms * 1_000_000,
            next_node_scan: now_ns,
        }
    }

    /// Create the heartbeat counters up front, restarts first: a heartbeat has room for a fixed
    /// number, and `stairctl status` reads `restart:<process>`.
    pub fn register_counters(&self, rt: &Runtime) {
        let mut t = rt.telemetry();
        for id in self.core.ids() {
            t.count(&restart_counter(self.core.name(id)), 0);
        }
        for c in COUNTERS {
            t.count(c, 0);
        }
        let registered = self.core.len() + COUNTERS.len();
        if registered > Heartbeat::MAX_COUNTERS {
            let dropped = &COUNTERS[COUNTERS
                .len()
                .saturating_sub(registered - Heartbeat::MAX_COUNTERS)..];
            warn!(
                ?dropped,
                "the heartbeat has room for {} counters: these are not published",
                Heartbeat::MAX_COUNTERS
            );
        }
    }

    /// Adopt the instances of a set still running in this namespace: alive iceoryx2 nodes with the
    /// set's names (pid from the node's details), then processes started with the set's
    /// environment that have no node yet.
    pub fn adopt_running(&mut self) {
        let now = clock::monotonic_ns();
        let (nodes, _) = ipc::scan_nodes(&self.iox);
        for n in nodes.iter().filter(|n| n.alive && procs::is_alive(n.pid)) {
            if let Some(id) = self.core.id_of(&n.name) {
                self.core.on_event(now, Event::Adopt { id, pid: n.pid });
            }
        }
        let names: Vec<&str> = self.set.processes.iter().map(|p| p.name.as_str()).collect();
        for (name, pids) in procs::scan_environments(&self.env.prefix, &names) {
            let id = self.core.id_of(&name).expect("scanned for the set's names");
            for pid in pids {
                self.core.on_event(now, Event::Adopt { id, pid });
            }
        }
    }

    /// Handle one wake-up. Timer wake-ups also reap children and check adopted instances; the
    /// decisions follow at once (a revocation must not wait), and only then come the node scan and
    /// the dead nodes' cleanup, which takes tens of milliseconds for a process with many ports.
    pub fn step(&mut self, rt: &Runtime, ports: &Ports, timer: bool) {
        let now = clock::monotonic_ns();
        self.drain(ports, now);
        let death = timer && self.reap(now);
        let actions = self.core.tick(now);
        self.execute(rt, ports, actions);
        if death || (timer && now >= self.next_node_scan) {
            self.next_node_scan = now + self.node_scan_period_ns;
            self.scan_nodes(rt, ports, clock::monotonic_ns());
            let now = clock::monotonic_ns();
            let actions = self.core.tick(now);
            self.execute(rt, ports, actions);
        }
    }

    fn drain(&mut self, ports: &Ports, now: u64) {
        let (core, mut events) = (&self.core, Vec::new());
        receive_all(&ports.heartbeats, |hb| {
            events.extend(core.id_of(hb.process.as_str()).map(|id| Event::Heartbeat {
                id,
                pid: hb.pid,
                state: hb.state,
                core_mask: hb.core_mask,
                at_ns: hb.header().published_ns,
            }));
        });
        receive_all(&ports.responses, |r| {
            events.extend(core.id_of(r.process.as_str()).map(|id| Event::Answer {
                id,
                request_id: r.request_id,
                state: r.state,
                accepted: r.accepted == 1,
                at_ns: r.header().published_ns,
            }));
        });
        receive_all(&ports.attitude, |a| {
            events.push(Event::Attitude {
                status: a.status,
                at_ns: a.header().published_ns,
            });
        });
        receive_all(&ports.operator, |r| {
            events.push(Event::Operator {
                origin: r.origin,
                request_id: r.request_id,
                command: r.command,
                at_ns: r.header().published_ns,
            });
        });
        for e in events {
            self.core.on_event(now, e);
        }
    }

    /// Reap our children and check adopted instances with kill(pid, 0) (not our children: no
    /// waitpid for them). True when an instance of the set ended.
    fn reap(&mut self, now: u64) -> bool {
        let mut ended = false;
        for (pid, how) in procs::reap() {
            if let Some(id) = self.children.remove(&pid) {
                ended = true;
                self.core.on_event(now, Event::Ended { id, pid, how });
            }
        }
        for (id, pid, _) in self.core.watched() {
            if !self.children.contains_key(&pid) && !procs::is_alive(pid) {
                ended = true;
                self.core.on_event(
                    now,
                    Event::Ended {
                        id,
                        pid,
                        how: Ended::Vanished,
                    },
                );
            }
        }
        ended
    }

    /// Remove the stale resources of dead iceoryx2 nodes (so a restarted process finds its slots
    /// free). A dead node is a dead instance, adopted or our own child, even before waitpid can
    /// reap it (a SIGKILLed process may still be tearing its memory down): its end is decided on,
    /// the permit revoked with it, before the slow cleanup starts.
    fn scan_nodes(&mut self, rt: &Runtime, ports: &Ports, now: u64) {
        let dead: Vec<_> = ipc::list_nodes(&self.iox)
            .into_iter()
            .filter(|n| !n.alive)
            .collect();
        let mut ended = false;
        for n in &dead {
            let Some(id) = self.core.id_of(&n.name) else {
                continue;
            };
            if self.core.watched().iter().any(|w| w.1 == n.pid) {
                // A child's later waitpid finds it no longer ours, so its end is reported once.
                self.children.remove(&n.pid);
                ended = true;
                self.core.on_event(
                    now,
                    Event::Ended {
                        id,
                        pid: n.pid,
                        how: Ended::Vanished,
                    },
                );
            }
        }
        if ended {
            let actions = self.core.tick(now);
            self.execute(rt, ports, actions);
        }
        if dead.is_empty() {
            return;
        }
        let cleaned = ipc::remove_dead_nodes(&self.iox);
        if cleaned > 0 {
            rt.telemetry().count("dead_nodes_cleaned", cleaned);
        }
        for n in &dead {
            info!(process = %n.name, pid = n.pid, "dead iceoryx2 node cleaned up");
        }
    }

    pub fn execute(&mut self, rt: &Runtime, ports: &Ports, actions: Vec<Action>) {
        for a in actions {
            let now = clock::monotonic_ns();
            match a {
                Action::Start { id, restart } => {
                    if restart {
                        rt.telemetry().count(&restart_counter(self.core.name(id)), 1);
                    }
                    self.start(rt, id, now);
                }
                Action::Kill { id, pid } => {
                    warn!(process = self.core.name(id), pid, "SIGKILL");
                    procs::signal(pid, libc::SIGKILL);
                }
                Action::Request {
                    id,
                    request_id,
                    command,
                    retry,
                } => {
                    if retry {
                        rt.telemetry().count("lifecycle_retries", 1);
                    }
                    let mut r = LifecycleRequest::zeroed();
                    r.target = FixedName::new(self.core.name(id));
                    r.request_id = request_id;
                    r.command = command;
                    if let Err(e) = ports.requests.send(Stamp::sensor(now), &r) {
                        warn!("{e}");
                    }
                }
                Action::Permit(p) => {
                    if let Err(e) = ports.permit.send(Stamp::sensor(now), &p) {
                        error!("{e}");
                    }
                }
                Action::OperatorAnswer {
                    request_id,
                    command,
                    accepted,
                    held,
                } => {
                    let mut r = OperatorResponse::zeroed();
                    r.request_id = request_id;
                    r.command = command;
                    r.accepted = u8::from(accepted);
                    r.held = u8::from(held);
                    if let Err(e) = ports.operator_answers.send(Stamp::sensor(now), &r) {
                        warn!("{e}");
                    }
                }
                Action::Report(r) => self.report(rt, r),
            }
        }
    }

    fn start(&mut self, rt: &Runtime, id: ProcId, now: u64) {
        // Free the slots a dead predecessor still holds (one publisher on control/tracks).
        rt.node().try_cleanup_dead_nodes();
        let spec = &self.set.processes[id.0];
        let Some(exe) = procs::locate(&spec.executable) else {
            error!(
                process = spec.name,
                "executable {:?} not found beside the supervisor or on PATH", spec.executable
            );
            self.core.on_event(now, Event::SpawnFailed { id });
            return;
        };
        let mut env = vec![
            (stair_runtime::lifecycle::PROCESS_NAME_ENV, spec.name.as_str()),
            (stair_config::ipc::PREFIX_ENV, self.env.prefix.as_str()),
            (stair_config::locate::CONFIG_DIR_ENV, self.env.config_dir.as_str()),
        ];
        if self.env.sim {
            env.push((super::SIM_ENV, "1"));
        }
        // The set's configuration directory explicitly, after the process's own arguments (the
        // environment carries it too, for anything a child runs in turn).
        let args: Vec<&str> = spec
            .args
            .iter()
            .map(String::as_str)
            .chain(["--config", self.env.config_dir.as_str()])
            .collect();
        match procs::spawn(&exe, &args, &env) {
            Ok(pid) => {
                info!(process = spec.name, pid, exe = %exe.display(), "started");
                self.children.insert(pid, id);
                self.core.on_event(now, Event::Spawned { id, pid });
            }
            Err(e) => {
                error!(process = spec.name, exe = %exe.display(), "cannot start: {e}");
                self.core.on_event(now, Event::SpawnFailed { id });
            }
        }
    }

    fn report(&self, rt: &Runtime, r: Report) {
        let name = |id: ProcId| self.core.name(id);
        match r {
            Report::Up {
                id,
                pid,
                core_mask,
                startup_ns,
            } => {
                let cores: Vec<usize> = (0..64).filter(|c| core_mask & (1 << c) != 0).collect();
                let configured = &self.set.processes[id.0].cores;
                info!(
                    process = name(id),
                    pid,
                    ?cores,
                    startup_ms = startup_ns as f64 / 1e6,
                    "up"
                );
                if cores != *configured {
                    warn!(
                        process = name(id),
                        ?cores,
                        ?configured,
                        "not pinned as configured"
                    );
                }
            }
            Report::Adopted { id, pid } => {
                rt.telemetry().count("adopted", 1);
                info!(process = name(id), pid, "adopted a running instance");
            }
            Report::Ended { id, pid, how } => {
                if how.is_failure() {
                    warn!(process = name(id), pid, ?how, "ended");
                } else {
                    info!(process = name(id), pid, "exited cleanly");
                }
            }
            Report::Stalled { gap_ns } => warn!(
                gap_ms = gap_ns as f64 / 1e6,
                "the supervisor was not scheduled for this long: deadlines resume from now"
            ),
            Report::Hung { id, pid, silent_ns } => error!(
                process = name(id),
                pid,
                silent_ms = silent_ns as f64 / 1e6,
                "hung: no heartbeat within its deadline; killing it"
            ),
            Report::RestartScheduled { id, delay_ns, count } => info!(
                process = name(id),
                delay_ms = delay_ns as f64 / 1e6,
                restart_in_window = count,
                "restart scheduled"
            ),
            Report::GaveUp { id, restarts } => {
                rt.telemetry().count("gave_up", 1);
                rt.set_state(ProcessState::DEGRADED);
                error!(
                    process = name(id),
                    restarts, "restarted too often within the window: giving up on it"
                );
            }
            Report::Finished { id, how } => info!(process = name(id), ?how, "ended; not restarted by policy"),
            Report::Foreign { id, pid } => warn!(
                process = name(id),
                pid, "another instance is running that this supervisor did not start"
            ),
            Report::EstimatorOk(ok) => info!(ok, "estimator attitude status"),
            Report::EstimatorLost { not_ok_ns } => error!(
                not_ok_ms = not_ok_ns as f64 / 1e6,
                "estimator lost (attitude not OK): controller deactivated, restarting the estimator"
            ),
            Report::Refused { id, command, state } => warn!(
                process = name(id),
                command = command.0,
                state = state.name(),
                "lifecycle request refused"
            ),
            Report::Permit { granted } => {
                if !granted {
                    rt.telemetry().count("permit_revocations", 1);
                }
                info!(granted, "drive permit");
            }
            Report::Operator {
                origin,
                request_id,
                command,
                verdict,
                held,
                repeat,
                delay_ns,
            } => {
                let origin = if origin.is_empty() {
                    "(unnamed)"
                } else {
                    origin.as_str()
                };
                let (command, value) = (command.name(), command.0);
                let delay_ms = delay_ns as f64 / 1e6;
                if repeat {
                    info!(
                        origin,
                        request_id, command, held, "operator request repeated: answered again"
                    );
                    return;
                }
                rt.telemetry().count("operator_commands", 1);
                match verdict {
                    Verdict::Accepted => {
                        info!(origin, request_id, command, held, delay_ms, "operator request")
                    }
                    Verdict::UnknownCommand => {
                        rt.telemetry().reject(UNKNOWN_OPERATOR_COMMAND);
                        warn!(
                            origin,
                            request_id, value, "operator request refused: unknown command"
                        );
                    }
                    Verdict::NoDriveChain => warn!(
                        origin,
                        request_id, command, "operator request refused: the set has no drive chain"
                    ),
                }
            }
        }
    }

    /// Stop the set: revoke the permit, deactivate, SIGTERM every instance (last in the set first),
    /// SIGKILL what is still running after `timeout`.
    pub fn shutdown(&mut self, rt: &Runtime, ports: &Ports, timeout: std::time::Duration) {
        rt.set_state(ProcessState::STOPPING);
        let actions = self.core.shutdown(clock::monotonic_ns());
        self.execute(rt, ports, actions);
        let _ = rt.publish_heartbeat();
        for (_, pid, _) in self.core.watched().into_iter().rev() {
            procs::signal(pid, libc::SIGTERM);
            procs::signal(pid, libc::SIGCONT);
        }
        if !self.wait_for_all(rt, ports, timeout) {
            for (id, pid, _) in self.core.watched() {
                warn!(process = self.core.name(id), pid, "did not stop in time: SIGKILL");
                procs::signal(pid, libc::SIGKILL);
            }
            self.wait_for_all(rt, ports, std::time::Duration::from_secs(1));
        }
    }

    fn wait_for_all(&mut self, rt: &Runtime, ports: &Ports, timeout: std::time::Duration) -> bool {
        // World time, as every deadline of the set (a slowed run stops its set as slowly).
        let end = clock::monotonic_ns() + timeout.as_nanos() as u64;
        loop {
            let now = clock::monotonic_ns();
            self.reap(now);
            self.scan_nodes(rt, ports, now);
            let actions = self.core.tick(now);
            self.execute(rt, ports, actions);
            if self.core.watched().is_empty() {
                return true;
            }
            if clock::monotonic_ns() >= end {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

/// The heartbeat counter `stairctl status` reads a process's restarts from.
pub fn restart_counter(process: &str) -> String {
    format!("restart:{process}")
}
