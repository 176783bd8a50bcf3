//! When a periodic input's next sample is due, so a spin-then-block loop can start polling just
//! before it instead of sleeping through it.
//!
//! A hot-chain stage is woken by the previous stage's output (the estimator by the gyro, the
//! controller by the attitude), so a spin window after its own wake-up never covers its trigger.
//! But those inputs are periodic: after a few samples their next arrival is known to within the
//! upstream jitter, and polling from `lead` before it turns the hop's wake-up from idle into a
//! poll. Pure bookkeeping, times passed in (machine ns).

/// Intervals within this fraction of the running period count as periodic.
const TOLERANCE: f64 = 0.2;
/// Consecutive periodic intervals before the input is anticipated.
const SETTLE: u32 = 4;
/// An input silent for this many periods is no longer anticipated (until it is periodic again).
const GIVE_UP_PERIODS: u64 = 4;

#[derive(Debug, Clone, Copy, Default)]
struct Arrivals {
    last_ns: u64,
    period_ns: f64,
    periodic_run: u32,
}

impl Arrivals {
    fn observe(&mut self, at_ns: u64) {
        if self.last_ns == 0 {
            self.last_ns = at_ns;
            return;
        }
        let interval = at_ns.saturating_sub(self.last_ns) as f64;
        self.last_ns = at_ns;
        if self.period_ns == 0.0 {
            self.period_ns = interval;
            return;
        }
        if (interval - self.period_ns).abs() <= TOLERANCE * self.period_ns {
            self.periodic_run = self.periodic_run.saturating_add(1);
            self.period_ns += (interval - self.period_ns) / 8.0;
        } else {
            self.periodic_run = 0;
            self.period_ns = interval;
        }
    }

    /// The next arrival after `now - lead`, if the input is periodic and not given up on.
    fn next_due(&self, now_ns: u64, lead_ns: u64) -> Option<u64> {
        if self.periodic_run < SETTLE || self.period_ns < 1.0 {
            return None;
        }
        let period = self.period_ns as u64;
        let late = now_ns.saturating_sub(self.last_ns);
        if late > GIVE_UP_PERIODS * period {
            return None;
        }
        // The first due time whose window (due +- lead) has not passed yet.
        let mut due = self.last_ns + period;
        while due + lead_ns <= now_ns {
            due += period;
        }
        Some(due)
    }
}

/// The arrival patterns of a loop's inputs.
#[derive(Debug, Clone, Default)]
pub struct Anticipation {
    inputs: Vec<Arrivals>,
    lead_ns: u64,
}

/// What the loop does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// Sleep until an event, or for at most this long (then spin): ns.
    SleepAtMost(u64),
    /// Sleep until an event: nothing periodic is due.
    Sleep,
    /// An expected sample is due within `lead`: poll now.
    Spin,
}

impl Anticipation {
    pub fn new(inputs: usize, lead_ns: u64) -> Self {
        Self {
            inputs: vec![Arrivals::default(); inputs],
            lead_ns,
        }
    }

    /// Input `i` delivered data at `at_ns`.
    pub fn arrived(&mut self, i: usize, at_ns: u64) {
        if let Some(a) = self.inputs.get_mut(i) {
            a.observe(at_ns);
        }
    }

    /// Before sleeping at `now_ns`: how long the loop may sleep before it must poll for an
    /// expected sample.
    pub fn next(&self, now_ns: u64) -> Next {
        let start = self
            .inputs
            .iter()
            .filter_map(|a| a.next_due(now_ns, self.lead_ns))
            .map(|due| due.saturating_sub(self.lead_ns))
            .min();
        match start {
            None => Next::Sleep,
            Some(s) if s <= now_ns => Next::Spin,
            Some(s) => Next::SleepAtMost(s - now_ns),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const US: u64 = 1_000;

    fn settled(period: u64, n: u64) -> Anticipation {
        let mut a = Anticipation::new(2, 100 * US);
        for k in 1..=n {
            a.arrived(0, k * period);
        }
        a
    }

    #[test]
    fn a_periodic_input_is_polled_for_from_lead_before_it_is_due() {
        let a = settled(5 * MS, 8);
        // Last at 40 ms: the next is due at 45 ms, the poll starts at 44.9 ms.
        assert_eq!(a.next(40 * MS + 10 * US), Next::SleepAtMost(5 * MS - 110 * US));
        assert_eq!(a.next(45 * MS - 50 * US), Next::Spin);
        assert_eq!(a.next(45 * MS + 50 * US), Next::Spin);
        // Missed its window: the one after.
        assert_eq!(a.next(45 * MS + 200 * US), Next::SleepAtMost(5 * MS - 300 * US));
    }

    #[test]
    fn irregular_new_or_silent_inputs_are_not_anticipated() {
        assert_eq!(settled(5 * MS, 3).next(15 * MS), Next::Sleep, "too few samples");
        let mut a = Anticipation::new(1, 100 * US);
        for t in [1, 3, 9, 10, 17, 30, 31] {
            a.arrived(0, t * MS);
        }
        assert_eq!(a.next(32 * MS), Next::Sleep, "not periodic");
        let a = settled(5 * MS, 8);
        assert_eq!(a.next(40 * MS + 21 * MS), Next::Sleep, "silent for four periods");
    }

    #[test]
    fn jitter_within_tolerance_keeps_the_period() {
        let mut a = Anticipation::new(1, 100 * US);
        let mut t = 0;
        for k in 0..20u64 {
            t += 5 * MS + if k % 2 == 0 { 300 * US } else { 0 } - 150 * US;
            a.arrived(0, t);
        }
        match a.next(t + MS) {
            Next::SleepAtMost(ns) => assert!((3_700 * US..=3_950 * US).contains(&ns), "{ns}"),
            other => panic!("{other:?}"),
        }
    }
}
