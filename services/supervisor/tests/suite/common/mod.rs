//! A simulated world around the pure supervisor: processes that start, heartbeat, answer lifecycle
//! requests and publish attitudes on a synthetic clock, and that tests can kill, stop or break.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use shm_types::{DrivePermit, EstimatorStatus, FixedName, LifecycleCommand, OperatorCommand, ProcessState};
use stair_config::processes::ProcessSet;
use supervisor::{Action, Ended, Event, ProcId, Report, Supervisor};

pub const MS: u64 = 1_000_000;
pub const TICK: u64 = 10 * MS;
const HEARTBEAT: u64 = 50 * MS;

/// The project's processes.toml shape, small: estimator, controller and one worker.
pub const SET: &str = r#"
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

[supervisor.restart_limits]
backoff_initial_ms = 20
backoff_max_ms = 160
max_restarts = 3
window_ms = 10000

[supervisor.drive_chain]
estimator = "estimator"
controller = "controller"
estimator_ok_timeout_ms = 300
estimator_degraded_timeout_ms = 1500
permit_validity_ms = 200
permit_renew_period_ms = 50

[[process]]
name = "estimator"
executable = "estimator"
restart = "always"
heartbeat_deadline_ms = 100
lifecycle = true

[[process]]
name = "controller"
executable = "controller"
restart = "always"
heartbeat_deadline_ms = 150
lifecycle = true

[[process]]
name = "worker"
executable = "worker"
restart = "on-failure"
heartbeat_deadline_ms = 150
"#;

pub fn set(text: &str) -> ProcessSet {
    stair_config::parse(Path::new("processes.toml"), text).expect("test set is valid")
}

#[derive(Debug, Clone)]
pub struct Sim {
    pub pid: u32,
    pub state: ProcessState,
    /// SIGSTOPped: no heartbeat, no answer, no attitude.
    pub stopped: bool,
    last_heartbeat: u64,
}

/// What the world did, with the time, for assertions.
#[derive(Debug, Clone, PartialEq)]
pub enum Log {
    Action(Action),
}

pub struct World {
    pub sup: Supervisor,
    pub now: u64,
    pub running: BTreeMap<ProcId, Sim>,
    next_pid: u32,
    /// The estimator's attitude status while it is active.
    pub attitude: EstimatorStatus,
    /// Processes that answer no lifecycle request.
    pub mute: Vec<ProcId>,
    /// Processes whose start fails.
    pub unstartable: Vec<ProcId>,
    /// Processes that refuse ACTIVATE.
    pub refuse_activate: Vec<ProcId>,
    pub log: Vec<(u64, Action)>,
    answers: Vec<Event>,
}

impl World {
    pub fn new(text: &str) -> Self {
        Self::at(text, 1_000 * MS)
    }

    pub fn at(text: &str, now: u64) -> Self {
        Self {
            sup: Supervisor::new(&set(text), now),
            now,
            running: BTreeMap::new(),
            next_pid: 100,
            attitude: EstimatorStatus::OK,
            mute: Vec::new(),
            unstartable: Vec::new(),
            refuse_activate: Vec::new(),
            log: Vec::new(),
            answers: Vec::new(),
        }
    }

    pub fn id(&self, name: &str) -> ProcId {
        self.sup.id_of(name).unwrap()
    }

    /// Advance by `ms` milliseconds, one supervisor tick at a time.
    pub fn run_ms(&mut self, ms: u64) {
        for _ in 0..ms * MS / TICK {
            self.step();
        }
    }

    /// Run until `cond` holds, at most `ms`; returns the time it took, ns.
    pub fn run_until(&mut self, ms: u64, mut cond: impl FnMut(&World) -> bool) -> Option<u64> {
        let start = self.now;
        for _ in 0..ms * MS / TICK {
            if cond(self) {
                return Some(self.now - start);
            }
            self.step();
        }
        cond(self).then(|| self.now - start)
    }

    pub fn step(&mut self) {
        self.now += TICK;
        let now = self.now;
        for e in std::mem::take(&mut self.answers) {
            self.sup.on_event(now, e);
        }
        let est = self.sup.id_of("estimator");
        let ids: Vec<ProcId> = self.running.keys().copied().collect();
        for id in ids {
            let s = self.running.get_mut(&id).unwrap();
            if s.stopped {
                continue;
            }
            if now - s.last_heartbeat >= HEARTBEAT {
                s.last_heartbeat = now;
                let (pid, state) = (s.pid, s.state);
                self.sup.on_event(
                    now,
                    Event::Heartbeat {
                        id,
                        pid,
                        state,
                        core_mask: 0,
                        at_ns: now,
                    },
                );
            }
            if Some(id) == est {
                let state = self.running[&id].state;
                let status = if state == ProcessState::ACTIVE {
                    self.attitude
                } else {
                    EstimatorStatus::INVALID
                };
                self.sup.on_event(now, Event::Attitude { status, at_ns: now });
            }
        }
        let actions = self.sup.tick(now);
        for a in actions {
            self.log.push((now, a));
            self.execute(a);
        }
    }

