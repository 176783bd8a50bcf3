//! The supervisor's decisions for the whole set, as a pure state machine.
//!
//! The shell feeds it what happened ([`Event`]: a child started or ended, a heartbeat, a lifecycle
//! answer, an attitude sample, an operator's request) with the time, and asks it on every tick what
//! to do ([`Action`]: start, kill, send a lifecycle request, publish the permit, answer the
//! operator, report). No clock, no I/O: every behaviour of the supervisor can be replayed from a
//! list of events in a unit test.

use shm_types::{FixedName, OperatorCommand, ProcessState};
use stair_config::processes::{ProcessSet, RestartPolicy};

pub use crate::events::{Action, Event, ProcId, Report, Verdict};

use crate::chain::EstimatorWatch;
use crate::managed::{Answered, ManagedLifecycle, Want};
use crate::ms;
use crate::operator::{self, OperatorHold};
use crate::permit::PermitIssuer;
use crate::restart::{Ended, RestartDecision, RestartTracker, policy_restarts};

/// One running instance of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Instance {
    pub pid: u32,
    /// When it was started or adopted.
    pub since: u64,
    pub last_heartbeat: Option<u64>,
    /// Not our child: watched through heartbeats and `kill(pid, 0)`, not `waitpid`.
    pub adopted: bool,
}

impl Instance {
    /// How long the instance has been silent, if longer than allowed: the heartbeat deadline once
    /// it has heartbeated, the startup timeout before.
    fn overdue(&self, now: u64, deadline: u64, startup: u64) -> Option<u64> {
        let (from, limit) = match self.last_heartbeat {
            Some(t) => (t, deadline),
            None => (self.since, startup),
        };
        let silent = now.saturating_sub(from);
        (silent > limit).then_some(silent)
    }
}

/// Where a process is in its life, as the supervisor sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// To be started at `start_at` (the first start waits for the adoption window).
    Waiting {
        start_at: u64,
        restart: bool,
    },
    /// [`Action::Start`] issued; the shell reports the outcome.
    Starting {
        restart: bool,
    },
    Running(Instance),
    /// SIGKILL sent to `pid`; waiting for it to end.
    Killing {
        pid: u32,
        since: u64,
    },
    /// Ended and not restarted by its policy.
    Finished(Ended),
    GaveUp,
    /// The supervisor is shutting the set down.
    Stopped,
}

#[derive(Debug, Clone)]
struct Proc {
    name: String,
    policy: RestartPolicy,
    deadline_ns: u64,
    restarts: RestartTracker,
    phase: Phase,
    managed: Option<ManagedLifecycle>,
    /// The pid of the instance that ended last: its late heartbeats are not foreign.
    gone_pid: Option<u32>,
    foreign_reported: Option<u32>,
}

#[derive(Debug, Clone)]
struct Chain {
    estimator: ProcId,
    controller: ProcId,
    watch: EstimatorWatch,
    permit: PermitIssuer,
    reported_ok: bool,
}

/// A SIGKILL that did not end the process within this long is sent again.
const KILL_REPEAT_NS: u64 = 1_000_000_000;

/// The decisions of the supervisor for one process set.
#[derive(Debug, Clone)]
pub struct Supervisor {
    procs: Vec<Proc>,
    chain: Option<Chain>,
    startup_ns: u64,
    next_request_id: u64,
    queued: Vec<Action>,
    /// Answers to operators, published after the tick's permit (a STOP is answered once the
    /// revocation is on the wire).
    answers: Vec<Action>,
    operator: OperatorHold,
    stopping: bool,
    tick_period_ns: u64,
    last_tick: Option<u64>,
}

/// A gap between ticks of more than this many tick periods is the supervisor's own stall.
const STALL_TICKS: u64 = 5;

