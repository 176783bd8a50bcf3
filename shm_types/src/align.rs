//! [`HeldInputs`]: when a task applies an input that arrives between its own clock ticks.
//!
//! The estimator runs on the gyro's samples and the controller on the estimates; tilt readings,
//! drive reports and perception results arrive in between, from other processes. Applied the
//! moment they arrive, their effect would depend on the scheduler: a wall observation received
//! just before a step or just after it gives two different commands, and no recording can say
//! which happened. So a task applies such an input at a time its header fixes, its publish time
//! plus a small margin, at the first of its own ticks at or after that time, and its process takes
//! every queued input before each tick. The process, the simulator's fast mode and `stairctl
//! replay run` then apply every input at the same point, and a replay of a recording reproduces
//! the robot bit for bit.
//!
//! An input that arrives after its time has already passed (delivered later than its stamp by
//! more than the margin) is applied at once and reported late: the one case where the robot and a
//! replay can part, and the count says how often it happened.

use crate::Header;

/// Why [`HeldInputs::hold`] did not hold an input: the caller applies it at once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotHeld {
    /// Its time to apply had passed when it arrived (a hop slower than the lag).
    Late,
    /// Every slot was taken (more inputs within one lag than the task is sized for).
    Full,
}

impl NotHeld {
    /// The name it is counted under in a heartbeat.
    pub fn name(self) -> &'static str {
        match self {
            Self::Late => "input_late",
            Self::Full => "input_hold_full",
        }
    }
}

/// Up to `N` inputs held until their time to apply, without allocating.
#[derive(Debug, Clone)]
pub struct HeldInputs<T: Copy, const N: usize> {
    slots: [Option<(u64, T, Header)>; N],
    lag_ns: u64,
    /// The task's newest tick (its last gyro sample, its last step): an input due by then
    /// arrived late.
    ticked_ns: u64,
}

impl<T: Copy, const N: usize> HeldInputs<T, N> {
    /// Inputs become due `lag_ns` after their publish time.
    pub fn new(lag_ns: u64) -> Self {
        Self {
            slots: [None; N],
            lag_ns,
            ticked_ns: 0,
        }
    }

    /// When an input with this header is due.
    fn due_ns(&self, header: &Header) -> u64 {
        header.published_ns.saturating_add(self.lag_ns)
    }

    /// Hold `input` until it is due. One due at or before the newest tick ([`Self::take_due`]'s
    /// time) arrived late and is handed back to be applied at once, as is one that finds every
    /// slot taken.
    pub fn hold(&mut self, input: T, header: &Header) -> Result<(), NotHeld> {
        let due = self.due_ns(header);
        if due <= self.ticked_ns {
            return Err(NotHeld::Late);
        }
        let slot = self.slots.iter_mut().find(|s| s.is_none()).ok_or(NotHeld::Full)?;
        *slot = Some((due, input, *header));
        Ok(())
    }

    /// The held input due first at or before `now_ns` (ties: the earlier publisher's sequence
    /// order, then the source), taken out. Call until `None` at each tick; `now_ns` is then the
    /// newest tick.
    pub fn take_due(&mut self, now_ns: u64) -> Option<(T, Header)> {
        self.ticked_ns = self.ticked_ns.max(now_ns);
        let key = |s: &(u64, T, Header)| (s.0, s.2.published_ns, s.2.source.0, s.2.seq);
        let first = self
            .slots
            .iter_mut()
            .filter(|s| s.as_ref().is_some_and(|s| s.0 <= now_ns))
            .min_by_key(|s| s.as_ref().map(key))?;
        first.take().map(|(_, input, header)| (input, header))
    }

    pub fn len(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Named counts a task keeps between two drains by its shell (into the heartbeat), for what it
/// refuses or holds where no caller is waiting for an answer: a held input refused when it is
/// applied, a late one. Fixed-size: a name past the last slot is counted under the last.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    counts: [(&'static str, u64); 12],
}

impl Tally {
    pub fn add(&mut self, name: &'static str) {
        let last = self.counts.len() - 1;
        let i = self
            .counts
            .iter()
            .position(|(n, c)| *c == 0 || *n == name)
            .unwrap_or(last);
        if self.counts[i].1 == 0 {
            self.counts[i].0 = name;
        }
        self.counts[i].1 += 1;
    }

    /// Every name with its count since the last drain, and start over.
    pub fn drain(&mut self) -> impl Iterator<Item = (&'static str, u64)> + use<> {
        let taken = std::mem::take(&mut self.counts);
        taken.into_iter().take_while(|(_, c)| *c > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SourceId;

    fn published(at_ns: u64, source: u32) -> Header {
        Header {
            seq: 1,
            published_ns: at_ns,
            acquired_ns: at_ns,
            origin_ns: at_ns,
            source: SourceId(source),
            flags: 0,
        }
    }

    #[test]
    fn inputs_come_out_in_due_order_whatever_order_they_arrived_in() {
        let mut held: HeldInputs<char, 4> = HeldInputs::new(100);
        held.hold('b', &published(2_000, 1)).unwrap();
        held.hold('a', &published(1_000, 2)).unwrap();
        held.hold('c', &published(2_000, 3)).unwrap();
        assert_eq!(held.take_due(1_099), None, "not due before publish + lag");
        assert_eq!(held.take_due(1_100).map(|x| x.0), Some('a'));
        assert_eq!(held.take_due(1_100), None);
        assert_eq!(held.take_due(5_000).map(|x| x.0), Some('b'), "ties by source");
        assert_eq!(held.take_due(5_000).map(|x| x.0), Some('c'));
        assert!(held.is_empty());
    }

    #[test]
    fn a_late_input_and_a_full_buffer_are_handed_back() {
        let mut held: HeldInputs<u8, 1> = HeldInputs::new(100);
        assert_eq!(held.take_due(1_099), None, "a tick at 1099");
        held.hold(2, &published(1_000, 1)).unwrap();
        assert_eq!(held.hold(3, &published(1_001, 1)), Err(NotHeld::Full));
        assert_eq!(held.len(), 1);
        assert_eq!(held.take_due(1_100).map(|x| x.0), Some(2), "a tick at 1100");
        assert_eq!(held.hold(1, &published(1_000, 1)), Err(NotHeld::Late));
        assert!(held.is_empty());
    }

    #[test]
    fn a_tally_counts_by_name_until_drained() {
        let mut t = Tally::default();
        t.add("a");
        t.add("b");
        t.add("a");
        assert_eq!(t.drain().collect::<Vec<_>>(), [("a", 2), ("b", 1)]);
        assert_eq!(t.drain().count(), 0);
    }
}
