//! A bounded hand-over from Zenoh's threads to the link's loop that counts what it refuses.
//!
//! Queries arrive on Zenoh's own threads at whatever rate a ground station (or a flood) sends
//! them; the loop serves them every poll. Zenoh's ring channel overwrote its oldest entry without
//! a trace, so a flood was invisible in the heartbeat. This queue keeps the first `capacity`
//! waiting and refuses the rest, counting each: the ones already accepted are served in order,
//! and `query_dropped` in the link's heartbeat says a flood happened and how large it was.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// The sending end, moved into the Zenoh callback.
#[derive(Debug)]
pub struct Offer<T> {
    tx: SyncSender<T>,
    refused: Arc<AtomicU64>,
}

impl<T> Offer<T> {
    /// Hands `item` over, or drops it and counts it when the queue is full. Never blocks: it runs
    /// on Zenoh's threads.
    pub fn offer(&self, item: T) {
        // Full, or the loop gone (the link stopping): either way the query is not served.
        if self.tx.try_send(item).is_err() {
            self.refused.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The receiving end, polled by the loop.
#[derive(Debug)]
pub struct Waiting<T> {
    rx: Receiver<T>,
    refused: Arc<AtomicU64>,
}

impl<T> Waiting<T> {
    /// The oldest accepted item, if any.
    pub fn take(&self) -> Option<T> {
        self.rx.try_recv().ok()
    }

    /// Items refused since the queue was made.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }
}

/// A queue that holds at most `capacity` items.
pub fn bounded<T>(capacity: usize) -> (Offer<T>, Waiting<T>) {
    let (tx, rx) = sync_channel(capacity);
    let refused = Arc::new(AtomicU64::new(0));
    (
        Offer {
            tx,
            refused: refused.clone(),
        },
        Waiting { rx, refused },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flood_keeps_the_first_and_counts_the_rest() {
        let (offer, waiting) = bounded(16);
        for i in 0..40 {
            offer.offer(i);
        }
        assert_eq!(waiting.refused(), 24);
        let taken: Vec<i32> = std::iter::from_fn(|| waiting.take()).collect();
        assert_eq!(taken, (0..16).collect::<Vec<_>>());
        // Room again once served.
        offer.offer(99);
        assert_eq!(waiting.take(), Some(99));
        assert_eq!(waiting.refused(), 24);
    }

    #[test]
    fn offers_from_other_threads_are_all_accounted_for() {
        let (offer, waiting) = bounded(8);
        let offer = Arc::new(offer);
        let senders: Vec<_> = (0..4)
            .map(|_| {
                let offer = offer.clone();
                std::thread::spawn(move || (0..100).for_each(|i| offer.offer(i)))
            })
            .collect();
        senders.into_iter().for_each(|s| s.join().unwrap());
        let taken = std::iter::from_fn(|| waiting.take()).count() as u64;
        assert_eq!(taken, 8);
        assert_eq!(taken + waiting.refused(), 400);
    }
}
