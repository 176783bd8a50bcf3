//! Operator commands from the ground, as plain code: a query on `stair/<robot>/command/<name>`
//! becomes an [`OperatorRequest`] for the supervisor, and the supervisor's answer (or its absence
//! past the timeout) becomes the reply. The link decides nothing itself: whether the robot stops
//! or climbs is the supervisor's, through the drive permit.

use std::collections::VecDeque;

use serde::Serialize;
use shm_types::{FixedName, Message, OperatorCommand, OperatorRequest, OperatorResponse};

/// Commands waiting for the supervisor's answer; beyond this a new one is refused (a flood of
/// commands must not grow the link).
pub const MAX_PENDING: usize = 16;

/// The reply to a command query.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Reply {
    pub command: String,
    /// `accepted`, `refused` (by the supervisor), `timeout`, `unknown_command` or `busy`.
    pub outcome: &'static str,
    /// Whether the operator's STOP holds the permit (as the supervisor answered).
    pub held: Option<bool>,
}

impl Reply {
    pub fn ok(&self) -> bool {
        self.outcome == "accepted"
    }
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    request_id: u64,
    command: OperatorCommand,
    deadline_ns: u64,
}

#[derive(Debug)]
pub struct Commands {
    next_id: u64,
    timeout_ns: u64,
    pending: VecDeque<Pending>,
}

impl Commands {
    /// Request ids start at `now_ns`, so a restarted link never repeats one the supervisor has
    /// answered (it would answer again instead of carrying the command out).
    pub fn new(now_ns: u64, timeout_ns: u64) -> Self {
        Self {
            next_id: now_ns,
            timeout_ns,
            pending: VecDeque::new(),
        }
    }

    /// A command by name from `origin`: the request to publish and its id, or the reply at once
    /// when it cannot be sent.
    pub fn submit(&mut self, name: &str, origin: &str, now_ns: u64) -> Result<(u64, OperatorRequest), Reply> {
        let refuse = |outcome| Reply {
            command: name.chars().take(32).collect(),
            outcome,
            held: None,
        };
        let command = OperatorCommand::parse(name).ok_or_else(|| refuse("unknown_command"))?;
        if self.pending.len() >= MAX_PENDING {
            return Err(refuse("busy"));
        }
        self.next_id += 1;
        let mut r = OperatorRequest::zeroed();
        r.request_id = self.next_id;
        r.command = command;
        r.origin = FixedName::new(origin);
        self.pending.push_back(Pending {
            request_id: r.request_id,
            command,
            deadline_ns: now_ns + self.timeout_ns,
        });
        Ok((r.request_id, r))
    }

    /// The supervisor's answer: the reply for its request, if the link is waiting for it.
    pub fn on_response(&mut self, r: &OperatorResponse) -> Option<(u64, Reply)> {
        let i = self.pending.iter().position(|p| p.request_id == r.request_id)?;
        let p = self.pending.remove(i)?;
        Some((
            p.request_id,
            Reply {
                command: p.command.name().to_string(),
                outcome: if r.accepted == 1 { "accepted" } else { "refused" },
                held: Some(r.held == 1),
            },
        ))
    }

    /// Requests unanswered past their deadline at `now_ns`, with their timeout replies.
    pub fn expire(&mut self, now_ns: u64) -> Vec<(u64, Reply)> {
        let mut out = Vec::new();
        while let Some(p) = self.pending.front().copied().filter(|p| p.deadline_ns <= now_ns) {
            self.pending.pop_front();
            out.push((
                p.request_id,
                Reply {
                    command: p.command.name().to_string(),
                    outcome: "timeout",
                    held: None,
                },
            ));
        }
        out
    }

    pub fn pending(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    const MS: u64 = 1_000_000;

    fn answer(request_id: u64, accepted: u8, held: u8) -> OperatorResponse {
        let mut r = OperatorResponse::zeroed();
        r.request_id = request_id;
        r.accepted = accepted;
        r.held = held;
        r
    }

    #[test]
    fn a_command_is_answered_by_the_supervisor_or_times_out() {
        let mut c = Commands::new(1000, 100 * MS);
        let (id, r) = c.submit("stop", "ground", 0).unwrap();
        assert_eq!((r.command, r.origin.as_str()), (OperatorCommand::STOP, "ground"));
        assert!(c.on_response(&answer(id + 7, 1, 1)).is_none(), "not ours");
        let (got, reply) = c.on_response(&answer(id, 1, 1)).unwrap();
        assert_eq!(got, id);
        assert!(reply.ok() && reply.held == Some(true));
        let (id2, _) = c.submit("climb", "ground", 0).unwrap();
        assert!(id2 > id);
        assert!(c.expire(99 * MS).is_empty());
        assert_eq!(c.expire(100 * MS)[0].1.outcome, "timeout");
        assert_eq!(c.pending(), 0);
    }

    #[test]
    fn unknown_commands_and_a_flood_are_refused_without_growing() {
        let mut c = Commands::new(0, 100 * MS);
        assert_eq!(
            c.submit("self_destruct", "g", 0).unwrap_err().outcome,
            "unknown_command"
        );
        for _ in 0..MAX_PENDING {
            c.submit("stop", "g", 0).unwrap();
        }
        assert_eq!(c.submit("stop", "g", 0).unwrap_err().outcome, "busy");
        assert_eq!(c.pending(), MAX_PENDING);
    }

    proptest! {
        #[test]
        fn any_command_name_is_refused_or_sent_never_a_panic(name in ".{0,80}", origin in ".{0,80}") {
            let mut c = Commands::new(0, MS);
            match c.submit(&name, &origin, 0) {
                Ok((_, r)) => prop_assert!(r.command.name() == name),
                Err(reply) => prop_assert!(reply.command.chars().count() <= 32),
            }
        }
    }
}
