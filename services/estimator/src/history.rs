//! Late measurements: a bounded, time-ordered buffer of recent events and the state after each.
//!
//! A laser heading is about a scan period old when it arrives, a vision heading a frame's processing
//! time; fusing either as if it were current would inject the rotation of the last few tens of
//! milliseconds as a heading error (0.05 s at 30°/s is 1.5°). Instead an event is inserted at the
//! time it was TAKEN: the state after the event before it is restored, the new event applied, and every
//! later event (gyro samples and measurements) re-applied on top. The re-applied measurements are not
//! gated again: their acceptance was decided once, on arrival.
//!
//! The same mechanism lets a measurement stamped slightly AFTER the last gyro sample be fused (the
//! state is advanced to it at the held rate); a gyro sample arriving later slots in before it.

use std::collections::VecDeque;

use crate::params::FilterSettings;
use crate::state::{CoreState, Event};
use crate::status::Rejection;
use crate::update::Innovation;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    event: Event,
    after: CoreState,
}

/// Where an inserted event landed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Inserted {
    pub innovation: Option<Innovation>,
    /// Inserted before at least one later event, which were then re-applied.
    pub late: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct History {
    entries: VecDeque<Entry>,
    span_s: f64,
    max_entries: usize,
}

impl History {
    /// A history starting from `state`.
    pub(crate) fn new(state: CoreState, s: &FilterSettings) -> Self {
        let max_entries = s.history_max_entries.max(2);
        let mut entries = VecDeque::with_capacity(max_entries + 1);
        entries.push_back(Entry {
            event: Event::Start { t: state.t },
            after: state,
        });
        Self {
            entries,
            span_s: s.history_span_s,
            max_entries,
        }
    }

    /// The current state (after the latest event).
    pub(crate) fn latest(&self) -> &CoreState {
        &self.entries.back().expect("a history is never empty").after
    }

    /// The earliest time an event can still be inserted at.
    pub(crate) fn earliest_t(&self) -> f64 {
        self.entries.front().expect("a history is never empty").event.t()
    }

    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }

    /// Insert `event` at its time (after any event with the same time), gating it with `gate`.
    /// On `Err` nothing changed.
    pub(crate) fn insert(
        &mut self,
        event: Event,
        gate: Option<f64>,
        s: &FilterSettings,
    ) -> Result<Inserted, Rejection> {
        let t = event.t();
        let pos = self.entries.partition_point(|e| e.event.t() <= t);
        if pos == 0 {
            return Err(Rejection::TooOld);
        }
        let mut state = self.entries[pos - 1].after;
        let innovation = state.apply(&event, gate, s)?;
        if !state.is_finite() {
            return Err(Rejection::Numerical);
        }
        let late = pos < self.entries.len();
        self.entries.insert(pos, Entry { event, after: state });
        for i in pos + 1..self.entries.len() {
            let mut next = state;
            // A re-applied measurement that no longer linearises (say, now ill-conditioned) still
            // advances time (apply does that first); only its update is skipped.
            let ev = self.entries[i].event;
            let _ = next.apply(&ev, None, s);
            if !next.is_finite() {
                next = state;
            }
            state = next;
            self.entries[i].after = state;
        }
        self.trim();
        Ok(Inserted { innovation, late })
    }

    /// Drop the oldest entries beyond the span or the count bound (always keeping the latest).
    fn trim(&mut self) {
        let latest_t = self.latest().t;
        while self.entries.len() > 1
            && (self.entries.len() > self.max_entries || latest_t - self.entries[1].event.t() > self.span_s)
        {
            self.entries.pop_front();
        }
    }
}
