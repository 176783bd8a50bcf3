//! What a process's heartbeats say happened to it: first seen, restarted (a new pid), a change of
//! state, inputs rejected and deadlines missed since its previous heartbeat. The Foxglove view's
//! log and the ground-station link's events both tell these.

use std::collections::BTreeMap;

use shm_types::{Heartbeat, ProcessState};

/// One piece of news from a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProcessEvent {
    Seen {
        pid: u32,
        state: ProcessState,
    },
    Restarted {
        from: u32,
        to: u32,
        state: ProcessState,
    },
    StateChanged {
        from: ProcessState,
        to: ProcessState,
    },
    /// Inputs rejected since the previous heartbeat of the same instance.
    Rejected(u64),
    /// Input deadlines missed since the previous heartbeat of the same instance.
    DeadlinesMissed(u64),
}

#[derive(Debug, Clone, Copy)]
struct Last {
    pid: u32,
    state: ProcessState,
    rejected: u64,
    deadline_misses: u64,
}

/// The last heartbeat of every process, to tell what the next one changes.
#[derive(Debug, Clone, Default)]
pub struct ProcessTracker {
    last: BTreeMap<String, Last>,
}

impl ProcessTracker {
    /// The news `hb` brings, in order; a restart says nothing of the new instance's counters.
    pub fn observe(&mut self, hb: &Heartbeat) -> Vec<ProcessEvent> {
        let now = Last {
            pid: hb.pid,
            state: hb.state,
            rejected: hb.rejected,
            deadline_misses: hb.deadline_misses,
        };
        let mut events = Vec::new();
        match self.last.insert(hb.process.as_str().to_string(), now) {
            None => events.push(ProcessEvent::Seen {
                pid: now.pid,
                state: now.state,
            }),
            Some(b) if b.pid != now.pid => events.push(ProcessEvent::Restarted {
                from: b.pid,
                to: now.pid,
                state: now.state,
            }),
            Some(b) => {
                if b.state != now.state {
                    events.push(ProcessEvent::StateChanged {
                        from: b.state,
                        to: now.state,
                    });
                }
                if now.rejected > b.rejected {
                    events.push(ProcessEvent::Rejected(now.rejected - b.rejected));
                }
                if now.deadline_misses > b.deadline_misses {
                    events.push(ProcessEvent::DeadlinesMissed(
                        now.deadline_misses - b.deadline_misses,
                    ));
                }
            }
        }
        events
    }
}

#[cfg(test)]
mod tests {
    use shm_types::{FixedName, Message};

    use super::*;

    fn hb(pid: u32, state: ProcessState, rejected: u64) -> Heartbeat {
        let mut h = Heartbeat::zeroed();
        h.process = FixedName::new("estimator");
        h.pid = pid;
        h.state = state;
        h.rejected = rejected;
        h
    }

    #[test]
    fn seen_state_faults_and_restarts_in_order() {
        let mut t = ProcessTracker::default();
        let (a, i) = (ProcessState::ACTIVE, ProcessState::INACTIVE);
        assert_eq!(t.observe(&hb(1, i, 0)), [ProcessEvent::Seen { pid: 1, state: i }]);
        assert!(t.observe(&hb(1, i, 0)).is_empty());
        assert_eq!(
            t.observe(&hb(1, a, 2)),
            [
                ProcessEvent::StateChanged { from: i, to: a },
                ProcessEvent::Rejected(2)
            ]
        );
        assert_eq!(
            t.observe(&hb(2, a, 0)),
            [ProcessEvent::Restarted {
                from: 1,
                to: 2,
                state: a
            }]
        );
        assert_eq!(t.observe(&hb(2, a, 1)), [ProcessEvent::Rejected(1)]);
    }
}
