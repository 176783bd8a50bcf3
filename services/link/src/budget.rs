//! The link's bandwidth budget: a token bucket of payload bytes, refilled at the configured rate,
//! holding at most one second of it. A message that does not fit is dropped, never queued: the
//! link must not grow its memory or delay what comes next when the radio is slow.

/// What a message is, in the order the budget sacrifices them (first dropped first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Class {
    Attitude,
    Heartbeat,
    Latency,
    Status,
    Event,
}

impl Class {
    pub const ALL: [Class; 5] = [
        Class::Attitude,
        Class::Heartbeat,
        Class::Latency,
        Class::Status,
        Class::Event,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Attitude => "attitude",
            Self::Heartbeat => "heartbeat",
            Self::Latency => "latency",
            Self::Status => "status",
            Self::Event => "event",
        }
    }

    /// The share of the bucket a class may not dip into: the higher classes keep a reserve the
    /// lower ones cannot take, so a burst of attitude never starves the events.
    fn reserve_fraction(self) -> f64 {
        match self {
            Self::Attitude => 0.5,
            Self::Heartbeat | Self::Latency => 0.25,
            Self::Status => 0.1,
            Self::Event => 0.0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Budget {
    rate_bytes_per_s: f64,
    tokens: f64,
    last_ns: Option<u64>,
    sent: [u64; 5],
    dropped: [u64; 5],
    sent_bytes: u64,
}

impl Budget {
    pub fn new(bytes_per_s: u64) -> Self {
        Self {
            rate_bytes_per_s: bytes_per_s as f64,
            tokens: bytes_per_s as f64,
            last_ns: None,
            sent: [0; 5],
            dropped: [0; 5],
            sent_bytes: 0,
        }
    }

    /// Whether a message of `bytes` of `class` may go at `now_ns`; if so its bytes are spent.
    pub fn admit(&mut self, class: Class, bytes: usize, now_ns: u64) -> bool {
        if let Some(last) = self.last_ns {
            let dt = now_ns.saturating_sub(last) as f64 / 1e9;
            self.tokens = (self.tokens + dt * self.rate_bytes_per_s).min(self.rate_bytes_per_s);
        }
        self.last_ns = Some(self.last_ns.map_or(now_ns, |l| l.max(now_ns)));
        let floor = class.reserve_fraction() * self.rate_bytes_per_s;
        let i = class as usize;
        if self.tokens - bytes as f64 >= floor {
            self.tokens -= bytes as f64;
            self.sent[i] += 1;
            self.sent_bytes += bytes as u64;
            true
        } else {
            self.dropped[i] += 1;
            false
        }
    }

    pub fn dropped(&self, class: Class) -> u64 {
        self.dropped[class as usize]
    }

    pub fn sent(&self, class: Class) -> u64 {
        self.sent[class as usize]
    }

    pub fn sent_bytes(&self) -> u64 {
        self.sent_bytes
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_flood_of_attitude_leaves_room_for_events() {
        let mut b = Budget::new(10_000);
        let mut t = 0;
        for _ in 0..1000 {
            b.admit(Class::Attitude, 300, t);
            t += S / 1000;
        }
        assert!(b.dropped(Class::Attitude) > 0);
        assert!(b.admit(Class::Event, 2_000, t), "the reserve is still there");
        assert!(b.admit(Class::Status, 2_000, t));
    }

    proptest! {
        /// Over any run, what is admitted never exceeds one second's burst plus the rate times
        /// the time elapsed.
        #[test]
        fn admitted_bytes_stay_within_the_rate(
            rate in 1_024u64..1_000_000,
            msgs in proptest::collection::vec((0usize..5, 1usize..20_000, 0u64..50_000_000), 1..400),
        ) {
            let mut b = Budget::new(rate);
            let mut t = 0;
            for (c, bytes, dt) in msgs {
                t += dt;
                b.admit(Class::ALL[c], bytes, t);
            }
            let bound = rate as f64 * (1.0 + t as f64 / 1e9);
            prop_assert!(b.sent_bytes() as f64 <= bound + 1.0, "{} > {}", b.sent_bytes(), bound);
        }
    }
}