impl Supervisor {
    /// The supervisor of `set`, started at `now_ns`: every process waits for the adoption window
    /// (a set still running from a previous supervisor is adopted, not started twice).
    pub fn new(set: &ProcessSet, now_ns: u64) -> Self {
        let s = &set.supervisor;
        let start_at = now_ns + ms(s.adopt_window_ms);
        let procs = set
            .processes
            .iter()
            .map(|p| Proc {
                name: p.name.clone(),
                policy: p.restart,
                deadline_ns: ms(p.heartbeat_deadline_ms),
                restarts: RestartTracker::new(set.restart_limits(p)),
                phase: Phase::Waiting {
                    start_at,
                    restart: false,
                },
                managed: p
                    .lifecycle
                    .then(|| ManagedLifecycle::new(ms(s.lifecycle_retry_ms))),
                gone_pid: None,
                foreign_reported: None,
            })
            .collect::<Vec<_>>();
        let find = |name: &str| procs.iter().position(|p| p.name == name).map(ProcId);
        let chain = s.drive_chain.as_ref().and_then(|c| {
            Some(Chain {
                estimator: find(&c.estimator)?,
                controller: find(&c.controller)?,
                watch: EstimatorWatch::new(
                    ms(c.estimator_ok_timeout_ms),
                    ms(c.estimator_degraded_timeout_ms),
                ),
                permit: PermitIssuer::new(ms(c.permit_validity_ms), ms(c.permit_renew_period_ms), now_ns),
                reported_ok: false,
            })
        });
        let held = s.hold_at_start && chain.is_some();
        Self {
            procs,
            chain,
            startup_ns: ms(s.startup_timeout_ms),
            // Request ids must never repeat, not even across supervisor restarts: a managed
            // process replays its answer to a repeated id instead of carrying it out.
            next_request_id: now_ns,
            queued: Vec::new(),
            answers: Vec::new(),
            operator: OperatorHold::new(held),
            stopping: false,
            tick_period_ns: ms(s.tick_period_ms),
            last_tick: None,
        }
    }

    pub fn len(&self) -> usize {
        self.procs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.procs.is_empty()
    }

    pub fn ids(&self) -> impl Iterator<Item = ProcId> + use<> {
        (0..self.procs.len()).map(ProcId)
    }

    pub fn id_of(&self, name: &str) -> Option<ProcId> {
        self.procs.iter().position(|p| p.name == name).map(ProcId)
    }

    pub fn name(&self, id: ProcId) -> &str {
        &self.procs[id.0].name
    }

    pub fn phase(&self, id: ProcId) -> Phase {
        self.procs[id.0].phase
    }

    /// The lifecycle state of a managed process, as last observed.
    pub fn lifecycle_state(&self, id: ProcId) -> Option<ProcessState> {
        self.procs[id.0].managed.as_ref().map(ManagedLifecycle::observed)
    }

    /// The set has a drive chain (estimator, controller) and so a drive permit.
    pub fn has_drive_chain(&self) -> bool {
        self.chain.is_some()
    }

    pub fn permit_granted(&self) -> bool {
        self.chain.as_ref().is_some_and(|c| c.permit.is_granted())
    }

    /// An operator's STOP (or `hold_at_start`) holds the climb: the controller inactive, no
    /// permit, until a CLIMB.
    pub fn operator_held(&self) -> bool {
        self.operator.held()
    }

    /// Processes given up on.
    pub fn gave_up(&self) -> usize {
        self.procs.iter().filter(|p| p.phase == Phase::GaveUp).count()
    }

    /// Every instance the supervisor is watching or killing: (process, pid, adopted).
    pub fn watched(&self) -> Vec<(ProcId, u32, bool)> {
        let mut out = Vec::new();
        for (i, p) in self.procs.iter().enumerate() {
            match p.phase {
                Phase::Running(inst) => out.push((ProcId(i), inst.pid, inst.adopted)),
                Phase::Killing { pid, .. } => out.push((ProcId(i), pid, false)),
                _ => {}
            }
        }
        out
    }

