//! Sample loss per publisher: the gaps in each publisher's own sequence numbers.
//!
//! Every publisher numbers its samples from 1 (`Header::seq`), so on a topic with several
//! publishers (the simulated `can/bus`: every node publishes) the sequence a subscriber sees
//! interleaves several counters. Comparing consecutive samples across publishers counted hundreds of
//! thousands of "lost" samples in a normal climb; a gap is only a gap within one publisher's stream,
//! told apart by the header's `source`.
//!
//! The table is fixed when the subscriber is created (one slot per publisher the topic admits), so
//! a subscriber's memory never grows at run time. A publisher that finds the table full takes the
//! slot of the one heard from least recently (a publisher that is gone); each such eviction is
//! counted, never hidden.

use shm_types::SourceId;

#[derive(Debug, Clone, Copy)]
struct Slot {
    source: SourceId,
    last_seq: u64,
    /// Receive count when this publisher was last heard from, for eviction.
    last_heard: u64,
}

/// What one received sample says about losses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Observation {
    /// Samples of this publisher lost between its previous sample and this one.
    pub lost: u64,
    /// This publisher took the slot of another (the table was full).
    pub evicted: bool,
    /// The sequence went backwards: a new instance of the publisher (a restarted process).
    pub restarted: bool,
}

/// The last sequence number seen from each publisher of one topic, for one subscriber.
#[derive(Debug, Clone)]
pub struct LossTable {
    slots: Vec<Slot>,
    capacity: usize,
    received: u64,
}

impl LossTable {
    /// A table for up to `capacity` publishers (at least one).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            slots: Vec::with_capacity(capacity),
            capacity,
            received: 0,
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Account for a sample numbered `seq` by publisher `source`.
    ///
    /// The first sample of a publisher counts no loss: what it sent before this subscriber heard
    /// from it was never this subscriber's to lose (a late subscriber, or a topic without history).
    pub fn observe(&mut self, source: SourceId, seq: u64) -> Observation {
        self.received += 1;
        let now = self.received;
        if let Some(slot) = self.slots.iter_mut().find(|s| s.source == source) {
            let last = core::mem::replace(&mut slot.last_seq, seq);
            slot.last_heard = now;
            return if seq > last {
                Observation {
                    lost: seq - last - 1,
                    ..Observation::default()
                }
            } else {
                Observation {
                    restarted: true,
                    ..Observation::default()
                }
            };
        }
        let slot = Slot {
            source,
            last_seq: seq,
            last_heard: now,
        };
        if self.slots.len() < self.capacity {
            self.slots.push(slot);
            return Observation::default();
        }
        let oldest = self
            .slots
            .iter_mut()
            .min_by_key(|s| s.last_heard)
            .expect("a full table has slots");
        *oldest = slot;
        Observation {
            evicted: true,
            ..Observation::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: SourceId = SourceId::of("acq-can");
    const B: SourceId = SourceId::of("stairsim");
    const C: SourceId = SourceId::of("third");

    fn lost(t: &mut LossTable, s: SourceId, seq: u64) -> u64 {
        t.observe(s, seq).lost
    }

    #[test]
    fn interleaved_publishers_lose_nothing() {
        let mut t = LossTable::new(8);
        let mut total = 0;
        for i in 1..=1000u64 {
            // Two publishers far apart in their numbering, interleaved as on the CAN bus.
            total += lost(&mut t, A, i);
            total += lost(&mut t, B, 50_000 + i);
        }
        assert_eq!(total, 0);
    }

    #[test]
    fn gaps_are_counted_per_publisher() {
        let mut t = LossTable::new(8);
        for (s, seq, want) in [
            (A, 1, 0),
            (B, 10, 0),
            (A, 2, 0),
            (B, 14, 3),
            (A, 7, 4),
            (B, 15, 0),
        ] {
            assert_eq!(lost(&mut t, s, seq), want, "{s:?} {seq}");
        }
    }

    #[test]
    fn a_restarted_publisher_counts_no_loss() {
        let mut t = LossTable::new(2);
        lost(&mut t, A, 500);
        let o = t.observe(A, 1);
        assert_eq!(
            o,
            Observation {
                restarted: true,
                ..Observation::default()
            }
        );
        assert_eq!(lost(&mut t, A, 3), 1);
    }

    #[test]
    fn a_full_table_evicts_the_publisher_heard_from_least_recently() {
        let mut t = LossTable::new(2);
        lost(&mut t, A, 1);
        lost(&mut t, B, 1);
        lost(&mut t, A, 2);
        let o = t.observe(C, 1);
        assert!(o.evicted && o.lost == 0, "{o:?}");
        // A kept its slot: its gap is still seen; B's history is gone, so it starts afresh.
        assert_eq!(lost(&mut t, A, 5), 2);
        assert!(t.observe(B, 9).evicted);
        assert_eq!(t.capacity(), 2);
    }
}
