//! A delay line: results become visible to the next stage a processing time after their input
//! arrived, in the order they become ready (ties in the order they were queued).

use std::collections::VecDeque;

/// Items waiting for their ready time.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    queue: VecDeque<(f64, T)>,
}

impl<T> Default for DelayLine<T> {
    fn default() -> Self {
        Self {
            queue: VecDeque::new(),
        }
    }
}

impl<T> DelayLine<T> {
    /// Queue `item`, ready at `ready_s`.
    pub fn push(&mut self, ready_s: f64, item: T) {
        let pos = self
            .queue
            .iter()
            .position(|(t, _)| *t > ready_s)
            .unwrap_or(self.queue.len());
        self.queue.insert(pos, (ready_s, item));
    }

    /// The next item ready at or before `now_s`, if any.
    pub fn pop_due(&mut self, now_s: f64) -> Option<T> {
        if self.queue.front().is_some_and(|(t, _)| *t <= now_s + 1e-9) {
            self.queue.pop_front().map(|(_, item)| item)
        } else {
            None
        }
    }

    pub fn len(&self) -> usize {
        self.queue.len()
    }

    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_come_out_in_ready_order_and_not_before() {
        let mut d = DelayLine::default();
        d.push(0.3, "c");
        d.push(0.1, "a");
        d.push(0.3, "d");
        d.push(0.2, "b");
        assert_eq!(d.pop_due(0.05), None);
        assert_eq!(d.pop_due(0.25), Some("a"));
        assert_eq!(d.pop_due(0.25), Some("b"));
        assert_eq!(d.pop_due(0.25), None);
        assert_eq!(d.pop_due(1.0), Some("c"), "ties keep their queueing order");
        assert_eq!(d.pop_due(1.0), Some("d"));
        assert!(d.is_empty());
    }
}