    /// Take in one observation made at `now_ns`.
    pub fn on_event(&mut self, now_ns: u64, event: Event) {
        match event {
            Event::Spawned { id, pid } => {
                if matches!(self.procs[id.0].phase, Phase::Starting { .. }) {
                    self.begin_instance(id, pid, now_ns, false);
                }
            }
            Event::SpawnFailed { id } => {
                if matches!(self.procs[id.0].phase, Phase::Starting { .. }) {
                    self.instance_ended(id, None, Ended::FailedToStart, now_ns);
                }
            }
            Event::Adopt { id, pid } => self.adopt(id, pid, now_ns),
            Event::Ended { id, pid, how } => {
                let current = match self.procs[id.0].phase {
                    Phase::Running(inst) => Some(inst.pid),
                    Phase::Killing { pid, .. } => Some(pid),
                    _ => None,
                };
                if current == Some(pid) {
                    self.instance_ended(id, Some(pid), how, now_ns);
                }
            }
            Event::Heartbeat {
                id,
                pid,
                state,
                core_mask,
                at_ns,
            } => self.heartbeat(id, pid, state, core_mask, at_ns, now_ns),
            Event::Answer {
                id,
                request_id,
                state,
                accepted,
                at_ns,
            } => {
                let p = &mut self.procs[id.0];
                if !matches!(p.phase, Phase::Running(_)) {
                    return;
                }
                let Some(m) = p.managed.as_mut() else { return };
                let command = m.in_flight_command();
                if let Answered::Refused(state) = m.answer(request_id, state, accepted, at_ns, now_ns) {
                    self.queued.push(Action::Report(Report::Refused {
                        id,
                        command: command.unwrap_or_default(),
                        state,
                    }));
                }
            }
            Event::Attitude { status, at_ns } => {
                if let Some(c) = &mut self.chain {
                    c.watch.on_attitude(status, at_ns);
                }
            }
            Event::Operator {
                origin,
                request_id,
                command,
                at_ns,
            } => self.operator_request(origin, request_id, command, now_ns.saturating_sub(at_ns)),
        }
    }

    /// An operator's request: carried out (or refused) and answered; a repeat is answered alike.
    /// STOP holds the climb; CLIMB lifts the hold and asks the controller for a RESET, so its
    /// climb sequence starts over once it is activated again.
    fn operator_request(
        &mut self,
        origin: FixedName,
        request_id: u64,
        command: OperatorCommand,
        delay_ns: u64,
    ) {
        let (answered, repeat) = match self.operator.recall(origin, request_id) {
            Some(a) => (a, true),
            None => {
                let verdict = if ![OperatorCommand::STOP, OperatorCommand::CLIMB].contains(&command) {
                    Verdict::UnknownCommand
                } else if self.chain.is_none() {
                    Verdict::NoDriveChain
                } else {
                    Verdict::Accepted
                };
                if verdict.accepted() {
                    self.operator.set_held(command == OperatorCommand::STOP);
                    if command == OperatorCommand::CLIMB
                        && let Some(ctl) = self.chain.as_ref().map(|c| c.controller)
                        && let Some(m) = &mut self.procs[ctl.0].managed
                    {
                        m.request_reset();
                    }
                }
                let a = operator::Answered {
                    origin,
                    request_id,
                    command,
                    verdict,
                    held: self.operator.held(),
                };
                self.operator.remember(a);
                (a, false)
            }
        };
        self.answers.push(Action::OperatorAnswer {
            request_id,
            command: answered.command,
            accepted: answered.verdict.accepted(),
            held: answered.held,
        });
        self.queued.push(Action::Report(Report::Operator {
            origin,
            request_id,
            command: answered.command,
            verdict: answered.verdict,
            held: answered.held,
            repeat,
            delay_ns,
        }));
    }

    fn adopt(&mut self, id: ProcId, pid: u32, now_ns: u64) {
        if !matches!(self.procs[id.0].phase, Phase::Waiting { restart: false, .. }) {
            return;
        }
        self.begin_instance(id, pid, now_ns, true);
        self.queued.push(Action::Report(Report::Adopted { id, pid }));
    }

    fn begin_instance(&mut self, id: ProcId, pid: u32, now_ns: u64, adopted: bool) {
        let p = &mut self.procs[id.0];
        p.phase = Phase::Running(Instance {
            pid,
            since: now_ns,
            last_heartbeat: None,
            adopted,
        });
        p.foreign_reported = None;
        if let Some(m) = &mut p.managed {
            // A started process starts from scratch; an adopted one keeps its state, so a RESET
            // asked for (an operator's CLIMB during the adoption window) still goes to it.
            let keep_reset = adopted && m.reset_pending();
            m.reset();
            if keep_reset {
                m.request_reset();
            }
        }
        if let Some(c) = self.chain.as_mut().filter(|c| c.estimator == id) {
            c.watch.new_instance(now_ns);
        }
    }

