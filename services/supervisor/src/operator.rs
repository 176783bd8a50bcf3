//! The operator's hold and the requests already answered.
//!
//! An operator's STOP holds the climb (the controller inactive, no drive permit) until a CLIMB;
//! the set's decisions read [`OperatorHold::held`]. Every request is answered, and a request seen
//! again (a client's retry, keyed by its sender and id) gets the same answer without being carried
//! out again. Only the last [`REMEMBERED`] requests are kept: a retry comes within moments, and
//! the memory stays bounded however many requests arrive.

use shm_types::{FixedName, OperatorCommand};

use crate::events::Verdict;

/// How many answered requests are remembered for retries.
pub const REMEMBERED: usize = 16;

/// A request answered, as it is answered again when repeated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Answered {
    pub origin: FixedName,
    pub request_id: u64,
    pub command: OperatorCommand,
    pub verdict: Verdict,
    /// The hold in force after the request.
    pub held: bool,
}

/// The operator's hold and the last requests answered.
#[derive(Debug, Clone)]
pub struct OperatorHold {
    held: bool,
    /// Oldest first; at most [`REMEMBERED`].
    recent: std::collections::VecDeque<Answered>,
}

impl OperatorHold {
    /// `held`: the set starts held (`supervisor.hold_at_start`).
    pub fn new(held: bool) -> Self {
        Self {
            held,
            recent: std::collections::VecDeque::with_capacity(REMEMBERED),
        }
    }

    pub fn held(&self) -> bool {
        self.held
    }

    pub fn set_held(&mut self, held: bool) {
        self.held = held;
    }

    /// The answer given to this sender's request `request_id`, if it was seen recently.
    pub fn recall(&self, origin: FixedName, request_id: u64) -> Option<Answered> {
        self.recent
            .iter()
            .rev()
            .find(|a| a.origin == origin && a.request_id == request_id)
            .copied()
    }

    /// Remember an answer; the oldest is forgotten beyond [`REMEMBERED`].
    pub fn remember(&mut self, answered: Answered) {
        if self.recent.len() == REMEMBERED {
            self.recent.pop_front();
        }
        self.recent.push_back(answered);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answered(origin: &str, request_id: u64) -> Answered {
        Answered {
            origin: FixedName::new(origin),
            request_id,
            command: OperatorCommand::STOP,
            verdict: Verdict::Accepted,
            held: true,
        }
    }

    #[test]
    fn requests_are_recalled_by_sender_and_id_within_a_bounded_memory() {
        let mut h = OperatorHold::new(false);
        h.remember(answered("link", 1));
        assert_eq!(h.recall(FixedName::new("link"), 1), Some(answered("link", 1)));
        assert_eq!(
            h.recall(FixedName::new("stairctl"), 1),
            None,
            "ids are per sender"
        );
        for id in 2..=REMEMBERED as u64 + 1 {
            h.remember(answered("link", id));
        }
        assert_eq!(h.recent.len(), REMEMBERED);
        assert_eq!(
            h.recall(FixedName::new("link"), 1),
            None,
            "the oldest is forgotten"
        );
        assert!(h.recall(FixedName::new("link"), 2).is_some());
    }
}