    fn execute(&mut self, a: Action) {
        let now = self.now;
        match a {
            Action::Start { id, .. } => {
                if self.unstartable.contains(&id) {
                    self.sup.on_event(now, Event::SpawnFailed { id });
                    return;
                }
                let pid = self.spawn_sim(id);
                self.sup.on_event(now, Event::Spawned { id, pid });
            }
            Action::Kill { id, pid } => {
                if self.running.get(&id).is_some_and(|s| s.pid == pid) {
                    self.running.remove(&id);
                    self.sup.on_event(
                        now,
                        Event::Ended {
                            id,
                            pid,
                            how: Ended::Signalled(9),
                        },
                    );
                }
            }
            Action::Request {
                id,
                request_id,
                command,
                ..
            } => {
                let refuse = command == LifecycleCommand::ACTIVATE && self.refuse_activate.contains(&id);
                let Some(s) = self.running.get_mut(&id).filter(|s| !s.stopped) else {
                    return;
                };
                if self.mute.contains(&id) {
                    return;
                }
                if !refuse {
                    s.state = match command {
                        LifecycleCommand::ACTIVATE => ProcessState::ACTIVE,
                        _ => ProcessState::INACTIVE,
                    };
                }
                self.answers.push(Event::Answer {
                    id,
                    request_id,
                    state: s.state,
                    accepted: !refuse,
                    at_ns: now,
                });
            }
            Action::Permit(_) | Action::Report(_) | Action::OperatorAnswer { .. } => {}
        }
    }

    fn spawn_sim(&mut self, id: ProcId) -> u32 {
        self.next_pid += 1;
        let pid = self.next_pid;
        self.running.insert(
            id,
            Sim {
                pid,
                state: ProcessState::STARTING,
                stopped: false,
                last_heartbeat: self.now,
            },
        );
        pid
    }

    /// A process already running before the supervisor started (for adoption), in `state`.
    pub fn preexisting(&mut self, name: &str, state: ProcessState) -> u32 {
        let id = self.id(name);
        let pid = self.spawn_sim(id);
        self.running.get_mut(&id).unwrap().state = state;
        pid
    }

    /// SIGKILL from outside: the shell reaps it on the next tick.
    pub fn kill(&mut self, name: &str) -> u32 {
        let id = self.id(name);
        let s = self.running.remove(&id).expect("running");
        self.sup.on_event(
            self.now,
            Event::Ended {
                id,
                pid: s.pid,
                how: Ended::Signalled(9),
            },
        );
        s.pid
    }

    /// The process exits by itself with `code`.
    pub fn exit(&mut self, name: &str, code: i32) {
        let id = self.id(name);
        let s = self.running.remove(&id).expect("running");
        self.sup.on_event(
            self.now,
            Event::Ended {
                id,
                pid: s.pid,
                how: Ended::Exited(code),
            },
        );
    }

    pub fn sigstop(&mut self, name: &str) {
        let id = self.id(name);
        self.running.get_mut(&id).unwrap().stopped = true;
    }

    pub fn pid(&self, name: &str) -> Option<u32> {
        self.running.get(&self.id(name)).map(|s| s.pid)
    }

    pub fn state(&self, name: &str) -> Option<ProcessState> {
        self.running.get(&self.id(name)).map(|s| s.state)
    }

    /// An operator's request from `origin`, published now; taken in before the next tick.
    pub fn operator(&mut self, origin: &str, request_id: u64, command: OperatorCommand) {
        self.sup.on_event(
            self.now,
            Event::Operator {
                origin: FixedName::new(origin),
                request_id,
                command,
                at_ns: self.now,
            },
        );
    }

    /// The operators' answers since `t`: (time, request id, command, accepted, held).
    pub fn answers_since(&self, t: u64) -> Vec<(u64, u64, OperatorCommand, bool, bool)> {
        self.since(t)
            .filter_map(|(at, a)| match a {
                Action::OperatorAnswer {
                    request_id,
                    command,
                    accepted,
                    held,
                } => Some((*at, *request_id, *command, *accepted, *held)),
                _ => None,
            })
            .collect()
    }

    /// The actions logged since `t`.
    pub fn since(&self, t: u64) -> impl Iterator<Item = &(u64, Action)> {
        self.log.iter().filter(move |(at, _)| *at >= t)
    }

    pub fn permits_since(&self, t: u64) -> Vec<(u64, DrivePermit)> {
        self.since(t)
            .filter_map(|(at, a)| match a {
                Action::Permit(p) => Some((*at, *p)),
                _ => None,
            })
            .collect()
    }

    pub fn reports_since(&self, t: u64) -> Vec<(u64, Report)> {
        self.since(t)
            .filter_map(|(at, a)| match a {
                Action::Report(r) => Some((*at, *r)),
                _ => None,
            })
            .collect()
    }

    pub fn starts_of(&self, name: &str) -> Vec<(u64, bool)> {
        let id = self.id(name);
        self.log
            .iter()
            .filter_map(|(at, a)| match a {
                Action::Start { id: i, restart } if *i == id => Some((*at, *restart)),
                _ => None,
            })
            .collect()
    }

    pub fn requests_to(&self, name: &str, since: u64) -> Vec<(u64, LifecycleCommand, bool)> {
        let id = self.id(name);
        self.since(since)
            .filter_map(|(at, a)| match a {
                Action::Request {
                    id: i,
                    command,
                    retry,
                    ..
                } if *i == id => Some((*at, *command, *retry)),
                _ => None,
            })
            .collect()
    }

    /// The permit in force at the current time (the last one published, if still valid).
    pub fn permit_valid(&self) -> bool {
        self.permits_since(0)
            .last()
            .is_some_and(|(_, p)| p.granted == 1 && p.valid_until_ns > self.now)
    }

    /// Time of the first permit publication since `t` with `granted`.
    pub fn first_permit(&self, t: u64, granted: bool) -> Option<u64> {
        self.permits_since(t)
            .into_iter()
            .find(|(_, p)| (p.granted == 1) == granted)
            .map(|(at, _)| at)
    }
}