    fn heartbeat(&mut self, id: ProcId, pid: u32, state: ProcessState, core_mask: u64, at: u64, now: u64) {
        let p = &mut self.procs[id.0];
        let killing = matches!(p.phase, Phase::Killing { pid: k, .. } if k == pid);
        match &mut p.phase {
            Phase::Running(inst) if inst.pid == pid => {
                if inst.last_heartbeat.is_none() {
                    self.queued.push(Action::Report(Report::Up {
                        id,
                        pid,
                        core_mask,
                        startup_ns: now.saturating_sub(inst.since),
                    }));
                }
                inst.last_heartbeat = Some(inst.last_heartbeat.map_or(at, |t| t.max(at)));
                if let Some(m) = &mut p.managed {
                    m.observe(state, at);
                }
            }
            // A set still running from a previous supervisor: adopt what heartbeats.
            Phase::Waiting { restart: false, .. } => {
                self.adopt(id, pid, now);
                self.heartbeat(id, pid, state, core_mask, at, now);
            }
            // Late heartbeats of an instance that ended or is being killed.
            _ if killing || p.gone_pid == Some(pid) => {}
            _ => {
                if p.foreign_reported != Some(pid) {
                    p.foreign_reported = Some(pid);
                    self.queued.push(Action::Report(Report::Foreign { id, pid }));
                }
            }
        }
    }

    fn instance_ended(&mut self, id: ProcId, pid: Option<u32>, how: Ended, now: u64) {
        if let Some(pid) = pid {
            self.queued.push(Action::Report(Report::Ended { id, pid, how }));
        }
        let stopping = self.stopping;
        let p = &mut self.procs[id.0];
        p.gone_pid = pid.or(p.gone_pid);
        if let Some(m) = &mut p.managed {
            m.reset();
        }
        if let Some(c) = self.chain.as_mut().filter(|c| c.estimator == id) {
            c.watch.new_instance(now);
        }
        p.phase = if stopping {
            Phase::Stopped
        } else if !policy_restarts(p.policy, how) {
            self.queued.push(Action::Report(Report::Finished { id, how }));
            Phase::Finished(how)
        } else {
            match p.restarts.decide(now) {
                RestartDecision::After { delay_ns, count } => {
                    self.queued
                        .push(Action::Report(Report::RestartScheduled { id, delay_ns, count }));
                    Phase::Waiting {
                        start_at: now + delay_ns,
                        restart: true,
                    }
                }
                RestartDecision::GiveUp { restarts_in_window } => {
                    self.queued.push(Action::Report(Report::GaveUp {
                        id,
                        restarts: restarts_in_window,
                    }));
                    Phase::GaveUp
                }
            }
        };
    }

    fn healthy(&self, id: ProcId, now: u64) -> bool {
        let p = &self.procs[id.0];
        match p.phase {
            Phase::Running(inst) => {
                inst.last_heartbeat.is_some() && inst.overdue(now, p.deadline_ns, self.startup_ns).is_none()
            }
            _ => false,
        }
    }

    fn kill(&mut self, id: ProcId, pid: u32, now: u64, out: &mut Vec<Action>) {
        let p = &mut self.procs[id.0];
        p.phase = Phase::Killing { pid, since: now };
        if let Some(m) = &mut p.managed {
            m.reset();
        }
        out.push(Action::Kill { id, pid });
    }

    /// What to do at `now_ns`: reports of past events first, then the permit, the answers to
    /// operators, the lifecycle requests, and last the kills and starts (so a revocation is on the
    /// wire before the process it depends on is killed, and before a STOP is answered).
    pub fn tick(&mut self, now_ns: u64) -> Vec<Action> {
        let now = now_ns;
        if let Some(last) = self.last_tick {
            let gap = now.saturating_sub(last);
            if gap > STALL_TICKS * self.tick_period_ns {
                self.absorb_stall(gap - self.tick_period_ns);
            }
        }
        self.last_tick = Some(now);
        let mut lifecycle = Vec::new();
        let mut processes = Vec::new();
        for i in 0..self.procs.len() {
            let id = ProcId(i);
            let p = &mut self.procs[i];
            match p.phase {
                Phase::Waiting { start_at, restart } if !self.stopping && now >= start_at => {
                    p.phase = Phase::Starting { restart };
                    processes.push(Action::Start { id, restart });
                }
                Phase::Running(inst) => {
                    if let Some(silent_ns) = inst.overdue(now, p.deadline_ns, self.startup_ns) {
                        self.queued.push(Action::Report(Report::Hung {
                            id,
                            pid: inst.pid,
                            silent_ns,
                        }));
                        self.kill(id, inst.pid, now, &mut processes);
                    }
                }
                Phase::Killing { pid, since } if now.saturating_sub(since) >= KILL_REPEAT_NS => {
                    p.phase = Phase::Killing { pid, since: now };
                    processes.push(Action::Kill { id, pid });
                }
                _ => {}
            }
        }

        let chain_ok = self.evaluate_chain(now, &mut processes);
        let held = self.operator.held();

        for i in 0..self.procs.len() {
            let id = ProcId(i);
            let want = match &self.chain {
                Some(c) if c.controller == id && (!chain_ok || held) => Want::Inactive,
                _ if self.stopping => Want::Inactive,
                _ => Want::Active,
            };
            let p = &mut self.procs[i];
            let heard = matches!(p.phase, Phase::Running(inst) if inst.last_heartbeat.is_some());
            let Some(m) = p.managed.as_mut().filter(|_| heard) else {
                continue;
            };
            if let Some(r) = m.step(want, now, &mut self.next_request_id) {
                lifecycle.push(Action::Request {
                    id,
                    request_id: r.request_id,
                    command: r.command,
                    retry: r.retry,
                });
            }
        }

        let mut permit = Vec::new();
        if let Some(ctl) = self.chain.as_ref().map(|c| c.controller) {
            let allow = chain_ok
                && !held
                && !self.stopping
                && self.healthy(ctl, now)
                && self.procs[ctl.0].managed.as_ref().is_some_and(|m| m.is_active());
            let c = self.chain.as_mut().expect("checked above");
            let was = c.permit.is_granted();
            if let Some(p) = c.permit.update(now, allow) {
                permit.push(Action::Permit(p));
            }
            if was != allow {
                self.queued
                    .push(Action::Report(Report::Permit { granted: allow }));
            }
        }

        let mut out = std::mem::take(&mut self.queued);
        out.extend(permit);
        out.append(&mut self.answers);
        out.extend(lifecycle);
        out.extend(processes);
        out
    }

    /// The supervisor was not scheduled for `gap_ns`: a supervisor that was not running cannot
    /// tell a silent process from its own absence (on a VM or an overloaded machine every process
    /// stalls together), so deadlines and the estimator's timeouts resume from now instead of
    /// killing the whole set at once. A process that is really hung is still caught one deadline
    /// later.
    fn absorb_stall(&mut self, gap_ns: u64) {
        for p in &mut self.procs {
            if let Phase::Running(inst) = &mut p.phase {
                inst.since += gap_ns;
                inst.last_heartbeat = inst.last_heartbeat.map(|t| t + gap_ns);
            }
        }
        if let Some(c) = &mut self.chain {
            c.watch.absorb_stall(gap_ns);
        }
        self.queued.push(Action::Report(Report::Stalled { gap_ns }));
    }

    /// Whether the estimator may be acted upon now; restarts it when it was lost.
    fn evaluate_chain(&mut self, now: u64, processes: &mut Vec<Action>) -> bool {
        let Some(est) = self.chain.as_ref().map(|c| c.estimator) else {
            return false;
        };
        let running_active = self.healthy(est, now)
            && self.procs[est.0]
                .managed
                .as_ref()
                .is_some_and(|m| m.is_running_active());
        let c = self.chain.as_mut().expect("checked above");
        let mut ok = c.watch.is_ok(now, running_active);
        let lost = c.watch.lost_for(now, running_active);
        if let Some(not_ok_ns) = lost.filter(|_| self.procs[est.0].policy != RestartPolicy::Never) {
            ok = false;
            c.watch.new_instance(now);
            self.queued
                .push(Action::Report(Report::EstimatorLost { not_ok_ns }));
            if let Phase::Running(inst) = self.procs[est.0].phase {
                self.kill(est, inst.pid, now, processes);
            }
        }
        let c = self.chain.as_mut().expect("checked above");
        if ok != c.reported_ok {
            c.reported_ok = ok;
            self.queued.push(Action::Report(Report::EstimatorOk(ok)));
        }
        ok
    }

    /// Stop the set at `now_ns`: revoke the permit, deactivate the managed processes, restart
    /// nothing. The shell then terminates every instance of [`Supervisor::watched`].
    pub fn shutdown(&mut self, now_ns: u64) -> Vec<Action> {
        self.stopping = true;
        for p in &mut self.procs {
            if matches!(p.phase, Phase::Waiting { .. } | Phase::Starting { .. }) {
                p.phase = Phase::Stopped;
            }
        }
        self.tick(now_ns)
    }
}
